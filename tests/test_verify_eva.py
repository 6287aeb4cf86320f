"""Frama-C Eva on the generated steps (verify/eva.py). Fixed point: from the range analysis' box (which one step
maps into itself) with any input, zero alarms, the state back in its box (x_c, Theta, u_prev, held inputs), the
commands within limits and no saturation that alters the algorithm; from any state, zero alarms. float32: zero
alarms on finite inputs, commands finite and within limits. P_set_trim and the accessors from any state (the
state read-only, so a write to it is an alarm): zero alarms, set_trim's code for every case of its inputs and the
state untouched on error, the norm non-negative (float32 from finite values: finite)."""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from verify import eva  # noqa: E402


@pytest.fixture(scope="module")
def results():
    return eva.run(any_state=True)


def _by(results, numeric, state, kind="step"):
    rs = [r for r in results if r.numeric == numeric and r.state == state and r.kind == kind]
    assert len(rs) == 2, f"{numeric} {state}: {len(rs)} runs"
    return rs


def test_fixed_point_step_has_zero_eva_alarms_from_the_box_and_from_any_state(results):
    eva.report(results, eva.OUT / "eva.md")
    bad = [f"{r.prefix} ({r.state}): {r.alarms} alarm(s):\n  " + "\n  ".join(r.alarm_lines)
           for r in _by(results, "fixed", "bounds") + _by(results, "fixed", "any") if r.alarms or r.kernel_errors
           or r.eva_errors]
    if bad:
        pytest.fail("Eva alarms on the fixed-point step (report build/verify/eva.md):\n" + "\n".join(bad),
                    pytrace=False)


def test_fixed_point_step_leaves_the_state_in_its_box_and_never_saturates_in_range(results):
    m = eva.manifest(eva.codegen("fixed"))
    n_c = {ax.prefix: ax.raw["dims"]["NC"] for ax in m.axes}
    n_u = {ax.prefix: ax.raw["dims"]["NU"] for ax in m.axes}
    for r in _by(results, "fixed", "bounds"):
        assert r.box_invariant, f"{r.prefix}: the manifest's x_c box is not the invariant one"
        inv = {k: v for k, v in r.gated.items() if k.endswith(eva.INVARIANT)}
        nosat = {k: v for k, v in r.gated.items() if k.endswith(eva.NO_SAT)}
        # one invariant assertion per controller state, one no-saturation assertion per gated call site
        assert len(inv) == n_c[r.prefix]
        # and the rate limiter's state, one per surface, back within the position limits
        prev = {k for k in r.gated if k.startswith("u_prev") and k.endswith("_within_limits")}
        assert len(prev) == n_u[r.prefix], sorted(r.gated)
        assert len(nosat) == len([s for s in r.sat_sites if not s.clamped_by]) >= 10
        unproved = {k: v for k, v in r.gated.items() if v != "Valid"}
        assert not unproved, f"{r.prefix}: assertions Eva did not prove: {unproved}"
        assert r.proven


def test_saturation_sites_left_ungated_are_only_those_a_clamp_follows(results):
    for r in _by(results, "fixed", "bounds"):
        clamped = [s for s in r.sat_sites if s.clamped_by]
        assert clamped and len(clamped) < len(r.sat_sites) / 2
        assert {s.call for s in clamped} <= {"crm_rshift_rnd64", "crm_add_sat32"}


def test_invariant_box_is_a_fixed_point_of_the_interval_step_and_contains_the_reachable_states():
    """Independent of Frama-C: the box b of generator.codegen.fixedpoint satisfies |A| b + |B| w <= b, and it
    contains every state of a long random run of the exact (float64) CRM recursion from 0."""
    from generator.codegen.fixedpoint import invariant_box

    rng = np.random.default_rng(3)
    A = np.array([[0.99, 0.05], [-0.05, 0.99]])       # a lightly damped rotation: rho(|A|) = 1.04 > 1
    assert invariant_box(A, np.eye(2), np.ones(2)) is None
    A = np.array([[0.95, 0.03], [-0.02, 0.9]])
    B = np.array([[0.1, -0.2], [0.05, 0.3]])
    w = np.array([1.0, 2.0])
    b = invariant_box(A, B, w)
    assert np.all(np.abs(A) @ b + np.abs(B) @ w <= b * (1 + 1e-12))
    x = np.zeros(2)
    for _ in range(20000):
        x = A @ x + B @ (w * rng.choice([-1.0, 1.0], size=2))
        assert np.all(np.abs(x) <= b)


