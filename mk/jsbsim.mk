# JSBSim plant (sil/jsbsim): regenerate the committed F-16 design file, run the plant's tests and benchmark.
.PHONY: jsbsim-linearized jsbsim-test jsbsim-bench jsbsim-limits

# JSBSim's F-16 at Mach 0.6, 15,000 ft: trim, both linearisations and the starting tuning (docs/jsbsim-plant.md).
jsbsim-linearized: venv
	$(CRMGEN) linearize --fdm jsbsim --aircraft f16 --mach 0.6 --altitude-ft 15000 \
		    --out vehicles/f16_m06_15kft.toml

jsbsim-test: venv
	$(PY) -m pytest -q tests/test_jsbsim_*.py

jsbsim-bench: venv
	$(PY) bench/bench_jsbsim.py

# Every installed aircraft's surface limits against JSBSim flying the unmodified aircraft (also part of `make
# test`, about 10 s): here alone, each aircraft named.
jsbsim-limits: venv
	$(PY) -m pytest -v tests/test_jsbsim_limits.py
