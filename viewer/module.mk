# viewer: the frame driver (driver.c, shared by rtp-snap and rtp-viewer) and
# the headless viewer rtp-snap. rtp-viewer lives in viewer/gui.mk; the
# driver's tests (tests/pipeline/) are in tests/module.mk.
DRIVER_OBJS := $(call obj-of,viewer/driver.c)
snap_SRCS := viewer/snap_main.c viewer/snap.c viewer/snap_image.c
PROGS += $(BIN)/rtp-snap
ALL_OBJS += $(DRIVER_OBJS) $(call obj-of,$(snap_SRCS))

$(BIN)/rtp-snap: $(call obj-of,$(snap_SRCS)) $(DRIVER_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) $(PKG_PNG))

include viewer/gui.mk
