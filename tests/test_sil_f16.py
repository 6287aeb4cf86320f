"""JSBSim's F-16 flown in SIL through the same flight core, FCU and bus stack as the GHV: the nominal roll and
pitch-rate steps in both FCU modes, the uncertain aircraft, a fault scenario and a short campaign."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sil import faults, report, runner, scenario
from sil_support import generated

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "vehicles" / "f16_m06_15kft.toml"
F16 = ROOT / "scenarios" / "f16"
OUT = ROOT / "build" / "sil-test-f16"
DEG = 180.0 / math.pi


def built(numeric: str = "float32"):
    from sil import build

    gen = generated(DESIGN, OUT / "gen" / numeric, numeric)
    return build.build(gen, OUT / "fcu" / numeric)


@pytest.fixture(scope="module")
def fcu_build():
    return built("float32")


@pytest.fixture(scope="module")
def roll(fcu_build, tmp_path_factory):
    sc = scenario.load(F16 / "a_nominal_roll30.toml")
    return {mode: runner.run(sc, fcu_build, tmp_path_factory.mktemp(f"roll-{mode}"), mode=mode)
            for mode in ("inproc", "process")}


@pytest.fixture(scope="module")
def pitch(fcu_build, tmp_path_factory):
    sc = scenario.load(F16 / "b_nominal_pitch_rate.toml")
    return {mode: runner.run(sc, fcu_build, tmp_path_factory.mktemp(f"pitch-{mode}"), mode=mode)
            for mode in ("inproc", "process")}


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_f16_tracks_a_30_deg_roll_command_in_both_fcu_modes(roll, mode):
    r = roll[mode]
    m = report.metrics(r)
    assert r.plant == "jsbsim:f16" and not r.diverged and r.t_end_s == pytest.approx(10.0)
    phi = r.traces["phi"] * DEG
    t = r.traces["t"]
    assert abs(phi[-1] - 30.0) < 0.3                          # on the command at the end
    assert m["settle_time_s"] is not None and m["settle_time_s"] < 3.0
    assert m["phi_overshoot_pct"] < 15.0
    assert np.max(np.abs(r.traces["q"][t > 0.5] * DEG)) < 5.0   # the pitch axis holds while it rolls
    for i, s in enumerate(("elev", "ail", "rud")):
        assert np.nanmax(np.abs(r.traces[f"pos_{s}"])) <= r.limits_deg[i] + 1e-9


@pytest.mark.parametrize("mode", ["inproc", "process"])
def test_f16_tracks_a_pitch_rate_step_in_both_fcu_modes(pitch, mode):
    r = pitch[mode]
    m = report.metrics(r)
    assert not r.diverged
    q = r.traces["q"] * DEG
    t = r.traces["t"]
    assert np.all(np.abs(q[t >= 1.5] - 3.0) < 0.15)          # within 5 % of the 3 deg/s command from 1 s after
    assert m["q_settle_time_s"] is not None and m["q_overshoot_pct"] < 15.0
    assert np.max(np.abs(r.traces["phi"] * DEG)) < 0.1         # wings stay level


def test_the_two_fcu_modes_agree_on_the_f16_within_the_encodings(roll, pitch, fcu_build, tmp_path):
    """CAN carries 1e-4 rad(/s) and 0.001 deg integers, HIL float32. Through the F-16's roll loop during the
    30 deg step (aileron on its rate limit) that is at most 0.1 deg of phi (measured 0.10 deg, p 0.31 deg/s,
    aileron 0.19 deg); with the HIL values rounded to the CAN resolutions the difference shrinks about 60x
    (measured 0.0017 deg), so the encodings, not the modes, are what differs."""
    for runs in (roll, pitch):
        a, b = runs["inproc"], runs["process"]
        n = a.traces["t"].size - 1
        assert b.traces["t"].size - 1 == n
        assert np.max(np.abs(a.traces["phi"][:n] - b.traces["phi"][:n])) * DEG < 0.2
        assert np.max(np.abs(a.traces["q"][:n] - b.traces["q"][:n])) * DEG < 0.02
        for s in ("elev", "ail", "rud"):
            assert np.max(np.abs(a.traces[f"pos_{s}"][:n] - b.traces[f"pos_{s}"][:n])) < 0.4
    sc = scenario.load(F16 / "a_nominal_roll30.toml")
    q = runner.run(sc, fcu_build, tmp_path, mode="process", hil_quantise_like_can=True)
    a = roll["inproc"]
    n = a.traces["t"].size - 1
    assert np.max(np.abs(a.traces["phi"][:n] - q.traces["phi"][:n])) * DEG < 0.01
    for s in ("elev", "ail", "rud"):
        assert np.max(np.abs(a.traces[f"pos_{s}"][:n] - q.traces[f"pos_{s}"][:n])) < 0.03


def test_an_f16_flight_repeats_byte_for_byte(fcu_build, tmp_path):
    sc = scenario.load(F16 / "d_uncertain_adaptive.toml")
    a = runner.run(sc, fcu_build, tmp_path / "a", duration_s=1.0)
    b = runner.run(sc, fcu_build, tmp_path / "b", duration_s=1.0)
    for f in ("can.blf", "ground.tlog"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    assert all(np.array_equal(a.traces[k], b.traces[k], equal_nan=True) for k in a.traces)


def test_the_uncertain_f16_is_flown_with_its_knobs_and_both_controllers_keep_it(fcu_build, tmp_path):
    """50 % effectiveness and the CG 0.5 ft aft: the trim moves (the elevator needs about twice the nominal
    increment), both controllers keep the aircraft; adaptation moves Theta. What they do is reported, not
    tuned: the bands are wide."""
    base = scenario.load(F16 / "c_uncertain_baseline.toml")
    adap = scenario.load(F16 / "d_uncertain_adaptive.toml")
    rb = runner.run(base, fcu_build, tmp_path / "b", duration_s=6.0)
    ra = runner.run(adap, fcu_build, tmp_path / "a", duration_s=6.0)
    nominal = runner.run(scenario.load(F16 / "a_nominal_roll30.toml"), fcu_build, tmp_path / "n", duration_s=0.1)
    assert "alpha 1.99" in rb.trim and "alpha 1.93" in nominal.trim   # the uncertain aircraft trims elsewhere
    for r in (rb, ra):
        assert not r.diverged and abs(r.traces["phi"][-1] * DEG - 30.0) < 1.0
    assert report.metrics(rb)["theta_norm_end"] == 0.0 and report.metrics(ra)["theta_norm_end"] > 0.1


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_an_f16_fault_is_detected_and_flown_through(numeric, tmp_path):
    fs = faults.load(F16 / "faults" / "f16_f01_rates_dropout.toml")
    assert Path(fs.design) == DESIGN
    r = faults.run(fs, built(numeric), tmp_path, duration_s=3.0)
    assert r.detected and set(r.rose()) >= {"stale", "faults_lon", "faults_lat"}
    assert not r.diverged and r.nonfinite_cmd == 0 and r.limit_violations == 0
    assert r.fault_steps > 0 and r.theta_moved_on_fault == 0 and r.logs_complete


def test_a_short_f16_campaign_flies_every_case_with_both_controllers(fcu_build, tmp_path):
    from sil.campaign import config, sim
    from sil.campaign.fullstack import run_sample

    camp = config.load(ROOT / "campaigns" / "f16_roll30.toml")
    camp = dataclasses.replace(camp, cases=3, duration_s=3.0)
    flight = sim.Flight(campaign=camp, gen=str(OUT / "gen" / "float32"))
    rows = sim.fly_batch(flight, [0, 1, 2])
    assert [(r["case"], r["controller"]) for r in rows] == [(c, k) for c in range(3) for k in ("baseline", "adaptive")]
    assert all(not r["lost"] and r["phi_rmse_deg"] > 0 for r in rows)
    assert all(r["theta_norm_lat"] == 0 for r in rows[::2]) and all(r["theta_norm_lat"] > 0 for r in rows[1::2])
    # a case's result does not depend on its batch
    assert sim.fly_batch(flight, [1]) == rows[2:4]
    # the full CAN/MAVLink stack flies the same case to the same outcome
    lines = run_sample(flight, rows, tmp_path)
    assert "Outcome agreement: 2 of 2 flights." in lines


def test_a_scenario_may_fly_off_the_designs_condition(fcu_build, tmp_path):
    """[plant] mach / altitude_ft: the aircraft is trimmed there (the FCU about that trim) and flown with the
    flight code of Mach 0.6, 15,000 ft; without them the design's condition."""
    text = (F16 / "a_nominal_roll30.toml").read_text().replace('aircraft = "f16"', 'aircraft = "f16"\nmach = 0.7\n'
                                                                 'altitude_ft = 12000.0')
    p = tmp_path / "off.toml"
    p.write_text(text)
    off = runner.run(scenario.load(p), fcu_build, tmp_path / "off", duration_s=3.0)
    on = runner.run(scenario.load(F16 / "a_nominal_roll30.toml"), fcu_build, tmp_path / "on", duration_s=0.1)
    assert "Mach 0.7, 12000 ft" in off.trim and "Mach 0.6, 15000 ft" in on.trim
    assert not off.diverged and abs(off.traces["phi"][-1] * DEG - 30.0) < 3.0
