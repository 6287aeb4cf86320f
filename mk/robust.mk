# Robustness: the input delay each controller tolerates, flown (generator/delaytolerance.py), for the SIL's
# GHV design and the F-16; the linear figures themselves are in `crmgen design` (generator/robustness.py).
DELAY_DESIGNS ?= vehicles/ghv_m6_80kft_linearized.toml vehicles/f16_m06_15kft.toml
.PHONY: delay-margin
delay-margin: venv
	@mkdir -p build
	@for d in $(DELAY_DESIGNS); do echo "## $$d"; echo; $(PY) -m generator.delaytolerance $$d || exit 1; echo; done \
		| tee build/delay-margin.md

# The same question in the SIL (sil/delaymargin.py): the 6-DOF GHV with its actuators, the FCU over CAN, the
# surface commands delayed on their way to the plant (scenario key plant.input_delay_ms), nominal and with the
# paper's uncertainty, baseline and adaptive; the tolerated delay bisected to one period (2.5 ms).
.PHONY: delay-margin-sil
delay-margin-sil: setup-sil
	@mkdir -p build
	$(PY) -m sil.delaymargin --design $(SIL_DESIGN) --out build/delay-margin-sil --md build/delay-margin-sil.md
