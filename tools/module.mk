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

tools_CFLAGS += -isystem /usr/include/nifti

phantom_SRCS := tools/phantom/main.c tools/phantom/write.c
phantom_OBJS := $(call obj-of,$(phantom_SRCS))
ALL_OBJS += $(phantom_OBJS)
PROGS += $(BIN)/rtp-phantom

$(BIN)/rtp-phantom: $(phantom_OBJS) $(TESTLIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) $(LIB_NIFTI) $(LIBM)

# tests of the reference renderer and the phantoms
refcheck_SRCS := tests/ref/test_ref.c
refcheck_OBJS := $(call obj-of,$(refcheck_SRCS))
gagecheck_SRCS := tests/ref/test_gage.c
gagecheck_OBJS := $(call obj-of,$(gagecheck_SRCS))
phcheck_SRCS := tests/ref/test_phantom.c
phcheck_OBJS := $(call obj-of,$(phcheck_SRCS))
ALL_OBJS += $(refcheck_OBJS) $(gagecheck_OBJS) $(phcheck_OBJS)
CHECK_PROGS += $(BIN)/test-ref $(BIN)/test-ref-gage $(BIN)/test-phantom
# test-phantom reads NIfTI back (nifti2_io.h includes <znzlib.h>)
tests_CFLAGS += -isystem /usr/include/nifti

$(BIN)/test-ref: $(refcheck_OBJS) $(TESTLIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) $(LIBM)

$(BIN)/test-ref-gage: $(gagecheck_OBJS) $(TESTLIB) $(PROTO_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $^ $(PROTO_LIBS) $(LIB_TEEM) $(LIBM)

# test-phantom runs $(RTP_BIN)/rtp-phantom
$(BIN)/test-phantom: $(phcheck_OBJS) $(TESTLIB) $(PROTO_LIB) | $(BIN)/rtp-phantom
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS_ALL) -o $@ $(filter-out $(BIN)/rtp-phantom,$^) $(PROTO_LIBS) \
	    $(LIB_TEEM) $(LIB_NIFTI) $(LIBM)

-include tools/record/record.mk
