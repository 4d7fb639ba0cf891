# net: CURVE on tcp (proto/curve.c, until proto/module.mk lists it), the
# rtp-keygen tool, and the networking and cluster tests in tests/net/.

curve_OBJS := $(call obj-of,proto/curve.c)
keygen_OBJS := $(call obj-of,tools/keygen/main.c)
ALL_OBJS += $(curve_OBJS) $(keygen_OBJS)
# proto/curve.o first: once libproto.a holds it too, the archive copy is
# simply not pulled in.
NET_CURVE := $(if $(filter proto/curve.c,$(proto_SRCS)),,$(curve_OBJS))

PROGS += $(BIN)/rtp-keygen
$(BIN)/rtp-keygen: $(keygen_OBJS) $(NET_CURVE) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) -pthread

test_curve_OBJS := $(call obj-of,tests/net/test_curve.c)
ALL_OBJS += $(test_curve_OBJS)
CHECK_PROGS += $(BIN)/test-curve
$(BIN)/test-curve: $(test_curve_OBJS) $(NET_CURVE) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) -pthread

# cluster harness tests: real munge/SLURM, sshd, network namespaces
CHECK_SCRIPTS += tests/net/keygen.sh tests/net/stages.sh
CHECK_SCRIPTS += tests/net/slurm.sh tests/net/sshd.sh tests/net/netns.sh
# launcher ssh / slurm modes end to end (same picture as local mode)
CHECK_SCRIPTS += tests/net/e2e-ssh.sh tests/net/e2e-slurm.sh

# bench (make bench): framelet throughput over tcp loopback, plain / CURVE
netbench_OBJS := $(call obj-of,tests/bench/net_bench.c)
ALL_OBJS += $(netbench_OBJS)
all: $(BIN)/bench-net
$(BIN)/bench-net: $(netbench_OBJS) $(NET_CURVE) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) -pthread
BENCH_SCRIPTS += tests/bench/net.sh

# intruder for the end-to-end tests (wrong key, no key, forged content)
inject_OBJS := $(call obj-of,tests/net/inject.c)
ALL_OBJS += $(inject_OBJS)
all: $(BIN)/net-inject
$(BIN)/net-inject: $(inject_OBJS) $(NET_CURVE) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) -pthread
