# viewer/gui.mk: rtp-viewer (the GLFW GUI) and its tests (tests/gui/).
# Included at the end of viewer/module.mk. rtp-viewer links viewer/driver.c
# (the frame driver shared with rtp-snap).
gui_SRCS := viewer/gui_main.c viewer/gui_app.c viewer/gui_logic.c
gui_OBJS := $(call obj-of,$(gui_SRCS) viewer/opts.c viewer/image.c)
ALL_OBJS += $(call obj-of,$(gui_SRCS))
PROGS += $(BIN)/rtp-viewer

$(BIN)/rtp-viewer: $(gui_OBJS) $(DRIVER_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) $(PKG_GLFW) $(PKG_GLEW) $(PKG_PNG) $(LIBM))

# rtp-viewer's pure GUI logic, without a window
gui_TEST_SRCS := tests/gui/test_gui_logic.c
ALL_OBJS += $(call obj-of,$(gui_TEST_SRCS))
CHECK_PROGS += $(BIN)/test-gui-logic

$(BIN)/test-gui-logic: $(call obj-of,$(gui_TEST_SRCS)) $(call obj-of,viewer/gui_logic.c) \
                       $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))

# helpers for tests/gui/gui.sh (not tests themselves)
HELPERS += $(BIN)/rtp-gui-fake-pipeline $(BIN)/rtp-gui-png
ALL_OBJS += $(call obj-of,tests/gui/fake_pipeline.c tests/gui/png_tool.c)

$(BIN)/rtp-gui-fake-pipeline: $(call obj-of,tests/gui/fake_pipeline.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
$(BIN)/rtp-gui-png: $(call obj-of,tests/gui/png_tool.c)
	$(call link,$(PKG_PNG))

CHECK_SCRIPTS += tests/gui/gui.sh tests/gui/gui_pipeline.sh
BENCH_SCRIPTS += tests/gui/bench_gui.sh
