# tools/record: rtp-record and rtp-replay (recorded-message tests).
# Included from tools/module.mk.
record_common_OBJS := $(call obj-of,tools/record/common.c)
record_OBJS := $(call obj-of,tools/record/record.c)
replay_OBJS := $(call obj-of,tools/record/replay.c)
ALL_OBJS += $(record_common_OBJS) $(record_OBJS) $(replay_OBJS)
PROGS += $(BIN)/rtp-record $(BIN)/rtp-replay

$(BIN)/rtp-record: $(record_OBJS) $(record_common_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
$(BIN)/rtp-replay: $(replay_OBJS) $(record_common_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
