# viewer/gui.mk: rtp-viewer (the GLFW GUI) and its tests. Included at the
# end of viewer/module.mk. rtp-viewer links viewer/driver.c (the frame
# driver shared with rtp-snap).
gui_SRCS := viewer/gui_main.c viewer/gui_app.c viewer/gui_logic.c
gui_OBJS := $(call obj-of,$(gui_SRCS) viewer/opts.c viewer/image.c)
ALL_OBJS += $(call obj-of,$(gui_SRCS))

ifneq ($(wildcard viewer/driver.c),)
PROGS += $(BIN)/rtp-viewer
$(BIN)/rtp-viewer: $(gui_OBJS) $(DRIVER_OBJS) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) $(PKG_GLFW) $(PKG_GLEW) \
		$(PKG_PNG) $(LIBM)
endif

gui_TEST_SRCS := tests/gui/test_gui_logic.c
ALL_OBJS += $(call obj-of,$(gui_TEST_SRCS))
CHECK_PROGS += $(BIN)/test_gui_logic

$(BIN)/test_gui_logic: $(BUILD)/tests/gui/test_gui_logic.o \
		$(BUILD)/viewer/gui_logic.o $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

# helpers for tests/gui/gui.sh (not tests themselves)
gui_HELPERS := $(BIN)/rtp-gui-fake-pipeline $(BIN)/rtp-gui-png
ALL_OBJS += $(call obj-of,tests/gui/fake_pipeline.c tests/gui/png_tool.c)
all: $(gui_HELPERS)

$(BIN)/rtp-gui-fake-pipeline: $(BUILD)/tests/gui/fake_pipeline.o $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)

$(BIN)/rtp-gui-png: $(BUILD)/tests/gui/png_tool.o
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PKG_PNG)

CHECK_SCRIPTS += tests/gui/gui.sh tests/gui/gui_pipeline.sh
BENCH_SCRIPTS += tests/gui/bench_gui.sh
