# rtpara top-level Makefile: plain GNU make. Each stage folder has a module.mk
# that says what it builds and what it needs (Teem's GNUmakefile style).
# `make` builds every executable into bin/; `make check` runs every test.

.DEFAULT_GOAL := all
SHELL := /bin/bash

PREFIX ?= /usr/local
CC ?= cc
CXX ?= c++
SAN ?=
OPT ?= -O2

WARN := -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes \
        -Wmissing-prototypes -Werror
# nifticlib's headers include <znzlib.h> without their folder.
CPPFLAGS_BASE := -D_GNU_SOURCE -I. -isystem /usr/include/nifti
CFLAGS_BASE := -std=c11 $(OPT) -g $(WARN) $(CPPFLAGS_BASE) -MMD -MP
# C++ only where a library is C++ (GDCM: loader/volume_dicom.cpp and
# tools/phantom/write_dicom.cpp); the C warnings that apply to C++.
CXXFLAGS_BASE := -std=c++17 $(OPT) -g -Wall -Wextra -Wpedantic -Wshadow -Werror \
                 $(CPPFLAGS_BASE) -MMD -MP
ifneq ($(SAN),)
CFLAGS_BASE += -fsanitize=$(SAN) -fno-omit-frame-pointer -fno-sanitize-recover=all
CXXFLAGS_BASE += -fsanitize=$(SAN) -fno-omit-frame-pointer -fno-sanitize-recover=all
LDFLAGS_BASE += -fsanitize=$(SAN)
endif
# Build outputs of a sanitizer build live apart so the two never mix.
BUILD := build$(if $(SAN),-san)
BIN := bin$(if $(SAN),-san)

CFLAGS_ALL = $(CFLAGS_BASE) $(CFLAGS)
CXXFLAGS_ALL = $(CXXFLAGS_BASE) $(CXXFLAGS)
LDFLAGS_ALL = $(LDFLAGS_BASE) $(LDFLAGS)

# Goals that compile need the build packages: name the missing ones and how
# to install them, rather than fail later on a missing header. check,
# memcheck, bench and demo install what is missing first (through deps).
NO_BUILD_GOALS := clean deps lint check memcheck bench demo
ifneq ($(filter-out $(NO_BUILD_GOALS),$(or $(MAKECMDGOALS),all)),)
MISSING_PKGS := $(shell scripts/install-deps.sh --list-missing build)
ifneq ($(MISSING_PKGS),)
$(error packages needed to build are not installed: $(MISSING_PKGS). \
Install them with scripts/install-deps.sh (as root; otherwise it prints the apt-get command))
endif
endif

# Libraries, from pkg-config where the package ships a .pc file.
PKG_ZMQ := $(shell pkg-config --libs libzmq 2>/dev/null || echo -lzmq)
PKG_PNG := $(shell pkg-config --libs libpng 2>/dev/null || echo -lpng)
PKG_OSMESA := $(shell pkg-config --libs osmesa 2>/dev/null || echo -lOSMesa)
PKG_EGL := -lEGL -lOpenGL
PKG_GLFW := $(shell pkg-config --libs glfw3 2>/dev/null || echo -lglfw)
PKG_GLEW := $(shell pkg-config --libs glew 2>/dev/null || echo -lGLEW -lGL)
LIB_TEEM := -lteem
# nifticlib: only libnifti2 (it reads NIfTI-1 too); linking libniftiio as
# well would give two definitions of nifti_image_read.
LIB_NIFTI := -lnifti2 -lznz -lz
LIBM := -lm
# GDCM (DICOM), C++: linked only into the programs that read or write DICOM,
# by $(call link-cxx,...).
LIB_GDCM := -lgdcmMSFF -lgdcmDSED -lgdcmDICT -lgdcmIOD -lgdcmCommon
CPPFLAGS_GDCM := -isystem /usr/include/gdcm-3.0

# Module fragments append to these: PROGS (installed executables),
# CHECK_PROGS (C test programs) and CHECK_SCRIPTS (shell tests) that make
# check runs, HELPERS (programs those tests and the benches run, built by
# all), BENCH_SCRIPTS, FUZZ_TARGETS, SHADERS and ALL_OBJS (every object,
# for the dependency files).
PROGS :=
CHECK_PROGS :=
HELPERS :=
CHECK_SCRIPTS :=
BENCH_SCRIPTS :=
FUZZ_TARGETS :=
SHADERS :=
ALL_OBJS :=

# Libraries linked across folders, named here so that any module can link
# them whatever the include order: libproto (proto/module.mk, every stage
# links it), libphantom (tools/module.mk, the phantoms) and libtestlib
# (tests/module.mk, the reference renderer).
PROTO_LIB := $(BUILD)/libproto.a
PHANTOM_LIB := $(BUILD)/libphantom.a
TESTLIB := $(BUILD)/libtestlib.a

# Test programs: tests/D/test_N.c builds $(BIN)/test-D-N, N without a
# leading D (tests/proto/test_proto.c -> test-proto, tests/gui/test_gui_logic.c
# -> test-gui-logic); bin/test-* are the C tests make check runs.

# obj-of: source files -> object files in $(BUILD)
obj-of = $(patsubst %.cpp,$(BUILD)/%.o,$(patsubst %.c,$(BUILD)/%.o,$(1)))

$(BUILD)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_ALL) -c $< -o $@

$(BUILD)/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS_ALL) $(CPPFLAGS_GDCM) -c $< -o $@

# $(call link,LIBS): the recipe of an executable: the objects and archives
# among its prerequisites, in their order, then LIBS.
define link
@mkdir -p $(dir $@)
$(CC) $(LDFLAGS_ALL) -o $@ $(filter %.o %.a,$^) $(1)
endef
# The same for a program with C++ objects (the C++ runtime comes with CXX).
define link-cxx
@mkdir -p $(dir $@)
$(CXX) $(LDFLAGS_ALL) -o $@ $(filter %.o %.a,$^) $(1)
endef

# $(call archive): the recipe of a static library of its prerequisites.
define archive
@mkdir -p $(dir $@)
$(AR) rcs $@ $^
endef

# proto first (the others use its PROTO_LIBS), tests last (they link
# objects the stage modules name).
include proto/module.mk
include $(filter-out proto/module.mk tests/module.mk,$(sort $(wildcard */module.mk)))
include tests/module.mk

-include $(ALL_OBJS:.o=.d)

.PHONY: all check memcheck lint bench demo install deps clean fuzz shaders-check headers-check

all: $(PROTO_LIB) $(PROGS) $(CHECK_PROGS) $(HELPERS)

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
