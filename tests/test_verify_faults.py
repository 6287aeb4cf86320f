"""SIL fault scenarios (sil/faults.py, scenarios/faults/): a selection flown in full with the float32 FCU, and a
short version of the parameter-drift run. `make sil-faults` flies all of them with both back-ends and the
600 s drift run."""

import math
import sys
from dataclasses import replace
from types import SimpleNamespace
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sil import faults  # noqa: E402
from sil.scenario import ScenarioError  # noqa: E402
from verify import faults as campaign  # noqa: E402

FAULTS = ROOT / "scenarios" / "faults"


@pytest.fixture(scope="module")
def build():
    return campaign._build("float32", campaign.DESIGN)


@pytest.fixture(scope="module")
def reference(build, tmp_path_factory):
    fs = faults.load(FAULTS / "f01_rates_dropout.toml")
    return faults.run(replace(fs, name="reference", faults=()), build, tmp_path_factory.mktemp("ref"))


def test_every_fault_scenario_file_loads_and_says_how_it_is_detected():
    files = sorted(FAULTS.glob("f*.toml"))
    assert len(files) >= 15
    kinds = set()
    for f in files:
        fs = faults.load(f)
        assert fs.faults, f
        assert fs.counters or fs.undetectable, f
        kinds |= {x.kind for x in fs.faults}
    assert kinds == set(faults.KINDS), f"kinds without a scenario: {set(faults.KINDS) - kinds}"


def test_a_fault_scenario_with_an_unknown_key_is_refused(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text(f'schema = 1\nname = "x"\nbase = "{FAULTS.parent / "c_uncertain_adaptive.toml"}"\n'
                 '[[fault]]\nkind = "drop"\nframe = "IMU_RATES"\nt_start_s = 1.0\ncolour = 3\n'
                 '[expect]\ncounters = ["stale"]\n')
    with pytest.raises(ScenarioError, match="colour"):
        faults.load(p)


@pytest.mark.parametrize("name", ["f01_rates_dropout", "f04_nan_roll_rate", "f07_bad_checksum",
                                  "f11_bus_flood_10x", "f15_gcs_malformed", "f18_roll_command_beyond_envelope"])
def test_fcu_detects_the_fault_emits_no_nan_or_out_of_limit_command_and_freezes_adaptation(
        build, reference, name, tmp_path):
    fs = faults.load(FAULTS / f"{name}.toml")
    r = faults.run(fs, build, tmp_path)
    dev = campaign._deviation(r, reference)
    bad = campaign.verdict(r, dev)
    assert not bad, f"{name}: {bad}"
    assert r.detected and r.nonfinite_cmd == 0 and r.limit_violations == 0 and r.theta_moved_on_fault == 0
    assert r.logs_complete, r.logs_detail


def test_a_stuck_elevator_on_the_unstable_airframe_is_declared_lost_with_finite_commands(build, tmp_path):
    r = faults.run(faults.load(FAULTS / "f16_elevator_stuck.toml"), build, tmp_path)
    assert r.diverged and "alpha" in r.reason
    assert r.nonfinite_cmd == 0 and r.limit_violations == 0 and r.logs_complete


def test_parameter_drift_short_run_keeps_theta_inside_the_projection_bound(build, tmp_path):
    fs = faults.load(FAULTS / "d01_parameter_drift_600s.toml")
    r = faults.run(fs, build, tmp_path, duration_s=30.0)
    bounds = campaign.theta_bounds()
    assert not r.diverged, r.reason
    assert campaign.verdict(r, None, bounds) == []
    for role in ("lon", "lat"):
        th = r.traces[f"theta_norm_{role}"]
        assert th.size > 1000 and all(math.isfinite(v) for v in th)
        assert th.max() <= bounds[role]


def test_parameter_drift_with_the_dead_zone_design_does_not_grow_theta(tmp_path):
    fs = faults.load(FAULTS / "d02_parameter_drift_600s_deadzone.toml")
    own = Path(fs.design)
    b = campaign._build("float32", own, campaign.OUT / own.stem)
    r = faults.run(fs, b, tmp_path, duration_s=30.0)
    assert not r.diverged, r.reason
    assert campaign.verdict(r, None, campaign.theta_bounds(own, campaign.OUT / own.stem)) == []
    assert campaign.growth(r) == {"lon": 0.0, "lat": 0.0}


def test_drift_verdict_fails_when_theta_grows_faster_than_the_scenario_allows():
    import numpy as np

    fs = faults.load(FAULTS / "d02_parameter_drift_600s_deadzone.toml")
    t = np.linspace(0.0, 100.0, 1001)
    growing = SimpleNamespace(scenario=fs, nonfinite_cmd=0, limit_violations=0, theta_moved_on_fault=0,
                              logs_complete=True, diverged=False, reason="",
                              traces={"t": t, "theta_norm_lon": 1e-3 * t, "theta_norm_lat": 0.0 * t})
    bad = campaign.verdict(growing, None, {"lon": 400.0, "lat": 200.0})
    assert len(bad) == 1 and "Theta_lon|| grows 0.001 /s" in bad[0]


def test_injected_faults_are_counted_exactly_as_the_scenario_defines_them(build, tmp_path):
    # f01: IMU_RATES dropped over [2.0, 2.5) s at 400 Hz -> 200 stale samples, refused by both axes
    r = faults.run(faults.load(FAULTS / "f01_rates_dropout.toml"), build, tmp_path / "f01")
    assert r.rose() == {"stale": 200, "faults_lon": 200, "faults_lat": 200}
    # f09: 5 frames of an unknown identifier per tick over [2.0, 4.0) s -> 4000 rejected as bad id
    r = faults.run(faults.load(FAULTS / "f09_unknown_ids.toml"), build, tmp_path / "f09")
    assert r.rose() == {"can_bad_id": 4000, "can_rejected": 4000}


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_every_fault_scenario_short_run_passes_its_verdict(numeric):
    """A short run of every scenarios/faults/f*.toml (verify.faults.short_duration: the fault's first second
    and half a second of recovery; the whole flight where the vehicle is expected lost) with this back-end:
    detected, no NaN or out-of-limit command, Theta frozen on refused input, logs complete, expected outcome."""
    names = [f.stem for f in sorted(FAULTS.glob("f*.toml"))]
    rows, drift = campaign.campaign((numeric,), (), names, short=True,
                                    out=campaign.SIL_OUT / "faults-short")
    assert not drift and len(rows) == len(names)
    failed = {r.scenario.name: bad for r, _, bad, _ in rows if bad}
    assert not failed, failed
    lost = {r.scenario.name for r, *_ in rows if r.diverged}
    assert lost == {"f16_elevator_stuck", "f17_aileron_stuck_hardover"}


def test_the_fault_table_flies_the_readmes_19_ghv_scenarios_and_the_f16_one_with_its_own_design():
    ghv = sorted(campaign.FAULT_DIR.glob("f*.toml"))
    other = sorted(f for d in campaign.OTHER_FAULT_DIRS for f in d.glob("*.toml"))
    assert len(ghv) == 19 and len(other) == 1
    fs = faults.load(other[0])
    assert fs.design.endswith("vehicles/f16_m06_15kft.toml") and fs.base.plant_model == "jsbsim"
