# Flight-code generation: extra targets. `make codegen` itself is in the main Makefile.
.PHONY: codegen-test codegen-golden bench-codegen

codegen-test: setup
	$(PY) -m pytest -q tests/test_codegen_backtoback.py tests/test_codegen_discrete.py tests/test_codegen_output.py

# Refresh tests/golden/ from the current generator: the only way golden files change. Review the diff. The
# golden tests fail in this mode (an update never passes a run), so their exit status is ignored here.
codegen-golden: venv
	-CRMGEN_UPDATE_GOLDEN=1 $(PY) -m pytest -q tests/test_codegen_output.py -k golden
	git status --short -- tests/golden
	git diff --stat -- tests/golden

bench-codegen: setup
	$(PY) bench/bench_codegen.py

# The runtime ABI lock (generator/abi.py): `make abi-lock` rewrites c_runtime/abi.lock and abi.decl, and
# refuses while the declarations changed under the same CRM_RUNTIME_ABI. Run after bumping the number and
# refreshing the golden files (codegen-golden); review the diff of abi.decl.
.PHONY: abi-lock
abi-lock: venv
	$(PY) -m generator.abi --update
	git diff --stat -- c_runtime/abi.lock c_runtime/abi.decl
