# SIL: `make sil` flies the paper's three scenarios (Sec. V-C) with the float32 flight code;
# `make sil-fixed` the same with the fixed-point back-end; `make sil-process` in separate-process mode, on one
# CPU (crmgen sil run --one-core: the lockstep ping-pong is 3x faster without cross-core wake-ups).
# Each does its own set-up (venv + Debian packages via setup-sil) and generates its own flight code into
# build/sil/gen/<numeric> (never build/gen, which `make codegen` owns).
SIL_DESIGN ?= vehicles/ghv_m6_80kft_linearized.toml
SIL_SCENARIOS ?= scenarios/a_nominal_baseline.toml scenarios/b_uncertain_baseline.toml \
                 scenarios/c_uncertain_adaptive.toml
SIL_OUT ?= build/sil

.PHONY: sil sil-fixed sil-process sil-variants

sil: setup-sil
	$(CRMGEN) sil run $(SIL_SCENARIOS) --design $(SIL_DESIGN) --numeric float32 --out $(SIL_OUT)

sil-fixed: setup-sil
	$(CRMGEN) sil run $(SIL_SCENARIOS) --design $(SIL_DESIGN) --numeric fixed --out $(SIL_OUT)

sil-process: setup-sil
	$(CRMGEN) sil run $(SIL_SCENARIOS) --design $(SIL_DESIGN) --numeric float32 --mode process --one-core \
	    --out $(SIL_OUT)

# The same uncertain scenarios with other readings of the paper's set-up (scenarios/variants/): the FCU
# working about the nominal trim, and C_l scaled on the control terms as well.
sil-variants: setup-sil
	$(CRMGEN) sil run $(sort $(wildcard scenarios/variants/*.toml)) --design $(SIL_DESIGN) --numeric float32 \
	    --out $(SIL_OUT)/variants

# JSBSim's F-16 at Mach 0.6, 15,000 ft (vehicles/f16_m06_15kft.toml, from `crmgen linearize --fdm jsbsim`):
# nominal roll and pitch-rate steps, the uncertain aircraft (baseline, adaptive) and the edge of its trim.
F16_DESIGN ?= vehicles/f16_m06_15kft.toml
.PHONY: sil-f16
sil-f16: setup-sil
	$(CRMGEN) sil run $(sort $(wildcard scenarios/f16/*.toml)) --design $(F16_DESIGN) --numeric float32 \
	    --out $(SIL_OUT)/f16

# The held-out aircraft of the README (vehicles/{c172p_m015_5kft,737_m078_35kft,concorde_m2_55kft}.toml): nominal
# roll and pitch-rate steps and the 50 %-effectiveness pair, baseline and adaptive.
.PHONY: sil-aircraft
sil-aircraft: setup-sil
	$(CRMGEN) sil run $(sort $(wildcard scenarios/c172p/*.toml)) --design vehicles/c172p_m015_5kft.toml --out $(SIL_OUT)/c172p
	$(CRMGEN) sil run $(sort $(wildcard scenarios/737/*.toml)) --design vehicles/737_m078_35kft.toml --out $(SIL_OUT)/737
	$(CRMGEN) sil run $(sort $(wildcard scenarios/concorde/*.toml)) --design vehicles/concorde_m2_55kft.toml \
	    --out $(SIL_OUT)/concorde
