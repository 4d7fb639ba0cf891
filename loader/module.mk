# loader: rtp-loader (volume readers, quantization, shared memory, brick
# server), its tests (tests/loader/) and the volume-format fuzz targets
# (tests/fuzz/, see tests/fuzz/fuzz.mk).
# nifticlib: only libnifti2 (it reads NIfTI-1 too); linking libniftiio as
# well would give two definitions of nifti_image_read.

LOADER_NIFTI := -lnifti2 -lznz -lz
LOADER_LIBS := $(LIB_TEEM) $(LOADER_NIFTI) $(PROTO_LIBS)
# nifti2_io.h includes <znzlib.h> without its folder
loader_CFLAGS := -isystem /usr/include/nifti
$(BUILD)/tests/loader/%.o: CFLAGS += -isystem /usr/include/nifti
$(BUILD)/tests/fuzz/%.o: CFLAGS += -isystem /usr/include/nifti
$(BUILD)/tests/bench/loader_%.o: CFLAGS += -isystem /usr/include/nifti

loader_LIB_SRCS := loader/volume.c loader/volume_nrrd.c loader/volume_nifti.c loader/volume_io.c \
                   loader/quantize.c loader/shm.c loader/serve.c loader/loader.c
loader_LIB_OBJS := $(call obj-of,$(loader_LIB_SRCS))
LOADER_LIB := $(BUILD)/libloader.a
ALL_OBJS += $(loader_LIB_OBJS) $(call obj-of,loader/main.c)

$(LOADER_LIB): $(loader_LIB_OBJS)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

PROGS += $(BIN)/rtp-loader
$(BIN)/rtp-loader: $(call obj-of,loader/main.c) $(LOADER_LIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(LOADER_LIBS)

# C tests: each tests/loader/test_*.c is one program.
loader_TESTS := $(sort $(wildcard tests/loader/test_*.c))
loader_TEST_BINS := $(patsubst tests/loader/%.c,$(BIN)/loader_%,$(loader_TESTS))
ALL_OBJS += $(call obj-of,$(loader_TESTS) tests/loader/util.c)
CHECK_PROGS += $(loader_TEST_BINS)

$(BIN)/loader_%: $(BUILD)/tests/loader/%.o $(BUILD)/tests/loader/util.o \
                 $(LOADER_LIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(LOADER_LIBS)

CHECK_SCRIPTS += $(sort $(wildcard tests/loader/*.sh))
BENCH_SCRIPTS += tests/bench/loader.sh

-include tests/fuzz/fuzz.mk

# keep test objects between builds (they are intermediate in the chain)
.SECONDARY: $(call obj-of,$(loader_TESTS) tests/loader/util.c)

# loader-mkrec: writes the recording tests/loader/replay.sh plays
all: $(BIN)/loader-mkrec
ALL_OBJS += $(call obj-of,tests/loader/mkrec.c)
.SECONDARY: $(call obj-of,tests/loader/mkrec.c)
$(BIN)/loader-mkrec: $(BUILD)/tests/loader/mkrec.o $(BUILD)/tests/loader/util.o \
                     $(LOADER_LIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(LOADER_LIBS)

# benchmark helpers (tests/bench/loader.sh)
all: $(BIN)/loader-bench-mkvol $(BIN)/loader-bench-brick
ALL_OBJS += $(call obj-of,tests/bench/loader_mkvol.c tests/bench/loader_brick.c)
.SECONDARY: $(call obj-of,tests/bench/loader_mkvol.c tests/bench/loader_brick.c)
$(BIN)/loader-bench-mkvol: $(BUILD)/tests/bench/loader_mkvol.o
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^
$(BIN)/loader-bench-brick: $(BUILD)/tests/bench/loader_brick.o $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

# the two passes over every voxel vectorize at -O3
$(BUILD)/loader/quantize.o: CFLAGS += -O3
