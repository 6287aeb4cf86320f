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
# float expressions into fused multiply-adds (the PIL comparison against the host run assumes it).
# Run codegen into a directory of its own: every .c file in it is compiled.

CRMGEN_GEN_DIR ?= build/gen
CRMGEN_RUNTIME_DIR ?= c_runtime

ifeq ($(wildcard $(CRMGEN_GEN_DIR)/manifest.json),)
$(error crmgen.mk: no $(CRMGEN_GEN_DIR)/manifest.json: run crmgen codegen first)
endif
ifeq ($(wildcard $(CRMGEN_GEN_DIR)/crm_runtime.h $(CRMGEN_RUNTIME_DIR)/crm_runtime.h),)
$(error crmgen.mk: crm_runtime.h neither in $(CRMGEN_GEN_DIR) nor in $(CRMGEN_RUNTIME_DIR))
endif

# codegen copies the runtime into its output directory (manifest.json lists it): a runtime file present
# there wins over the one in CRMGEN_RUNTIME_DIR, so the generated code always builds against the runtime
# it was generated with.
_crmgen_gen_c := $(sort $(wildcard $(CRMGEN_GEN_DIR)/*.c))
_crmgen_rt_c := $(filter-out $(addprefix $(CRMGEN_RUNTIME_DIR)/,$(notdir $(_crmgen_gen_c))),\
                  $(sort $(wildcard $(CRMGEN_RUNTIME_DIR)/*.c)))
CRMGEN_SOURCES := $(_crmgen_gen_c) $(_crmgen_rt_c)
CRMGEN_HEADERS := $(sort $(wildcard $(CRMGEN_GEN_DIR)/*.h)) $(sort $(wildcard $(CRMGEN_RUNTIME_DIR)/*.h))
CRMGEN_INCLUDES := -I$(CRMGEN_GEN_DIR) -I$(CRMGEN_RUNTIME_DIR)
CRMGEN_CFLAGS := -std=c99 -ffp-contract=off
CRMGEN_LDLIBS := -lm
