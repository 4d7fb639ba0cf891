# viewer/gui.mk: rtp-viewer (the GLFW GUI) and its tests. Included at the
# end of viewer/module.mk.
gui_SRCS := viewer/gui_logic.c
gui_OBJS := $(call obj-of,$(gui_SRCS))
ALL_OBJS += $(gui_OBJS)

gui_TEST_SRCS := tests/gui/test_gui_logic.c
ALL_OBJS += $(call obj-of,$(gui_TEST_SRCS))
CHECK_PROGS += $(BIN)/test_gui_logic

$(BIN)/test_gui_logic: $(BUILD)/tests/gui/test_gui_logic.o \
		$(BUILD)/viewer/gui_logic.o $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)
