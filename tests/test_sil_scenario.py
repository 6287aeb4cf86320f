"""Scenario files: the three of the paper load; every kind of mistake is one line naming the file and key."""

import subprocess
import sys
from pathlib import Path

import pytest

from sil import scenario
from sil.scenario import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
GOOD = (ROOT / "scenarios" / "c_uncertain_adaptive.toml").read_text()


def test_paper_scenarios_load_with_the_uncertainties_of_section_v_c():
    a = scenario.load(ROOT / "scenarios" / "a_nominal_baseline.toml")
    b = scenario.load(ROOT / "scenarios" / "b_uncertain_baseline.toml")
    c = scenario.load(ROOT / "scenarios" / "c_uncertain_adaptive.toml")
    assert not a.uncertain and not a.adapt
    for s in (b, c):
        assert (s.effectiveness, s.cg_shift_ft, s.cl_scale) == (0.6, 1.6, 0.1)
    assert not b.adapt and c.adapt
    for s in (a, b, c):
        assert s.setpoints[-1].phi_deg == 45.0 and all(sp.q_deg_s == 0.0 for sp in s.setpoints)


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace("duration_s = 10.0", "duration_s = -1.0"), "duration_s: must be > 0"),
    (lambda t: t.replace("cg_shift_ft = 1.6", "cg_shft_ft = 1.6"), "plant.cg_shft_ft: unknown key"),
    (lambda t: t.replace("adapt = true", ""), "fcu.adapt: missing"),
    (lambda t: t.replace("adapt = true", "adapt = 1"), "fcu.adapt: expected true or false"),
    (lambda t: t.replace('trim = "plant"', 'trim = "actual"'), "fcu.trim: expected one of nominal, plant"),
    (lambda t: t.replace("t_s = 0.5", "t_s = 0.0"), "setpoint[1].t_s: set-points must be in increasing time"),
    (lambda t: t.replace("phi_deg = 45.0", 'phi_deg = "45"'), "setpoint[1].phi_deg: expected a number"),
    (lambda t: t.replace("abs_beta_deg = 10.0", "abs_beta_deg = nan"), "diverged.abs_beta_deg: must be finite"),
    (lambda t: t.replace("nonfinite = true", "nonfinite = false"), "diverged.nonfinite"),
    (lambda t: t.replace("schema = 1", "schema = 2"), "schema: expected 1"),
    (lambda t: t + "\n[extra]\n", "extra: unknown key"),
    (lambda t: t.replace("[plant]", "[plant"), "not valid TOML"),
    (lambda t: t.replace("[plant]", '[plant]\nmodel = "xplane"'), "plant.model: expected one of ghv, jsbsim"),
    (lambda t: t.replace("[plant]", '[plant]\nmodel = "jsbsim"'), "plant.aircraft: missing"),
    (lambda t: t.replace("[plant]", '[plant]\naircraft = "f16"'), 'plant.aircraft: only for model = "jsbsim"'),
    (lambda t: t.replace("[plant]", '[plant]\nmodel = "jsbsim"\naircraft = "f16"\naircraft_dir = "nowhere"'),
     "plant.aircraft_dir: no folder"),
    (lambda t: t.replace("[plant]", "[plant]\nmass_scale = 3.0"), "plant.mass_scale: must be <= 2"),
    (lambda t: t.replace("[plant]", "[plant]\nmach = false"), "plant.mach: expected a number"),
    (lambda t: t.replace("[plant]", "[plant]\naltitude_ft = 1e6"), "plant.altitude_ft: must be <= 300000"),
    (lambda t: t.replace("[plant]", "[plant]\neffectiveness_rudder = 0.0"), "plant.effectiveness_rudder: must be > 0"),
    (lambda t: t.replace("[plant]", "[plant]\ninput_delay_ms = -2.5"), "plant.input_delay_ms: must be >= 0"),
    (lambda t: t.replace("[plant]", '[plant]\ninput_delay_ms = "5"'), "plant.input_delay_ms: expected a number"),
    (lambda t: t.replace("[plant]", "[plant]\ninput_delay_ms = inf"), "plant.input_delay_ms: must be finite"),
    (lambda t: t.replace("[plant]", "[plant]\ninput_delay_ms = 1002.5"), "plant.input_delay_ms: must be <= 1000"),
    (lambda t: t.replace("[plant]", "[plant]\ninput_delay_ms = true"), "plant.input_delay_ms: expected a number"),
])
def test_scenario_mistakes_name_the_file_and_key(tmp_path, edit, key):
    p = tmp_path / "bad.toml"
    p.write_text(edit(GOOD))
    with pytest.raises(ScenarioError) as exc:
        scenario.load(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: ") and key in msg and "\n" not in msg


def test_input_delay_is_read_in_ms_and_counted_in_whole_periods(tmp_path):
    p = tmp_path / "d.toml"
    p.write_text(GOOD.replace("[plant]", "[plant]\ninput_delay_ms = 7.5"))
    sc = scenario.load(p)
    assert sc.input_delay_ms == 7.5 and sc.input_delay_samples(2500) == 3 and sc.input_delay_samples(1250) == 6
    assert not scenario.load(ROOT / "scenarios" / "a_nominal_baseline.toml").input_delay_ms
    assert "input_delay_ms" not in sc.knobs()      # a property of the link, not an uncertainty of the vehicle
    with pytest.raises(ScenarioError) as exc:
        sc.input_delay_samples(2000)
    assert str(exc.value) == (f"{p}: plant.input_delay_ms: 7.5 ms is not a whole number of the flight code's "
                              f"2 ms periods")


def test_f16_scenarios_load_as_jsbsim_flights_with_their_knobs():
    a = scenario.load(ROOT / "scenarios" / "f16" / "a_nominal_roll30.toml")
    c = scenario.load(ROOT / "scenarios" / "f16" / "c_uncertain_baseline.toml")
    d = scenario.load(ROOT / "scenarios" / "f16" / "d_uncertain_adaptive.toml")
    assert (a.plant_model, a.aircraft, a.aircraft_dir) == ("jsbsim", "f16", None) and a.knobs() == {}
    assert c.knobs() == d.knobs() == {"effectiveness": 0.5, "cg_shift_ft": 0.5}
    assert not c.adapt and d.adapt and a.setpoints[-1].phi_deg == 30.0


def test_a_knob_the_plant_does_not_implement_is_refused_when_flown(tmp_path):
    """A GHV scenario with a mass scale, a JSBSim one with a C_l scale: refused with the knob's name, never
    flown nominal."""
    from sil import flight

    manifest = {"condition": {"mach": 6.0, "altitude_ft": 80000.0}, "design_file": "d.toml"}
    p = tmp_path / "ghv.toml"
    p.write_text(GOOD.replace("[plant]", "[plant]\nmass_scale = 1.2"))
    with pytest.raises(ScenarioError, match=r"plant\.mass_scale: not an uncertainty the GHV plant implements"):
        flight.make_plant(scenario.load(p), manifest)
    p = tmp_path / "f16.toml"
    p.write_text(GOOD.replace("[plant]", '[plant]\nmodel = "jsbsim"\naircraft = "f16"'))
    with pytest.raises(ScenarioError, match=r"plant\.cl_scale: not an uncertainty the JSBSim plant \(f16\)"):
        flight.make_plant(scenario.load(p), manifest)


def test_cli_reports_a_bad_scenario_in_one_line_with_exit_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace("effectiveness = 0.6", "effectiveness = 1.5"))
    proc = subprocess.run([sys.executable, "-m", "generator.cli", "sil", "run", str(p), "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"crmgen: {p}: plant.effectiveness: must be <= 1, got 1.5"
    assert "Traceback" not in proc.stderr


def test_cli_reports_a_missing_scenario_file(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "generator.cli", "sil", "run", str(tmp_path / "none.toml")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and proc.stderr.strip().endswith("none.toml: no such scenario file")


def test_build_refuses_a_manifest_whose_signals_the_fcu_cannot_feed(tmp_path):
    import json

    from sil import build

    with pytest.raises(build.BuildError, match=r"manifest\.json: no codegen manifest; run `crmgen codegen"):
        build.build(tmp_path, tmp_path / "out")
    manifest = json.loads((ROOT / "tests" / "golden" / "float32" / "linearized" / "manifest.json").read_text())
    lateral = next(a for a in manifest["axes"] if a["name"] == "lateral")
    lateral["signals"]["y"][1]["name"] = "nz"
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(build.BuildError) as exc:
        build.axes_ir(manifest, str(tmp_path / "manifest.json"))
    assert "axes[1].signals.y: 'nz' (lateral axis) is not one the FCU provides" in str(exc.value)


def test_dbc_frames_keep_counter_and_checksum_where_the_fcu_reads_them():
    from sil import build, bus

    db = bus.load_dbc()
    build.check_dbc(db)
    assert {m.name for m in db.messages} >= {"IMU_RATES", "IMU_ATT", "IMU_TIME", "SRV_CMD_ELEV", "SRV_CMD_AIL",
                                             "SRV_CMD_RUD", "SRV_FB_ELEV", "SRV_FB_AIL", "SRV_FB_RUD"}
    moved = db.get_message_by_name("IMU_RATES")
    moved.get_signal_by_name("COUNTER").start = 44
    with pytest.raises(build.BuildError, match="IMU_RATES: COUNTER must be bits 48-51"):
        build.check_dbc(db)


def test_an_unknown_jsbsim_aircraft_is_one_line_naming_the_scenario(tmp_path):
    from sil import flight

    p = tmp_path / "nosuch.toml"
    p.write_text(GOOD.replace("[plant]", '[plant]\nmodel = "jsbsim"\naircraft = "nosuch"').replace(
        "cl_scale = 0.1", "cl_scale = 1.0"))
    with pytest.raises(ScenarioError) as exc:
        flight.make_plant(scenario.load(p), {"condition": {"mach": 0.6, "altitude_ft": 15000.0}})
    msg = str(exc.value)
    assert msg.startswith(f"{p}: plant: aircraft 'nosuch': no nosuch/nosuch.xml") and "\n" not in msg
