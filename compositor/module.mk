# compositor: rtp-compositor (merge core in composite.c, sockets in run.c).
# Its tests (tests/pipeline/) are in tests/module.mk.
compositor_CORE_SRCS := compositor/composite.c
compositor_SRCS := compositor/main.c compositor/run.c $(compositor_CORE_SRCS)
COMPOSITOR_CORE_OBJS := $(call obj-of,$(compositor_CORE_SRCS))
PROGS += $(BIN)/rtp-compositor
ALL_OBJS += $(call obj-of,$(compositor_SRCS))

$(BIN)/rtp-compositor: $(call obj-of,$(compositor_SRCS)) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
