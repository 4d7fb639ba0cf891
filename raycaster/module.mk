# raycaster: rtp-raycaster (OSMesa) and rtp-raycaster-egl (EGL) from the same
# sources, linked against a different context module; shaders embedded at
# build time; tests in tests/raycaster/, bench in tests/bench/raycaster.sh.
raycaster_NEED = proto

RC_SHADER_FILES := $(sort $(wildcard shaders/*.vert shaders/*.frag shaders/lib/*.glsl))
SHADERS += $(RC_SHADER_FILES)
RC_SHADERS_C := $(BUILD)/raycaster/shaders_gen.c
RC_SHADERS_O := $(BUILD)/raycaster/shaders_gen.o

$(RC_SHADERS_C): $(RC_SHADER_FILES) scripts/embed-shaders.sh
	@mkdir -p $(dir $@)
	scripts/embed-shaders.sh $@ $(RC_SHADER_FILES)

$(RC_SHADERS_O): $(RC_SHADERS_C)
	$(CC) $(CFLAGS_ALL) -c $< -o $@

rc_CORE_SRCS := raycaster/render.c raycaster/program.c raycaster/upload.c raycaster/proxy.c raycaster/skip.c raycaster/gl.c raycaster/loop.c
RC_CORE_OBJS := $(call obj-of,$(rc_CORE_SRCS)) $(RC_SHADERS_O)
RC_CORE_LIB := $(BUILD)/librccore.a
RC_OSMESA_OBJ := $(call obj-of,raycaster/ctx_osmesa.c)
RC_EGL_OBJ := $(call obj-of,raycaster/ctx_egl.c)
RC_MAIN_OBJ := $(call obj-of,raycaster/main.c)
ALL_OBJS += $(call obj-of,$(rc_CORE_SRCS)) $(RC_OSMESA_OBJ) $(RC_EGL_OBJ) $(RC_MAIN_OBJ)
RC_LIBS_OSMESA := $(PKG_OSMESA) $(PROTO_LIBS)
RC_LIBS_EGL := $(PKG_EGL) $(PROTO_LIBS)

$(RC_CORE_LIB): $(RC_CORE_OBJS)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

PROGS += $(BIN)/rtp-raycaster $(BIN)/rtp-raycaster-egl
$(BIN)/rtp-raycaster: $(RC_MAIN_OBJ) $(RC_OSMESA_OBJ) $(RC_CORE_LIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(RC_LIBS_OSMESA)

$(BIN)/rtp-raycaster-egl: $(RC_MAIN_OBJ) $(RC_EGL_OBJ) $(RC_CORE_LIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(RC_LIBS_EGL)

# C tests: tests/raycaster/test_*.c, each linked with the core, OSMesa, the
# reference renderer and phantoms (tests/lib).
RC_TEST_SRCS := $(sort $(wildcard tests/raycaster/test_*.c))
RC_TEST_COMMON := tests/raycaster/rc_fixture.c
ALL_OBJS += $(call obj-of,$(RC_TEST_SRCS) $(RC_TEST_COMMON))
RC_TEST_BINS := $(patsubst tests/raycaster/%.c,$(BIN)/rc_%,$(RC_TEST_SRCS))
CHECK_PROGS += $(RC_TEST_BINS)
$(RC_TEST_BINS): $(BIN)/rc_%: $(BUILD)/tests/raycaster/%.o \
    $(call obj-of,$(RC_TEST_COMMON)) $(RC_OSMESA_OBJ) $(RC_CORE_LIB) \
    $(BUILD)/libtestlib.a $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(RC_LIBS_OSMESA) $(LIBM)

# rc-mkcase: writes the recorded FRAME_REQ -> FRAMELET case (reference)
ALL_OBJS += $(call obj-of,tests/raycaster/mkcase.c)
all: $(BIN)/rc-mkcase
$(BIN)/rc-mkcase: $(call obj-of,tests/raycaster/mkcase.c) \
    $(call obj-of,$(RC_TEST_COMMON)) $(RC_OSMESA_OBJ) $(RC_CORE_LIB) \
    $(BUILD)/libtestlib.a $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(RC_LIBS_OSMESA) $(LIBM)

CHECK_SCRIPTS += tests/raycaster/shaders.sh $(sort $(wildcard tests/raycaster/t_*.sh))
BENCH_SCRIPTS += tests/bench/raycaster.sh

# bench helper: renders the head phantom / ch2 in-process and prints a table
RC_BENCH_SRCS := tests/bench/raycaster_bench.c
ALL_OBJS += $(call obj-of,$(RC_BENCH_SRCS))
all: $(BIN)/rc-bench
$(BIN)/rc-bench: $(call obj-of,$(RC_BENCH_SRCS)) $(RC_OSMESA_OBJ) \
    $(RC_CORE_LIB) $(BUILD)/libtestlib.a $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(RC_LIBS_OSMESA) $(LIB_NIFTI) $(LIBM)
$(BUILD)/tests/bench/raycaster_%.o: CFLAGS += -isystem /usr/include/nifti
