# tests/fuzz: libFuzzer targets, one per tests/fuzz/fuzz_NAME.c (wildcard,
# so new targets need no edit here). Included from loader/module.mk.
#  - make all: $(BIN)/fuzz-replay-NAME = target + replay.c (no libFuzzer),
#    run by tests/fuzz/replay.sh over tests/fuzz/corpus/NAME/ in make check.
#  - make fuzz: clang -fsanitize=fuzzer,address builds $(BUILD)/fuzz/NAME;
#    run one with tests/fuzz/run.sh NAME [SECONDS].

FUZZ_SRCS := $(sort $(wildcard tests/fuzz/fuzz_*.c))
FUZZ_NAMES := $(patsubst tests/fuzz/fuzz_%.c,%,$(FUZZ_SRCS))
FUZZ_TARGETS += $(FUZZ_NAMES)
FUZZ_REPLAYS := $(addprefix $(BIN)/fuzz-replay-,$(FUZZ_NAMES))
fuzz_COMMON_OBJS := $(call obj-of,tests/fuzz/replay.c tests/fuzz/common.c)
ALL_OBJS += $(call obj-of,$(FUZZ_SRCS)) $(fuzz_COMMON_OBJS)

HELPERS += $(FUZZ_REPLAYS)
CHECK_SCRIPTS += tests/fuzz/replay.sh

$(FUZZ_REPLAYS): $(BIN)/fuzz-replay-%: $(BUILD)/tests/fuzz/fuzz_%.o $(fuzz_COMMON_OBJS) \
                 $(LOADER_LIB) $(PROTO_LIB)
	$(call link,$(LOADER_LIBS))

FUZZ_CC ?= clang
FUZZ_CFLAGS := -std=c11 -g -O1 $(CPPFLAGS_BASE) \
               -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer
fuzz: $(addprefix $(BUILD)/fuzz/,$(FUZZ_NAMES))

$(BUILD)/fuzz/%: tests/fuzz/fuzz_%.c tests/fuzz/common.c $(loader_LIB_SRCS) \
                 $(proto_SRCS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -o $@ $^ $(LOADER_LIBS)