def test_float32_step_commands_are_proved_finite_and_within_limits_with_zero_alarms(results):
    for r in _by(results, "float32", "bounds"):
        assert r.alarms == 0, r.alarm_lines
        cmds = {k: v for k, v in r.assertions.items() if k.endswith(("_finite", "_within_limits"))}
        assert len(cmds) == len(r.gated) and cmds and all(v == "Valid" for v in cmds.values()), f"{r.prefix}: {cmds}"
        assert len([k for k in cmds if k.startswith("u_prev")]) == len([k for k in cmds if k.endswith("_finite")])
        # the held inputs, against the float32 roundings of their declared bounds, are proved too
        held = {k: v for k, v in r.assertions.items() if k.endswith("_held_in_range")}
        assert held and all(v == "Valid" for v in held.values()), held


def test_set_trim_and_accessors_are_proved_from_any_state_with_the_state_untouched_on_error(results):
    m = {n: eva.manifest(eva.codegen(n)) for n in ("fixed", "float32")}
    for numeric, states in eva.API_STATES.items():
        dims = {ax.prefix: ax.raw["dims"] for ax in m[numeric].axes}
        for state in states:
            for r in _by(results, numeric, state, kind="api"):
                assert r.alarms == 0 and r.preconditions_open == 0, (r.prefix, state, r.alarm_lines)
                unproved = {k: v for k, v in r.gated.items() if v != "Valid"}
                assert not unproved, f"{numeric} {r.prefix} ({state}): {unproved}"
                # every case of set_trim's inputs is there: NULL, each entry below and above its range (and
                # +-Inf from any bits), all within
                d = dims[r.prefix]
                sides = 4 if state == "any-bits" else 2
                cases = [k for k in r.gated if k.startswith("set_trim_") and not k.startswith("set_trim_stores_")]
                assert len(cases) == 2 + sides * (d["NY"] + d["NU"]), cases
                norm = [k for k in r.gated if k.startswith("theta_norm_") and ("nonneg" in k)]
                assert norm, r.gated
                assert r.proven



def test_f16_fixed_point_steps_are_proved_from_their_modal_box_the_lateral_axis_included():
    """The F-16's design coordinates have no invariant box on the lateral axis (rho(|A_mm|) > 1); in the modal
    coordinates the fixed back-end computes in, Eva proves both steps from the box with zero alarms, the state
    back in its box and no saturation in range: the one-step proof carries from step to step."""
    f16 = ROOT / "vehicles" / "f16_m06_15kft.toml"
    rs = [r for r in eva.run(numerics=("fixed",), design=f16, out=eva.OUT / "f16", any_state=False)
          if r.kind == "step" and r.state == "bounds"]
    assert sorted(r.prefix for r in rs) == ["f16_lat", "f16_lon"]
    for r in rs:
        assert r.box_invariant and r.alarms == 0, (r.prefix, r.alarm_lines)
        assert any(k.endswith(eva.INVARIANT) for k in r.gated)
        assert r.proven, {k: v for k, v in r.gated.items() if v != "Valid"}


def test_fixed_step_of_a_lifted_random_plant_is_proven_from_its_box(tmp_path):
    """A held-out random tall plant (tests/randplants.py, seed 6) whose CRM pair of damping 0.30 has no invariant
    box in its two modal coordinates and is lifted onto more directions (generator/codegen/fixedpoint.py): Eva
    from the manifest's box, zero alarms, every state entry back in its box, no saturation in range."""
    from codegen_harness import write
    from generator import design, record
    from generator.codegen.generate import generate
    from randplants import design_toml, tall_plant

    f = tmp_path / "plant.toml"
    f.write_text(design_toml(*tall_plant(np.random.default_rng(6), 5, 1, 2)))
    gen = generate(record.build(design.run(f, requirements=False)), numeric="fixed")
    ma = gen.manifest["axes"][0]
    assert ma["dims"]["NC"] > ma["dims"]["NX"] + ma["dims"]["NZ"]       # the lift holds more state entries
    g = write(gen, tmp_path / "gen")
    r = eva.run_one(g, "fixed", "a", eva.manifest(g).axis("a").formats, tmp_path / "eva")
    assert r.alarms == 0 and r.kernel_errors == 0 and r.eva_errors == 0, r.alarm_lines
    inv = {k: v for k, v in r.gated.items() if k.endswith(eva.INVARIANT)}
    assert r.box_invariant and len(inv) == ma["dims"]["NC"]
    assert all(v == "Valid" for v in r.gated.values()) and r.proven
