# viewer: the frame driver (driver.c, shared by rtp-snap and rtp-viewer) and
# the headless viewer rtp-snap. rtp-viewer lives in viewer/gui.mk.
viewer_NEED = proto
DRIVER_OBJS := $(call obj-of,viewer/driver.c)
snap_SRCS := viewer/snap_main.c viewer/snap.c viewer/image.c viewer/opts.c
PROGS += $(BIN)/rtp-snap
ALL_OBJS += $(DRIVER_OBJS) $(call obj-of,$(snap_SRCS))

$(BIN)/rtp-snap: $(call obj-of,$(snap_SRCS)) $(DRIVER_OBJS) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) $(PKG_PNG)

# The driver's assignment tables.
CHECK_PROGS += $(BIN)/test_assign
ALL_OBJS += $(call obj-of,tests/pipeline/test_assign.c)
$(BIN)/test_assign: $(call obj-of,tests/pipeline/test_assign.c) $(DRIVER_OBJS) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

# The shared option parser (viewer/opts.c).
CHECK_PROGS += $(BIN)/test_view_opts
ALL_OBJS += $(call obj-of,tests/viewer/test_view_opts.c)
$(BIN)/test_view_opts: $(call obj-of,tests/viewer/test_view_opts.c viewer/opts.c) $(DRIVER_OBJS) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

# Pipeline tests through the launcher (tests/pipeline/, helpers built in
# compositor/module.mk).
CHECK_SCRIPTS += tests/pipeline/e2e.sh tests/pipeline/kill.sh tests/pipeline/launcher.sh \
	tests/pipeline/replay.sh
BENCH_SCRIPTS += tests/bench/pipeline.sh

-include viewer/gui.mk
