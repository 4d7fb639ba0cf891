# compositor: rtp-compositor (merge core in composite.c, sockets in run.c).
compositor_NEED = proto
compositor_CORE_SRCS := compositor/composite.c
compositor_SRCS := compositor/main.c compositor/run.c $(compositor_CORE_SRCS)
COMPOSITOR_CORE_OBJS := $(call obj-of,$(compositor_CORE_SRCS))
PROGS += $(BIN)/rtp-compositor
ALL_OBJS += $(call obj-of,$(compositor_SRCS))

$(BIN)/rtp-compositor: $(call obj-of,$(compositor_SRCS)) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

# Pipeline tests (tests/pipeline/): the merge-core unit test, and helpers the
# pipeline test scripts run (fake peers, image compare), built with `all`.
CHECK_PROGS += $(BIN)/test_composite
PIPELINE_HELPERS := $(BIN)/fake-raycaster $(BIN)/fake-loader $(BIN)/imgcmp $(BIN)/mkcomprec
ALL_OBJS += $(call obj-of,tests/pipeline/test_composite.c tests/pipeline/fake_raycaster.c \
	tests/pipeline/fake_loader.c tests/pipeline/imgcmp.c tests/pipeline/mkcomprec.c)
all: $(PIPELINE_HELPERS)

$(BIN)/test_composite: $(call obj-of,tests/pipeline/test_composite.c) \
		$(COMPOSITOR_CORE_OBJS) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

$(BIN)/fake-raycaster: $(call obj-of,tests/pipeline/fake_raycaster.c) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

$(BIN)/fake-loader: $(call obj-of,tests/pipeline/fake_loader.c) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

$(BIN)/imgcmp: $(call obj-of,tests/pipeline/imgcmp.c)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PKG_PNG) $(LIBM)

$(BIN)/mkcomprec: $(call obj-of,tests/pipeline/mkcomprec.c) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)
