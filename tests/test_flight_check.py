"""The design-time flight check (generator/flightcheck.py) and the requirements crmgen design holds an axis to.

* The batch model it flies is FloatModel (the float64 model the C is held to), flight by flight;
* its steady state agrees with the continuous-time closed loop's (a zero-order hold keeps the DC gain);
* it fails where the flight fails: a command the surfaces cannot hold, a limit cycle, a steady-state error;
* every committed design's holdable steps reach their command (the integrator clamp cuts off none);
* requirements: margins below the level warn (or fail), a trim near a stop warns, bad values are one line.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from codegen_harness import ROOT, committed_design, committed_record, sequences
from generator import design, flightcheck, record
from generator.codegen import discretize
from generator.codegen.reference import FloatBatch, FloatModel
from generator.errors import DesignFileError

COMMITTED = ["vehicles/ghv_m6_80kft_linearized.toml", "vehicles/f16_m06_15kft.toml",
             "vehicles/ghv_m6_80kft_linearized_deadzone.toml"]
# every committed design whose certificate passes (the Appendix as printed fails on its lateral axis' cond P)
PASSING = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "vehicles").glob("*.toml") if p.name != "ghv_m6_80kft.toml")


def _axis(design_file: str, axis: str):
    rec = committed_record(design_file)
    return rec, discretize.build(rec, axis, recorded=rec["axes"][axis]["flight_code"]["discrete"])


@pytest.mark.parametrize("design_file,axis", [("vehicles/ghv_m6_80kft_linearized.toml", "lateral"),
                                              ("vehicles/f16_m06_15kft.toml", "longitudinal")])
def test_the_batch_model_is_float_model_flight_by_flight(design_file, axis):
    _, d = _axis(design_file, axis)
    kinds = ("random", "saturating", "faults")
    seqs = [sequences(d, 600, 7 + i, kind) for i, kind in enumerate(kinds)]
    B = len(seqs)
    batch = FloatBatch(d, B)
    trims = np.array([[0.0] * d.m, [1.5] * d.m, [-2.0] * d.m])
    batch.set_trim(trims)
    singles = []
    for b in range(B):
        m = FloatModel(d)
        assert m.set_trim(np.zeros(d.ell), trims[b]) == 0
        singles.append(m)
    seen = 0
    for k in range(600):
        y = np.stack([s[0][k] for s in seqs])
        z = np.stack([s[1][k] for s in seqs])
        a = np.array([bool(s[2][k]) for s in seqs])
        ub, sb = batch.step(y, z, a)
        for b in range(B):
            u1, s1 = singles[b].step(y[b], z[b], a[b])
            assert np.allclose(ub[b], u1, rtol=1e-9, atol=1e-9), (k, b, ub[b], u1)
            assert sb[b] == s1, (k, b, hex(sb[b]), hex(s1))
            seen |= s1
    for b in range(B):
        assert np.allclose(batch.theta[b], singles[b].theta, rtol=1e-7, atol=1e-9)
    assert seen & 0x3f                                      # limits, faults and adaptation were exercised


@pytest.mark.parametrize("design_file", COMMITTED[:2])
def test_the_steady_state_is_the_continuous_closed_loops(design_file):
    rec = committed_record(design_file)
    for axis in rec["axes"]:
        _, d = _axis(design_file, axis)
        for eff in (1.0, 0.5):
            r = 0.3 * d.z_max
            xc, u = flightcheck.steady_state(d, eff, r, np.zeros(d.m))
            # continuous: plant x_p' = Ap x_p + Bp eff u, controller x_c' = Ac x_c + Bc [r; Cp x_p; r - E Cp x_p]
            n_e, ell = d.n_e, d.ell
            Bz, By, Bv = d.Bc[:, :n_e], d.Bc[:, n_e:n_e + ell], d.Bc[:, n_e + ell:]
            Kc = np.hstack([d.Kx.T, np.zeros((d.m, n_e))])
            A = np.block([[d.Ap, eff * d.Bp @ Kc], [(By - Bv @ d.E) @ d.Cp, d.Ac - Bv @ d.Dz @ Kc]])
            sol = np.linalg.solve(A, -np.concatenate([np.zeros(d.n_p), (Bz + Bv) @ r]))
            assert np.allclose(xc, sol[d.n_p:], rtol=1e-6, atol=1e-9 * np.max(np.abs(sol)))
            assert np.allclose(u, Kc @ sol[d.n_p:], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("design_file", PASSING)
def test_every_holdable_step_of_a_committed_design_reaches_its_command(design_file):
    d_obj = committed_design(design_file)
    for name, ax in d_obj["axes"].items():
        fc = ax["flight_check"]
        assert fc["ok"], (name, fc["failures"])
        for f in fc["flights"]:
            if f["holdable"]:
                assert f["outcome"] == "ok" and abs(f["steady_state_error_pct"]) < 2.0, (name, f)
        assert ax["checks"]["flight_check"]["ok"]


def _modified(design_file: str, edit) -> dict:
    """A design object of a committed design with its synthesis kept and ``edit`` applied before the checks."""
    rec = record.as_design(copy.deepcopy(committed_record(design_file)))
    edit(rec)
    return rec


def test_a_command_range_the_surfaces_cannot_hold_fails_naming_the_surface_and_what_it_needs():
    def wide(rec):
        rec["axes"]["longitudinal"]["signals"]["regulated"][0].update(cmd_min=-0.25, cmd_max=0.25)
    rec = _modified("vehicles/ghv_m6_80kft_linearized.toml", wide)
    fc = flightcheck.check_axis(rec, "longitudinal")
    assert not fc["ok"]
    msg = next(f for f in fc["failures"] if "not holdable" in f and "at 60% effectiveness" in f and "+0.25" in f)
    assert msg.startswith("q step +0.25 rad/s (100% of the command range) at 60% effectiveness needs elevator at")
    needed = float(msg.split("needs elevator at ")[1].split()[0])
    # independent: the design plant's DC gain from elevator to q, at 60 %, for 0.25 rad/s; plus the trim
    d = discretize.build(rec, "longitudinal")
    dc = -(d.Cp @ np.linalg.solve(d.Ap, d.Bp))[0, 0] * 0.6
    trim = rec["condition"]["elevator_trim_deg"]
    assert needed == pytest.approx(trim + 0.25 / dc, rel=1e-3)


def test_a_rate_limit_the_loop_cannot_live_with_is_a_limit_cycle():
    def slow(rec):
        for s in rec["axes"]["lateral"]["signals"]["inputs"]:
            s["rate_max"] = 40.0                                # deg/s, two thirds of the F-16's aileron's
    fc = flightcheck.check_axis(_modified("vehicles/f16_m06_15kft.toml", slow), "lateral")
    full = [f for f in fc["flights"] if f["fraction"] == 1.0 and f["effectiveness"] == 1.0]
    assert {f["outcome"] for f in full} == {"limit cycle"}, full
    assert all(f["surface_swing_pct"] > 50.0 for f in full)  # the surfaces bang from stop to stop
    assert any("phi step +1.2 rad (100%), 100% effectiveness, baseline: limit cycle" in f for f in fc["failures"])
    small = [f for f in fc["flights"] if f["fraction"] == 0.25]
    assert {f["outcome"] for f in small} == {"ok"}           # 25 % steps stay within what the rates allow


def test_an_integrator_clamped_below_what_a_step_needs_is_a_steady_state_error():
    rec = committed_record("vehicles/f16_m06_15kft.toml")
    d = discretize.build(rec, "longitudinal", recorded=rec["axes"]["longitudinal"]["flight_code"]["discrete"])
    xc, _ = flightcheck.steady_state(d, 1.0, d.z_max * 1.0, np.zeros(d.m))
    tight = discretize.DiscreteAxis(**{**d.__dict__, "xe_max": 0.5 * np.abs(xc[d.n:])})
    fc = flightcheck.check_axis(rec, "longitudinal", tight)
    full = [f for f in fc["flights"] if f["fraction"] == 1.0 and f["effectiveness"] == 1.0 and not f["adaptive"]]
    assert full and all(f["outcome"] == "steady-state error" for f in full), full
    assert all(f["steady_state_error_pct"] < -5.0 for f in full if f["command"] > 0)


def test_the_integrator_clamp_covers_what_every_command_of_the_range_needs_at_rest():
    for design_file in COMMITTED[:2]:
        d_obj = committed_design(design_file)
        for name in d_obj["axes"]:
            d = discretize.build(d_obj, name)
            eff = d_obj["axes"][name]["requirements"]["effectiveness"]
            for lam in (1.0, eff):
                for sign in (1.0, -1.0):
                    r = np.where(sign > 0, d.z_max, d.z_min)
                    ss = flightcheck.steady_state(d, lam, r, np.zeros(d.m))
                    assert np.all(np.abs(ss[0][d.n:]) < d.xe_max), (design_file, name, lam)


def _design_with(tmp_path, text_edit) -> str:
    src = (ROOT / "vehicles" / "f16_m06_15kft.toml").read_text()
    f = tmp_path / "d.toml"
    f.write_text(text_edit(src))
    return str(f)


def test_margins_below_the_requirement_warn_and_fail_the_certificate_when_so_set(tmp_path):
    f = _design_with(tmp_path, lambda s: s + '\n[axes.lateral.requirements]\ngain_margin_db = 60.0\n')
    ax = design.run(f)["axes"]["lateral"]
    assert any(w.startswith("margins below the requirement of +-60 dB and 45 deg") for w in ax["warnings"])
    assert ax["certificate_ok"] and "margin_requirement" not in ax["checks"]
    f = _design_with(tmp_path, lambda s: s + '\n[axes.lateral.requirements]\ngain_margin_db = 60.0\n'
                                             'margins = "fail"\n')
    d = design.run(f)
    assert not d["axes"]["lateral"]["checks"]["margin_requirement"]["ok"] and not d["certificate_ok"]


def test_a_trim_near_a_stop_warns_with_the_share_of_travel_it_uses(tmp_path):
    f = _design_with(tmp_path, lambda s: s.replace("elevator_trim_deg = ", "elevator_trim_deg = 22.0 # ", 1))
    ax = design.run(f)["axes"]["longitudinal"]
    share = 22.0 / 24.981
    assert f"trim: elevator at +22.00 deg uses {share:.0%} of its travel on that side (more than 80%)" in ax["warnings"]
    assert ax["trim_headroom"][0]["share"] == pytest.approx(share)


@pytest.mark.parametrize("line,msg", [('flight_check = "maybe"', "flight_check: expected one of fail, warn"),
                                       ("effectiveness = 1.5", "effectiveness: must be <= 1, got 1.5"),
                                       ("trim_headroom = 0", "trim_headroom"),
                                       ("speed = 1", "speed")])
def test_a_bad_requirement_is_a_one_line_error_naming_the_key(tmp_path, line, msg):
    f = _design_with(tmp_path, lambda s: s + f"\n[axes.lateral.requirements]\n{line}\n")
    with pytest.raises(DesignFileError, match=rf"d\.toml: axes\.lateral\.requirements\.") as exc:
        design.run(f)
    assert msg in str(exc.value) and "\n" not in str(exc.value)


def test_a_failed_flight_check_set_to_warn_leaves_the_certificate_to_the_paper(tmp_path):
    def wide(s):
        return s.replace('{ name = "q", unit = "rad/s", cmd_min = -0.5, cmd_max = 0.5 }',
                         '{ name = "q", unit = "rad/s", cmd_min = -3.0, cmd_max = 3.0 }')
    f = _design_with(tmp_path, wide)
    d = design.run(f)
    assert not d["axes"]["longitudinal"]["flight_check"]["ok"] and not d["certificate_ok"]
    f = _design_with(tmp_path, lambda s: wide(s) + '\n[axes.longitudinal.requirements]\nflight_check = "warn"\n')
    d = design.run(f)
    ax = d["axes"]["longitudinal"]
    assert not ax["flight_check"]["ok"] and ax["certificate_ok"] and "flight_check" not in ax["checks"]
    assert any(w.startswith("flight check: q step +3 rad/s") for w in ax["warnings"])
    assert math.isfinite(ax["timing_s"]["requirements"])
