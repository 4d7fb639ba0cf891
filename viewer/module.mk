# viewer: the frame driver (driver.c, shared by rtp-snap and rtp-viewer) and
# the headless viewer rtp-snap. rtp-viewer lives in viewer/gui.mk; the
# driver's tests (tests/pipeline/) are in tests/module.mk.
DRIVER_OBJS := $(call obj-of,viewer/driver.c viewer/bricks.c viewer/geomap.c)
snap_SRCS := viewer/snap_main.c viewer/snap.c viewer/writer.c viewer/image.c viewer/opts.c
PROGS += $(BIN)/rtp-snap
ALL_OBJS += $(DRIVER_OBJS) $(call obj-of,$(snap_SRCS))

$(BIN)/rtp-snap: $(call obj-of,$(snap_SRCS)) $(DRIVER_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) $(PKG_PNG))

# The shared option parser (viewer/opts.c).
CHECK_PROGS += $(BIN)/test-viewer-opts
ALL_OBJS += $(call obj-of,tests/viewer/test_opts.c)
$(BIN)/test-viewer-opts: $(call obj-of,tests/viewer/test_opts.c viewer/opts.c) $(DRIVER_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))

include viewer/gui.mk
