# tools/record: rtp-record and rtp-replay (recorded-message tests).
record_common_OBJS := $(call obj-of,tools/record/common.c)
record_OBJS := $(call obj-of,tools/record/record.c)
replay_OBJS := $(call obj-of,tools/record/replay.c)
ALL_OBJS += $(record_common_OBJS) $(record_OBJS) $(replay_OBJS)

$(BIN)/rtp-record: $(record_OBJS) $(record_common_OBJS) $(PROTO_LIB)
	@mkdir -p $(BIN)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)
$(BIN)/rtp-replay: $(replay_OBJS) $(record_common_OBJS) $(PROTO_LIB)
	@mkdir -p $(BIN)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)
PROGS += $(BIN)/rtp-record $(BIN)/rtp-replay
CHECK_SCRIPTS += tests/proto/record_replay.sh tests/proto/headers.sh

mkrec_OBJS := $(call obj-of,tests/proto/mkrec.c)
ALL_OBJS += $(mkrec_OBJS)
$(BIN)/test-mkrec: $(mkrec_OBJS) $(PROTO_LIB)
	@mkdir -p $(BIN)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)
all: $(BIN)/test-mkrec
