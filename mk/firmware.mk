# Firmware integration: bare-metal images of the generated controllers and processor-in-the-loop
# under QEMU. Everything lands in build/fw/; codegen runs into build/fw/gen-<numeric> (never build/gen).
#
#   make firmware     codegen (float32, fixed) + images: m4-float32, m4-fixed (Cortex-M4F, mps2-an386),
#                     m0plus-fixed (Cortex-M0+, no FPU), the selftest images and the host twins
#   make pil          run every image under QEMU against its host twin and compare (firmware/tools/fw_pil.py)
#   make fw-report    size and worst-case stack per module (firmware/tools/stack_report.py)
#
# FW_DESIGN: the design the images are built from ($(DESIGN) by default). If codegen refuses it (the
# Appendix design's lateral axis fails its certificate: cond(P)), codegen runs again with --force and every
# output names the build FORCED (fit for build, size and PIL equivalence, not for flight).

FW := build/fw
FW_DESIGN ?= $(DESIGN)
FW_NUMERICS := float32 fixed
FW_CODEGEN_DEPS := $(FW_DESIGN) $(shell find generator templates c_runtime -type f \( -name '*.py' -o -name '*.j2' -o -name '*.c' -o -name '*.h' \) 2>/dev/null)
FW_SRC_DEPS := $(wildcard firmware/src/*.c firmware/src/*.h firmware/ld/*.ld firmware/host/*.c) \
               firmware/image.mk firmware/crmgen.mk

.PHONY: firmware fw-selftest fw-plugin pil fw-report fw-clean

# Codegen into a directory of our own. A refusal (exit status 2: a check failed) is retried with --force and
# said so loudly; any other failure stops the build with codegen's log.
$(FW)/gen-%/manifest.json: $(FW_CODEGEN_DEPS) | venv
	@rm -rf $(FW)/gen-$*; mkdir -p $(FW)
	@rc=0; $(CRMGEN) codegen $(FW_DESIGN) -o $(FW)/gen-$* --numeric $* > $(FW)/codegen-$*.log 2>&1 || rc=$$?; \
	if [ $$rc -eq 2 ]; then \
	  echo "firmware: codegen refused $(FW_DESIGN) ($*): $$(tail -1 $(FW)/codegen-$*.log)"; \
	  echo "firmware: building it with --force: FORCED build, for build, size and PIL equivalence only"; \
	  rm -rf $(FW)/gen-$*; rc=0; \
	  $(CRMGEN) codegen $(FW_DESIGN) -o $(FW)/gen-$* --numeric $* --force > $(FW)/codegen-$*.log 2>&1 || rc=$$?; \
	fi; \
	if [ $$rc -ne 0 ]; then cat $(FW)/codegen-$*.log; rm -rf $(FW)/gen-$*; exit 1; fi

$(FW)/glue-%/fw_axes.h: $(FW)/gen-%/manifest.json firmware/tools/fw_axes.py generator/contract.py
	$(PY) firmware/tools/fw_axes.py $< $@

# One image per (CPU, numeric); image.mk is a sub-make so that it sees the generated files.
$(FW)/m4-%/image.elf: $(FW)/glue-%/fw_axes.h $(FW_SRC_DEPS)
	@$(MAKE) --no-print-directory -f firmware/image.mk OUT=$(FW)/m4-$* CPU=m4 APP=pil \
	  GEN_DIR=$(FW)/gen-$* GLUE_DIR=$(FW)/glue-$*

$(FW)/m0plus-%/image.elf: $(FW)/glue-%/fw_axes.h $(FW_SRC_DEPS)
	@$(MAKE) --no-print-directory -f firmware/image.mk OUT=$(FW)/m0plus-$* CPU=m0plus APP=pil \
	  GEN_DIR=$(FW)/gen-$* GLUE_DIR=$(FW)/glue-$*

$(FW)/%-selftest/image.elf: $(FW_SRC_DEPS)
	@$(MAKE) --no-print-directory -f firmware/image.mk OUT=$(FW)/$*-selftest CPU=$* APP=selftest

# The host twin: the same PIL core and generated sources, host gcc, stdio instead of semihosting.
$(FW)/host-%/image.elf: $(FW)/glue-%/fw_axes.h $(FW_SRC_DEPS)
	@$(MAKE) --no-print-directory -f firmware/image.mk OUT=$(FW)/host-$* CPU=host APP=pil \
	  GEN_DIR=$(FW)/gen-$* GLUE_DIR=$(FW)/glue-$*

$(FW)/insn_window.so: firmware/qemu/insn_window.c
	@mkdir -p $(@D)
	gcc -shared -fPIC -O2 -Wall -Wextra -Werror -fvisibility=hidden -o $@ $<

fw-selftest: $(FW)/m4-selftest/image.elf $(FW)/m0plus-selftest/image.elf
fw-plugin: $(FW)/insn_window.so

firmware: setup $(FW)/m4-float32/image.elf $(FW)/m4-fixed/image.elf $(FW)/m0plus-fixed/image.elf \
          $(FW)/host-float32/image.elf $(FW)/host-fixed/image.elf fw-selftest fw-plugin

pil: firmware
	$(PY) firmware/tools/fw_pil.py
	$(PY) firmware/tools/pil_sil.py --numeric float32
	$(PY) firmware/tools/pil_sil.py --numeric fixed

fw-report: firmware
	$(PY) firmware/tools/stack_report.py $(FW)/m4-float32 $(FW)/m4-fixed $(FW)/m0plus-fixed

fw-clean:
	rm -rf $(FW)

# Pattern-rule products that make would otherwise delete as intermediates.
.PRECIOUS: $(FW)/gen-%/manifest.json $(FW)/glue-%/fw_axes.h
