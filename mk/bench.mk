# Benchmarks' own dependencies (`make bench` is in the main Makefile): casadi for bench/bench_casadi.py.
.PHONY: bench-casadi

$(VENV)/.stamp-bench: $(VENV)/.stamp pyproject.toml
	$(PY) -m pip install -q -e '.[test,bench]'
	@touch $@

bench-casadi: setup $(VENV)/.stamp-bench
	$(PY) bench/bench_casadi.py
