# proto: the library every stage links (messages, codec, sockets, CURVE,
# records, the shared-memory header). Its tests are in tests/module.mk.
proto_SRCS := proto/proto.c proto/net.c proto/record.c proto/util.c proto/curve.c proto/shm.c \
	proto/pulse.c
proto_OBJS := $(call obj-of,$(proto_SRCS))
ALL_OBJS += $(proto_OBJS)

$(PROTO_LIB): $(proto_OBJS)
	$(call archive)

# Stages link: $(PROTO_LIB) $(PROTO_LIBS)
PROTO_LIBS := $(PKG_ZMQ) $(LIBM) -lpthread
