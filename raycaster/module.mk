# raycaster: rtp-raycaster (OSMesa) and rtp-raycaster-egl (EGL) from the same
# sources, linked against a different context module; shaders embedded at
# build time; tests in tests/raycaster/, bench in tests/bench/raycaster.sh.

RC_SHADER_FILES := $(sort $(wildcard shaders/*.vert shaders/*.frag shaders/lib/*.glsl))
SHADERS += $(RC_SHADER_FILES)
RC_SHADERS_C := $(BUILD)/raycaster/shaders_gen.c
RC_SHADERS_O := $(BUILD)/raycaster/shaders_gen.o

$(RC_SHADERS_C): $(RC_SHADER_FILES) scripts/embed-shaders.sh
	@mkdir -p $(dir $@)
	scripts/embed-shaders.sh $@ $(RC_SHADER_FILES)

$(RC_SHADERS_O): $(RC_SHADERS_C)
	$(CC) $(CFLAGS_ALL) -c $< -o $@

rc_CORE_SRCS := raycaster/render.c raycaster/program.c raycaster/upload.c raycaster/proxy.c raycaster/occ.c raycaster/skip.c raycaster/gl.c raycaster/loop.c raycaster/footprint.c
RC_CORE_OBJS := $(call obj-of,$(rc_CORE_SRCS)) $(RC_SHADERS_O)
RC_CORE_LIB := $(BUILD)/librccore.a
RC_OSMESA_OBJ := $(call obj-of,raycaster/ctx_osmesa.c)
RC_EGL_OBJ := $(call obj-of,raycaster/ctx_egl.c)
RC_MAIN_OBJ := $(call obj-of,raycaster/main.c)
ALL_OBJS += $(call obj-of,$(rc_CORE_SRCS)) $(RC_OSMESA_OBJ) $(RC_EGL_OBJ) $(RC_MAIN_OBJ)
RC_LIBS_OSMESA := $(PKG_OSMESA) $(PROTO_LIBS)
RC_LIBS_EGL := $(PKG_EGL) $(PROTO_LIBS)

$(RC_CORE_LIB): $(RC_CORE_OBJS)
	$(call archive)

PROGS += $(BIN)/rtp-raycaster $(BIN)/rtp-raycaster-egl
$(BIN)/rtp-raycaster: $(RC_MAIN_OBJ) $(RC_OSMESA_OBJ) $(RC_CORE_LIB) $(PROTO_LIB)
	$(call link,$(RC_LIBS_OSMESA))

$(BIN)/rtp-raycaster-egl: $(RC_MAIN_OBJ) $(RC_EGL_OBJ) $(RC_CORE_LIB) $(PROTO_LIB)
	$(call link,$(RC_LIBS_EGL))

# C tests: each tests/raycaster/test_NAME.c is one program,
# test-raycaster-NAME, linked with the core, OSMesa, the reference renderer
# (tests/lib) and the phantoms (tools/phantom).
RC_TEST_SRCS := $(sort $(wildcard tests/raycaster/test_*.c))
RC_TEST_COMMON := tests/raycaster/rc_fixture.c
RC_TEST_DEPS := $(call obj-of,$(RC_TEST_COMMON)) $(RC_OSMESA_OBJ) $(RC_CORE_LIB) \
                $(COMPOSITOR_CORE_OBJS) \
                $(TESTLIB) $(PHANTOM_LIB) $(PROTO_LIB)
ALL_OBJS += $(call obj-of,$(RC_TEST_SRCS) $(RC_TEST_COMMON))
RC_TEST_BINS := $(patsubst tests/raycaster/test_%.c,$(BIN)/test-raycaster-%,$(RC_TEST_SRCS))
CHECK_PROGS += $(RC_TEST_BINS)
$(RC_TEST_BINS): $(BIN)/test-raycaster-%: $(BUILD)/tests/raycaster/test_%.o $(RC_TEST_DEPS)
	$(call link,$(RC_LIBS_OSMESA) $(LIBM))

CHECK_SCRIPTS += tests/raycaster/shaders.sh $(sort $(wildcard tests/raycaster/t_*.sh))
BENCH_SCRIPTS += tests/bench/raycaster.sh tests/bench/surfaces.sh

# rc-mkcase: writes the recorded FRAME_REQ -> FRAMELET case (reference);
# rc-bench: renders the head phantom / ch2 in-process and prints a table
HELPERS += $(BIN)/rc-mkcase $(BIN)/rc-bench
ALL_OBJS += $(call obj-of,tests/raycaster/mkcase.c tests/bench/raycaster_bench.c)
$(BIN)/rc-mkcase: $(call obj-of,tests/raycaster/mkcase.c) $(RC_TEST_DEPS)
	$(call link,$(RC_LIBS_OSMESA) $(LIBM))
$(BIN)/rc-bench: $(call obj-of,tests/bench/raycaster_bench.c) $(RC_OSMESA_OBJ) \
                 $(RC_CORE_LIB) $(COMPOSITOR_CORE_OBJS) $(TESTLIB) $(PHANTOM_LIB) $(PROTO_LIB)
	$(call link,$(RC_LIBS_OSMESA) $(LIB_NIFTI) $(LIBM))
