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

-include tools/record/record.mk
