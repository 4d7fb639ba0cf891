# rtpara top-level Makefile: plain GNU make. Each stage folder has a module.mk
# that says what it builds and what it needs (Teem's GNUmakefile style).
# `make` builds every executable into bin/; `make check` runs every test.

.DEFAULT_GOAL := all
SHELL := /bin/bash

PREFIX ?= /usr/local
CC ?= cc
SAN ?=
OPT ?= -O2

WARN := -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes \
        -Wmissing-prototypes -Werror
# nifticlib's headers include <znzlib.h> without their folder.
CFLAGS_BASE := -std=c11 $(OPT) -g $(WARN) -D_GNU_SOURCE -I. -isystem /usr/include/nifti -MMD -MP
ifneq ($(SAN),)
CFLAGS_BASE += -fsanitize=$(SAN) -fno-omit-frame-pointer -fno-sanitize-recover=all
LDFLAGS_BASE += -fsanitize=$(SAN)
endif
# Build outputs of a sanitizer build live apart so the two never mix.
BUILD := build$(if $(SAN),-san)
BIN := bin$(if $(SAN),-san)

CFLAGS_ALL = $(CFLAGS_BASE) $(CFLAGS)
LDFLAGS_ALL = $(LDFLAGS_BASE) $(LDFLAGS)

# Libraries, from pkg-config where the package ships a .pc file.
PKG_ZMQ := $(shell pkg-config --libs libzmq 2>/dev/null || echo -lzmq)
PKG_PNG := $(shell pkg-config --libs libpng 2>/dev/null || echo -lpng)
PKG_OSMESA := $(shell pkg-config --libs osmesa 2>/dev/null || echo -lOSMesa)
PKG_EGL := -lEGL -lOpenGL
PKG_GLFW := $(shell pkg-config --libs glfw3 2>/dev/null || echo -lglfw)
PKG_GLEW := $(shell pkg-config --libs glew 2>/dev/null || echo -lGLEW -lGL)
LIB_TEEM := -lteem
LIB_NIFTI := -lnifti2 -lznz -lz
LIBM := -lm

# Module fragments append to these.
PROGS :=
CHECK_PROGS :=
CHECK_SCRIPTS :=
BENCH_SCRIPTS :=
FUZZ_TARGETS :=
SHADERS :=
ALL_OBJS :=

# The test library (phantoms, reference renderer; tools/module.mk builds it),
# named here so modules included before tools/ can use it.
TESTLIB := $(BUILD)/libtestlib.a

# obj-of: source files -> object files in $(BUILD)
obj-of = $(patsubst %.c,$(BUILD)/%.o,$(1))

$(BUILD)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) $($(firstword $(subst /, ,$<))_CFLAGS) -c $< -o $@

include proto/module.mk
include $(filter-out proto/module.mk,$(sort $(wildcard */module.mk)))

-include $(ALL_OBJS:.o=.d)

.PHONY: all check memcheck lint bench demo install deps clean fuzz shaders-check headers-check

all: $(PROTO_LIB) $(PROGS) $(CHECK_PROGS)

deps:
	@scripts/install-deps.sh --check-quiet || scripts/install-deps.sh

shaders-check: $(SHADERS)
	@scripts/check-shaders.sh $(SHADERS)

headers-check:
	@scripts/check-headers.sh $(CC) "$(CFLAGS_BASE)"

check: deps
	@$(MAKE) --no-print-directory all
	@scripts/run-tests.sh "$(BIN)" $(CHECK_PROGS) -- $(CHECK_SCRIPTS)

memcheck: deps
	@$(MAKE) --no-print-directory all
	@RTP_MEMCHECK=1 scripts/run-tests.sh "$(BIN)" $(CHECK_PROGS) --

lint:
	@scripts/lint.sh

bench: deps
	@$(MAKE) --no-print-directory all OPT=-O3
	@for b in $(BENCH_SCRIPTS); do echo "== $$b"; $$b || exit 1; done

demo: deps
	@$(MAKE) --no-print-directory all
	@scripts/demo.sh

install: all
	install -d $(DESTDIR)$(PREFIX)/bin
	install -m 0755 $(PROGS) scripts/rtpara $(DESTDIR)$(PREFIX)/bin/
	install -d $(DESTDIR)$(PREFIX)/lib/rtpara
	install -m 0644 scripts/lib/remote.sh $(DESTDIR)$(PREFIX)/lib/rtpara/

clean:
	rm -rf build build-san bin bin-san
