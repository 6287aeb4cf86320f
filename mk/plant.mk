# GHV 6-DOF plant (sil/plant): regenerate the committed linearisation, run the plant's tests and benchmark.
.PHONY: plant-linearized plant-test plant-bench

# The plant's own linearisation as a design file. The lateral X22 comes from eq. (34): with the plant's
# rigid-body phi row the lateral axis has an exact transmission zero, so Remark 4 does not apply.
plant-linearized: venv
	$(CRMGEN) linearize --mach 6 --altitude-ft 80000 --set 'axes.lateral.tuning.X22="eq34"' \
	    --out vehicles/ghv_m6_80kft_linearized.toml

plant-test: venv
	$(PY) -m pytest -q tests/test_plant_*.py

plant-bench: venv
	$(PY) bench/bench_plant.py
