# crmgen.mk: add crmgen's generated flight code and its C runtime to a firmware Makefile.
#
#   CRMGEN_GEN_DIR := path/to/gen        # what `crmgen codegen DESIGN -o DIR --numeric ...` wrote
#   CRMGEN_RUNTIME_DIR := path/to/c_runtime
#   include path/to/crmgen.mk
#   SRCS += $(CRMGEN_SOURCES)
#   CFLAGS += $(CRMGEN_CFLAGS) $(CRMGEN_INCLUDES)
#   LDLIBS += $(CRMGEN_LDLIBS)
#
# The generated code is plain C99 with static memory: compile it with the firmware's own CPU and
# optimisation flags. CRMGEN_CFLAGS holds only what its numerics depend on: C99, and no contraction of
# float expressions into fused multiply-adds (the PIL comparison against the host run assumes it). The
# float32 runtime refuses to compile under -ffast-math (-Ofast) and -ffinite-math-only: a firmware built with
# them compiles CRMGEN_SOURCES with -fno-fast-math (firmware/README.md, "Compiler flags").
#
# CRMGEN_SOURCES are the C files manifest.json lists: the generated modules and the runtime source of their
# back-end only (crm_runtime_float32.c or crm_runtime_fixed.c), so a fixed-point image holds no float code
# and needs no float helper of libgcc, with or without --gc-sections.

CRMGEN_GEN_DIR ?= build/gen
CRMGEN_RUNTIME_DIR ?= c_runtime

ifeq ($(wildcard $(CRMGEN_GEN_DIR)/manifest.json),)
$(error crmgen.mk: no $(CRMGEN_GEN_DIR)/manifest.json: run crmgen codegen first)
endif

# The file names the manifest lists ("path": "NAME" entries of its files list; codegen writes one per line).
_crmgen_files := $(shell sed -n 's/^ *"path": "\([^"/]*\)",\{0,1\}$$/\1/p' $(CRMGEN_GEN_DIR)/manifest.json)
ifeq ($(filter %.c,$(_crmgen_files)),)
$(error crmgen.mk: $(CRMGEN_GEN_DIR)/manifest.json lists no C source: regenerate with crmgen codegen)
endif
# codegen copies its back-end's runtime files into its output directory: a listed file present there wins
# over the one in CRMGEN_RUNTIME_DIR, so the generated code always builds against the runtime it was
# generated with.
_crmgen_find = $(firstword $(wildcard $(CRMGEN_GEN_DIR)/$(1) $(CRMGEN_RUNTIME_DIR)/$(1)))
_crmgen_missing := $(strip $(foreach f,$(_crmgen_files),$(if $(call _crmgen_find,$(f)),,$(f))))
ifneq ($(_crmgen_missing),)
$(error crmgen.mk: $(CRMGEN_GEN_DIR)/manifest.json lists $(_crmgen_missing), neither in $(CRMGEN_GEN_DIR) nor in $(CRMGEN_RUNTIME_DIR))
endif
CRMGEN_SOURCES := $(foreach f,$(filter %.c,$(_crmgen_files)),$(call _crmgen_find,$(f)))
CRMGEN_HEADERS := $(foreach f,$(filter %.h,$(_crmgen_files)),$(call _crmgen_find,$(f)))
CRMGEN_INCLUDES := -I$(CRMGEN_GEN_DIR) -I$(CRMGEN_RUNTIME_DIR)
CRMGEN_CFLAGS := -std=c99 -ffp-contract=off
CRMGEN_LDLIBS := -lm
