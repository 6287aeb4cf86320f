"""Frama-C Eva on the generated steps (verify/eva.py). Fixed point: zero alarms (no overflow, no undefined
behaviour, no out-of-bounds access) from the range analysis' state box with any input, and the command limits,
Theta bound and held inputs proved. float32: what Eva proves on finite inputs (commands finite and within limits)."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from verify import eva  # noqa: E402


@pytest.fixture(scope="module")
def results():
    return eva.run(any_state=False)   # the `any` state runs are reported by `make verify`, gated nowhere


def test_fixed_point_step_has_zero_eva_alarms(results):
    eva.report(results, eva.OUT / "eva.md")
    fixed = [r for r in results if r.required]
    assert len(fixed) == 2
    bad = [f"{r.prefix}: {r.alarms} alarm(s):\n  " + "\n  ".join(r.alarm_lines) for r in fixed if r.alarms]
    if bad:
        pytest.fail("Eva alarms on the fixed-point step (report build/verify/eva.md, see verify/FINDINGS.md):\n"
                    + "\n".join(bad), pytrace=False)


def test_fixed_point_step_proves_limits_theta_bound_and_held_inputs(results):
    unproved = {r.prefix: {k: v for k, v in r.gated.items() if v != "Valid"} for r in results if r.required}
    unproved = {k: v for k, v in unproved.items() if v}
    if unproved:
        pytest.fail(f"assertions Eva did not prove on the fixed-point step: {unproved}", pytrace=False)


def test_float32_step_commands_are_proved_finite_and_within_limits(results):
    fl = [r for r in results if r.numeric == "float32"]
    assert len(fl) == 2
    for r in fl:
        cmds = {k: v for k, v in r.assertions.items() if k.endswith(("_finite", "_within_limits"))}
        assert cmds and all(v == "Valid" for v in cmds.values()), f"{r.prefix}: {cmds}"

