# crmgen: every user-facing target does its own set-up (venv, pip, Debian packages, codegen).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
CRMGEN := $(VENV)/bin/crmgen
# The design the SIL flies and `make codegen` generates: the 6-DOF plant's own linearisation (physical phi row).
# vehicles/ghv_m6_80kft.toml is the Appendix as printed; its lateral certificate fails (cond P = 1.7e12).
DESIGN ?= vehicles/ghv_m6_80kft_linearized.toml
GEN := build/gen
NUMERIC ?= float32

# Debian packages: what the tests need (cross compilers, emulator, analysers) and what the SIL needs.
DEBS_SIL  := gcc make
DEBS_TEST := $(DEBS_SIL) gcc-arm-none-eabi libnewlib-arm-none-eabi clang clang-tidy valgrind \
             frama-c-base cppcheck qemu-system-arm libclang-rt-14-dev libfuzzer-14-dev cmake chromium

.PHONY: all setup setup-sil venv codegen sil test test-long lint firmware verify bench fuzz clean distclean

all: codegen

$(VENV)/.stamp: pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	@touch $@

venv: $(VENV)/.stamp

setup-sil: venv
	@tools/ensure-debs.sh $(DEBS_SIL)

setup: venv
	@tools/ensure-debs.sh $(DEBS_TEST)

codegen: venv
	$(CRMGEN) codegen $(DESIGN) -o $(GEN) --numeric $(NUMERIC)

# The suite on every core (pytest-xdist, at most 4 workers: each holds its own session fixtures; the groups of
# tests that share a folder of build/ are in tests/conftest.py); TEST_JOBS=0 runs it in this process.
# `make test` leaves out the tests marked long, each of which has a short run in the suite; `make test-long` runs
# them: codegen's bytes under every OpenBLAS kernel this CPU runs with 1 and 2 threads, the flight-step fuzz
# targets' full 20,000 executions, the certificate on forty random tall plants.
TEST_JOBS ?= auto
test: setup
	$(PY) -m pytest -q -n $(TEST_JOBS) --maxprocesses=4 --dist loadgroup -m "not long"

test-long: setup
	$(PY) -m pytest -q -n $(TEST_JOBS) --maxprocesses=4 --dist loadgroup -m long

# The linter and the type checker on the product code (pyproject.toml [tool.ruff], [tool.mypy]); make test runs
# both too (tests/test_lint.py).
lint: venv
	$(PY) -m ruff check generator sil review
	$(PY) -m mypy

# Benchmarks: every bench/bench_*.py, in name order, each printing its figures and target ratios. Each generates
# the flight code it measures into a folder of its own (none reads build/gen), so no codegen prerequisite.
bench: setup $(VENV)/.stamp-bench
	@for b in $(sort $(wildcard bench/bench_*.py)); do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf build

distclean: clean
	rm -rf $(VENV)

# Each area adds its own targets in mk/<area>.mk (firmware, sil, verify, bench...).
include $(sort $(wildcard mk/*.mk))
