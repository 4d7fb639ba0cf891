# proto: the library every stage links (messages, codec, sockets, records).
proto_SRCS := proto/proto.c proto/net.c proto/record.c proto/util.c proto/curve.c proto/shm.c
proto_OBJS := $(call obj-of,$(proto_SRCS))
PROTO_LIB := $(BUILD)/libproto.a
ALL_OBJS += $(proto_OBJS)

$(PROTO_LIB): $(proto_OBJS)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

# Stages link: $(PROTO_LIB) $(PROTO_LIBS)
PROTO_LIBS := $(PKG_ZMQ) $(LIBM) -lpthread

test_proto_OBJS := $(call obj-of,tests/proto/test_proto.c)
ALL_OBJS += $(test_proto_OBJS)
$(BIN)/test-proto: $(test_proto_OBJS) $(PROTO_LIB)
	@mkdir -p $(BIN)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS)
CHECK_PROGS += $(BIN)/test-proto
