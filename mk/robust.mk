# Robustness: the input delay each controller tolerates, flown (generator/delaytolerance.py), for the SIL's
# GHV design and the F-16; the linear figures themselves are in `crmgen design` (generator/robustness.py).
DELAY_DESIGNS ?= vehicles/ghv_m6_80kft_linearized.toml vehicles/f16_m06_15kft.toml
.PHONY: delay-margin
delay-margin: venv
	@mkdir -p build
	@for d in $(DELAY_DESIGNS); do echo "## $$d"; echo; $(PY) -m generator.delaytolerance $$d || exit 1; echo; done \
		| tee build/delay-margin.md
