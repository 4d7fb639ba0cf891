# tools: rtp-phantom (synthetic test volumes) and the test library
# tests/lib (phantoms + reference renderer) as $(TESTLIB), plus tests/ref.
# Other modules included before this file must name the library by its path
# $(BUILD)/libtestlib.a in prerequisites (TESTLIB is not yet set there).

testlib_SRCS := tests/lib/phantom.c tests/lib/ref.c
testlib_OBJS := $(call obj-of,$(testlib_SRCS))
TESTLIB := $(BUILD)/libtestlib.a
ALL_OBJS += $(testlib_OBJS)

$(TESTLIB): $(testlib_OBJS)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

# tests of the reference renderer and the phantoms
refcheck_SRCS := tests/ref/test_ref.c
refcheck_OBJS := $(call obj-of,$(refcheck_SRCS))
gagecheck_SRCS := tests/ref/test_gage.c
gagecheck_OBJS := $(call obj-of,$(gagecheck_SRCS))
ALL_OBJS += $(refcheck_OBJS) $(gagecheck_OBJS)
CHECK_PROGS += $(BIN)/test-ref $(BIN)/test-ref-gage

$(BIN)/test-ref: $(refcheck_OBJS) $(TESTLIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) $(LIBM)

$(BIN)/test-ref-gage: $(gagecheck_OBJS) $(TESTLIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) $(LIB_TEEM) $(LIBM)

-include tools/record/record.mk
