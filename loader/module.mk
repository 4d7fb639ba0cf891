# loader: rtp-loader (volume readers, quantization, shared memory, brick
# server), its tests (tests/loader/), bench helpers and the volume-format
# fuzz targets (tests/fuzz/, see tests/fuzz/fuzz.mk).

LOADER_LIBS := $(LIB_TEEM) $(LIB_NIFTI) $(PROTO_LIBS)

loader_LIB_SRCS := loader/volume.c loader/volume_nrrd.c loader/volume_nifti.c loader/volume_meta.c loader/volume_io.c \
                   loader/quantize.c loader/smooth.c loader/shm.c loader/serve.c loader/occ.c loader/loader.c
loader_LIB_OBJS := $(call obj-of,$(loader_LIB_SRCS))
LOADER_LIB := $(BUILD)/libloader.a
ALL_OBJS += $(loader_LIB_OBJS) $(call obj-of,loader/main.c)
# DICOM (C++, GDCM) only in the programs that read it; elsewhere the reader
# is a weak NULL (volume.c) and DICOM input is refused by name.
LOADER_DICOM_OBJ := $(call obj-of,loader/volume_dicom.cpp)
ALL_OBJS += $(LOADER_DICOM_OBJ)

$(LOADER_LIB): $(loader_LIB_OBJS)
	$(call archive)

PROGS += $(BIN)/rtp-loader
$(BIN)/rtp-loader: $(call obj-of,loader/main.c) $(LOADER_DICOM_OBJ) $(LOADER_LIB) $(PROTO_LIB)
	$(call link-cxx,$(LOADER_LIBS) $(LIB_GDCM))

# the two passes over every voxel vectorize at -O3
$(BUILD)/loader/quantize.o $(BUILD)/loader/smooth.o $(BUILD)/loader/occ.o: CFLAGS += -O3
# so do DICOM's unpack and rescale loops
$(BUILD)/loader/volume_dicom.o: CXXFLAGS += -O3

# C tests: each tests/loader/test_NAME.c is one program, test-loader-NAME.
loader_TESTS := $(sort $(wildcard tests/loader/test_*.c))
loader_TEST_BINS := $(patsubst tests/loader/test_%.c,$(BIN)/test-loader-%,$(loader_TESTS))
loader_TEST_UTIL := $(call obj-of,tests/loader/util.c)
ALL_OBJS += $(call obj-of,$(loader_TESTS)) $(loader_TEST_UTIL)
CHECK_PROGS += $(loader_TEST_BINS)

$(loader_TEST_BINS): $(BIN)/test-loader-%: $(BUILD)/tests/loader/test_%.o $(loader_TEST_UTIL) \
                     $(LOADER_LIB) $(PROTO_LIB)
	$(call link,$(LOADER_LIBS))

CHECK_SCRIPTS += $(sort $(wildcard tests/loader/*.sh))
BENCH_SCRIPTS += tests/bench/loader.sh tests/bench/meta.sh tests/bench/dicom.sh

# loader-mkrec: writes the recording tests/loader/replay.sh plays;
# benchmark helpers (tests/bench/loader.sh)
HELPERS += $(BIN)/loader-mkrec $(BIN)/loader-bench-mkvol $(BIN)/loader-bench-brick
ALL_OBJS += $(call obj-of,tests/loader/mkrec.c tests/bench/loader_mkvol.c tests/bench/loader_brick.c)

# loader-volcmp: two volumes (DICOM too) compared voxel by voxel (dicom.sh)
HELPERS += $(BIN)/loader-volcmp
ALL_OBJS += $(call obj-of,tests/loader/volcmp.c)
$(BIN)/loader-volcmp: $(call obj-of,tests/loader/volcmp.c) $(LOADER_DICOM_OBJ) $(LOADER_LIB) \
                      $(PROTO_LIB)
	$(call link-cxx,$(LOADER_LIBS) $(LIB_GDCM))

$(BIN)/loader-mkrec: $(call obj-of,tests/loader/mkrec.c) $(loader_TEST_UTIL) \
                     $(LOADER_LIB) $(PROTO_LIB)
	$(call link,$(LOADER_LIBS))
$(BIN)/loader-bench-mkvol: $(call obj-of,tests/bench/loader_mkvol.c)
	$(call link,)
$(BIN)/loader-bench-brick: $(call obj-of,tests/bench/loader_brick.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))

include tests/fuzz/fuzz.mk
