# Build one bare-metal image. Called by mk/firmware.mk, once per image, after codegen has run (so that
# crmgen.mk sees the generated files):
#
#   make -f firmware/image.mk OUT=build/fw/m4-float32 CPU=m4 APP=pil GEN_DIR=build/fw/gen-float32 \
#        GLUE_DIR=build/fw/glue-float32
#
# CPU: m4 (Cortex-M4F, hard float; QEMU mps2-an386), m0plus (no FPU), or host (the host twin of the PIL
#      image: host gcc, stdio; the reference the target run is compared with).
# APP: selftest (board bring-up, no controller) or pil (the generated controllers in the fixed-rate loop).
# Every object is compiled with -fstack-usage; the link writes a map file. firmware/tools/stack_report.py reads both.

SHELL := /bin/bash
OUT ?= $(error OUT not set)
CPU ?= m4
APP ?= pil

FW_CC := arm-none-eabi-gcc
FW_CPU_m4 := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
FW_CPU_m0plus := -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft
FW_LD_m4 := firmware/ld/mps2_an386.ld
FW_LD_m0plus := firmware/ld/cortex_m0plus.ld
ifeq ($(CPU),host)
FW_CC := gcc
else ifeq ($(FW_CPU_$(CPU)),)
$(error image.mk: unknown CPU '$(CPU)' (m4, m0plus or host))
endif

FW_WARN := -Wall -Wextra -Werror -pedantic -Wconversion -Wdouble-promotion -Wshadow
FW_OPT := -Os -g -ffunction-sections -fdata-sections -fno-common -fstack-usage
# --gc-sections drops what nothing reaches; FW_GC= (empty) links every object whole, as a firmware without the
# flag does (tests/test_pil_float_free.py: a fixed-point image then still references no float helper).
FW_GC ?= -Wl,--gc-sections
CFLAGS := -std=c99 -ffp-contract=off $(FW_CPU_$(CPU)) $(FW_OPT) $(FW_WARN) -Ifirmware/src
LDFLAGS := $(FW_CPU_$(CPU)) -nostartfiles -specs=nano.specs -Lfirmware/ld -T$(FW_LD_$(CPU)) \
           $(FW_GC) -Wl,-Map=$(OUT)/image.map -Wl,--no-warn-rwx-segments
LDLIBS := -lm -lc -lgcc
ifeq ($(CPU),host)
# Same language and float rules as the target; -O2 rather than -Os: the host run is only the reference.
CFLAGS := -std=c99 -ffp-contract=off -O2 -g $(FW_WARN) -Ifirmware/src
LDFLAGS :=
LDLIBS :=
endif

BOARD_SRCS := $(addprefix firmware/src/,startup.c semihost.c fw_loop.c fw_text.c fw_window.c)

ifeq ($(APP),selftest)
SRCS := $(BOARD_SRCS) firmware/src/selftest_main.c
else ifeq ($(APP),pil)
CRMGEN_GEN_DIR := $(GEN_DIR)
CRMGEN_RUNTIME_DIR := c_runtime
include firmware/crmgen.mk
# FW_MATH_CFLAGS: floating-point flags added after crmgen's, to build an image as a firmware with other math
# flags would (tests/test_pil_controllers.py: PX4's, fused multiply-adds).
CFLAGS += $(CRMGEN_CFLAGS) $(CRMGEN_INCLUDES) -I$(GLUE_DIR) $(FW_MATH_CFLAGS)
LDLIBS := $(CRMGEN_LDLIBS) $(LDLIBS)
ifeq ($(CPU),host)
SRCS := firmware/host/pil_host.c firmware/src/pil_core.c $(CRMGEN_SOURCES)
else
SRCS := $(BOARD_SRCS) firmware/src/pil_core.c firmware/src/pil_main.c $(CRMGEN_SOURCES)
endif
DEPS_EXTRA := $(CRMGEN_HEADERS) $(GLUE_DIR)/fw_axes.h
else
$(error image.mk: unknown APP '$(APP)' (selftest or pil))
endif

OBJS := $(patsubst %.c,$(OUT)/obj/%.o,$(SRCS))

all: $(OUT)/image.elf

$(OUT)/obj/%.o: %.c $(wildcard firmware/src/*.h) $(DEPS_EXTRA) firmware/image.mk
	@mkdir -p $(@D)
	$(FW_CC) $(CFLAGS) -c $< -o $@

ifeq ($(CPU),host)
$(OUT)/image.elf: $(OBJS)
	$(FW_CC) $(OBJS) -o $@
else
$(OUT)/image.elf: $(OBJS) $(FW_LD_$(CPU)) firmware/ld/sections.ld
	$(FW_CC) $(LDFLAGS) $(OBJS) $(LDLIBS) -o $@
	arm-none-eabi-size $@
endif

.PHONY: all
