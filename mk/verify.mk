# Verification: static analysis, Frama-C Eva, libFuzzer, SIL fault scenarios. Everything is generated
# into build/verify/ (codegen into build/verify/gen-<numeric>, never build/gen).
#
#   make verify            static analysis (cppcheck + MISRA, clang-tidy, gcc -fanalyzer) against
#                          verify/misra-deviations.txt, Eva on both steps (0 alarms required on the fixed-point
#                          step), fuzz replay of the committed corpora and FUZZ_S seconds of fuzzing per target;
#                          exit non-zero on any unlisted finding, Eva alarm on the fixed-point step or crash
#   make fuzz FUZZ_S=60    each fuzzer for FUZZ_S seconds (default 60)
#   make sil-faults        fault scenarios and the parameter-drift runs in the SIL, both back-ends: build/sil/faults.md
#   make mutation          seeded defects at every stage (synthesis, discretisation, IR, fixed point, C, runtime),
#                          both axes, x checks (codegen, back-to-back, frequency, the record-based checks of
#                          verify/independent.py, Eva, fuzz): build/verify/mutation.md; exit non-zero if a defect is
#                          caught by no check or by other checks than verify/mutation.py CAUGHT_BY says.
#                          MUTATION_ARGS narrows it (e.g. --skip eva --skip fuzz, --stage IR, --axis lateral)
#                          or goes on with an interrupted run (--resume: build/verify/mutation/rows-all.json is
#                          written after every defect)
FUZZ_S ?= 60
VERIFY_FUZZ_S ?= 20

.PHONY: verify verify-static verify-eva fuzz fuzz-replay sil-faults mutation

verify-static: setup
	$(PY) -m verify.static

verify-eva: setup
	$(PY) -m verify.eva

fuzz-replay: setup
	$(PY) -m verify.fuzz replay

fuzz: setup
	$(PY) -m verify.fuzz run --seconds $(FUZZ_S)

# Every part runs even when an earlier one fails, so one report shows all of it; the exit status is the worst.
verify: setup
	@rc=0; \
	$(PY) -m verify.static || rc=1; \
	$(PY) -m verify.eva || rc=1; \
	$(PY) -m verify.fuzz replay || rc=1; \
	$(PY) -m verify.fuzz run --seconds $(VERIFY_FUZZ_S) || rc=1; \
	if [ $$rc -ne 0 ]; then echo "make verify: FAILED (reports in build/verify/)"; else echo "make verify: clean"; fi; \
	exit $$rc

sil-faults: setup
	$(PY) -m verify.faults

MUTATION_ARGS ?=
mutation: setup
	$(PY) -m verify.mutation $(MUTATION_ARGS)
