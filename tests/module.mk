# tests: the reference renderer (tests/lib, $(TESTLIB)) and the tests that
# span stages or check shared pieces: proto (tests/proto), the pipeline
# (tests/pipeline), the reference and phantoms (tests/ref) and networking
# (tests/net), with their helpers and benches. A stage's own tests
# (tests/loader, tests/raycaster, tests/gui, tests/fuzz) are in its
# module.mk. Included last: these link objects the stage modules name.

# tests/lib: the reference renderer
testlib_SRCS := tests/lib/ref.c
testlib_OBJS := $(call obj-of,$(testlib_SRCS))
ALL_OBJS += $(testlib_OBJS)

$(TESTLIB): $(testlib_OBJS)
	$(call archive)

# tests/proto: the codec; proto-mkrec writes the recording
# record_replay.sh feeds rtp-record and rtp-replay
CHECK_PROGS += $(BIN)/test-proto
HELPERS += $(BIN)/proto-mkrec
ALL_OBJS += $(call obj-of,tests/proto/test_proto.c tests/proto/mkrec.c)
CHECK_SCRIPTS += tests/proto/record_replay.sh tests/proto/headers.sh

$(BIN)/test-proto: $(call obj-of,tests/proto/test_proto.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
$(BIN)/proto-mkrec: $(call obj-of,tests/proto/mkrec.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))

# tests/pipeline: the compositor's merge core, the driver's assignment
# tables, and the helpers the pipeline scripts run (fake peers, image
# compare, a compositor recording); the scripts go through the launcher.
CHECK_PROGS += $(BIN)/test-pipeline-composite $(BIN)/test-pipeline-assign
HELPERS += $(BIN)/fake-raycaster $(BIN)/fake-loader $(BIN)/imgcmp $(BIN)/mkcomprec
ALL_OBJS += $(call obj-of,tests/pipeline/test_composite.c tests/pipeline/test_assign.c \
	tests/pipeline/fake_raycaster.c tests/pipeline/fake_loader.c tests/pipeline/imgcmp.c \
	tests/pipeline/mkcomprec.c)
CHECK_SCRIPTS += tests/pipeline/hostile.sh tests/pipeline/pause.sh tests/pipeline/dicom.sh \
	tests/pipeline/surfaces.sh tests/pipeline/occ.sh
CHECK_SCRIPTS += tests/pipeline/e2e.sh tests/pipeline/kill.sh tests/pipeline/launcher.sh \
	tests/pipeline/balance.sh \
	tests/pipeline/accounting.sh \
	tests/pipeline/replay.sh tests/pipeline/supervise.sh tests/pipeline/rundir.sh \
	tests/pipeline/supervise-ssh.sh tests/pipeline/supervise-slurm.sh \
	tests/pipeline/faults.sh tests/pipeline/inflight.sh tests/pipeline/busy.sh \
	tests/pipeline/sigint.sh
BENCH_SCRIPTS += tests/bench/pipeline.sh tests/bench/balance.sh \
	tests/bench/scaling.sh tests/bench/soak.sh

$(BIN)/test-pipeline-composite: $(call obj-of,tests/pipeline/test_composite.c) \
                                $(COMPOSITOR_CORE_OBJS) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
$(BIN)/test-pipeline-assign: $(call obj-of,tests/pipeline/test_assign.c) $(DRIVER_OBJS) \
                             $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
$(BIN)/fake-raycaster: $(call obj-of,tests/pipeline/fake_raycaster.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
$(BIN)/fake-loader: $(call obj-of,tests/pipeline/fake_loader.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
$(BIN)/imgcmp: $(call obj-of,tests/pipeline/imgcmp.c)
	$(call link,$(PKG_PNG) $(LIBM))
$(BIN)/mkcomprec: $(call obj-of,tests/pipeline/mkcomprec.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))

# tests/ref: the reference renderer against analytic truth and Teem's gage,
# and the phantoms (test-ref-phantom runs $(RTP_BIN)/rtp-phantom)
CHECK_PROGS += $(BIN)/test-ref $(BIN)/test-ref-gage $(BIN)/test-ref-phantom
ALL_OBJS += $(call obj-of,tests/ref/test_ref.c tests/ref/test_gage.c tests/ref/test_phantom.c)

$(BIN)/test-ref: $(call obj-of,tests/ref/test_ref.c) $(TESTLIB) $(PHANTOM_LIB) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) $(LIBM))
$(BIN)/test-ref-gage: $(call obj-of,tests/ref/test_gage.c) $(TESTLIB) $(PHANTOM_LIB) \
                      $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) $(LIB_TEEM) $(LIBM))
$(BIN)/test-ref-phantom: $(call obj-of,tests/ref/test_phantom.c) $(PHANTOM_LIB) $(PROTO_LIB) \
                         | $(BIN)/rtp-phantom
	$(call link,$(PROTO_LIBS) $(LIB_TEEM) $(LIB_NIFTI) $(LIBM))

# tests/net: CURVE over tcp loopback (test-net-curve), the zero-copy send
# pool (test-net-txpool), an intruder for the
# end-to-end tests (net-inject: wrong key, no key, forged content), the
# cluster harness tests (real munge/SLURM, sshd, network namespaces), the
# launcher's ssh and slurm modes end to end (same picture as local mode),
# and the bench of framelet throughput over tcp loopback, plain / CURVE.
CHECK_PROGS += $(BIN)/test-net-curve
CHECK_PROGS += $(BIN)/test-net-ratelog
ALL_OBJS += $(call obj-of,tests/net/test_ratelog.c)
$(BIN)/test-net-ratelog: $(call obj-of,tests/net/test_ratelog.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
CHECK_PROGS += $(BIN)/test-net-txpool
ALL_OBJS += $(call obj-of,tests/net/test_txpool.c)
$(BIN)/test-net-txpool: $(call obj-of,tests/net/test_txpool.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS))
HELPERS += $(BIN)/net-inject $(BIN)/bench-net
ALL_OBJS += $(call obj-of,tests/net/test_curve.c tests/net/inject.c tests/bench/net_bench.c)
CHECK_SCRIPTS += tests/net/keygen.sh tests/net/stages.sh
CHECK_SCRIPTS += tests/net/slurm.sh tests/net/sshd.sh tests/net/netns.sh
CHECK_SCRIPTS += tests/net/e2e-ssh.sh tests/net/e2e-slurm.sh
BENCH_SCRIPTS += tests/bench/net.sh

$(BIN)/test-net-curve: $(call obj-of,tests/net/test_curve.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) -pthread)
$(BIN)/net-inject: $(call obj-of,tests/net/inject.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) -pthread)
$(BIN)/bench-net: $(call obj-of,tests/bench/net_bench.c) $(PROTO_LIB)
	$(call link,$(PROTO_LIBS) -pthread)
