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
])
def test_scenario_mistakes_name_the_file_and_key(tmp_path, edit, key):
    p = tmp_path / "bad.toml"
    p.write_text(edit(GOOD))
    with pytest.raises(ScenarioError) as exc:
        scenario.load(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: ") and key in msg and "\n" not in msg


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
    manifest = {"axes": {"lateral": {"prefix": "x_lat", "signals": {
        "y": [{"name": "p"}, {"name": "nz"}], "u": [{"name": "aileron"}], "z": [{"name": "phi", "cmd_min": -1,
                                                                                 "cmd_max": 1}]}}}}
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(build.BuildError) as exc:
        build.axes_ir(manifest, str(tmp_path / "manifest.json"))
    assert "axes.lateral.signals.y: 'nz' is not one the FCU provides" in str(exc.value)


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
