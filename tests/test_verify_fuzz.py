"""libFuzzer harnesses (verify/fuzz.py): every committed seed replays without a crash, and every target fuzzes
for a fixed number of executions from a fixed seed (ASan + UBSan, invariants of the harness) without one; executions are counted.
The step harnesses' full runs are marked long (`make test-long`); `make test` runs a tenth of them."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from verify import fuzz  # noqa: E402

# executions per target from a fixed seed: the same inputs on every run, no wall clock (the FCU harnesses run
# the cantools/MAVLink paths, about ten times slower per input than the step); `make test` runs the step
# harnesses for a tenth of their executions (their corpus reaches every counted path within it), `make
# test-long` for all of them
RUNS = {"step": 20000, "can": 3000, "mavlink": 3000, "datagrams": 3000}
SHORT_RUNS = {**RUNS, "step": 2000}
SEED = 1
TARGETS = [f"{k}-{n}" for n in ("fixed", "float32") for k in ("can", "mavlink", "datagrams")] + [
    f"step-{n}-{p}" for n in ("fixed", "float32") for p in ("ghv_lat", "ghv_lon")]


@pytest.fixture(scope="module")
def targets():
    return {t.name: t for t in fuzz.build()}


def test_every_harness_builds_with_its_committed_corpus(targets):
    assert sorted(targets) == sorted(TARGETS)
    for name in TARGETS:
        assert any((fuzz.CORPUS / name).iterdir()), f"no committed seeds for {name}"


@pytest.mark.parametrize("name", TARGETS)
def test_committed_corpus_replays_without_a_crash(targets, name):
    r = fuzz.replay(targets[name])
    assert not r.crashed, f"{name}: replay crashed, log {r.log}"


def _fuzz_finds_no_crash(target, name, runs, tmp_path):
    r = fuzz.fuzz(target, out=tmp_path, runs=runs, seed=SEED)
    print(f"{name}: {r.executions} executions (seed {SEED}), corpus {r.corpus_size}")
    assert not r.crashed, f"{name}: crash, artifacts {r.artifacts}, log {r.log}"
    assert r.executions > 0
    if name.startswith("step-"):
        # the corpus drove the step through the Theta projection, the limiters and the input checks
        assert r.reached is not None
        for k in ("projections", "limited", "input_faults"):
            assert r.reached.get(k, 0) > 0, f"{name}: corpus never reached {k} ({r.exercised}), log {r.log}"
    else:
        assert r.reached is None


@pytest.mark.parametrize("name", TARGETS)
def test_fuzzing_finds_no_crash(targets, name, tmp_path):
    _fuzz_finds_no_crash(targets[name], name, SHORT_RUNS[targets[name].kind], tmp_path)


@pytest.mark.long
@pytest.mark.parametrize("name", [t for t in TARGETS if t.startswith("step-")])
def test_fuzzing_the_full_run_finds_no_crash(targets, name, tmp_path):
    _fuzz_finds_no_crash(targets[name], name, RUNS["step"], tmp_path)
