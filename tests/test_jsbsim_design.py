"""`crmgen linearize --fdm jsbsim`: the committed F-16 design file is what the command writes, it certifies,
both codegen back-ends accept it, its closed loop on the design plant has a fighter's bandwidth within the
surfaces' limits, and bad input is one line with exit 2."""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from generator import cli, design, model
from generator.codegen import discretize
from generator.codegen.reference import FloatModel, closed_loop_sequence

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "vehicles" / "f16_m06_15kft.toml"
COMMAND = ["linearize", "--fdm", "jsbsim", "--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "15000",
           "--out", "vehicles/f16_m06_15kft.toml"]


@pytest.fixture(scope="module")
def f16_design():
    return design.run(COMMITTED)


def test_committed_design_file_is_what_the_command_writes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)           # the same relative --out, so the recorded command is the same
    (tmp_path / "vehicles").mkdir()       # the command writes into a folder, it creates none
    assert cli.main([*COMMAND, "--quiet"]) == 0
    assert (tmp_path / "vehicles" / "f16_m06_15kft.toml").read_bytes() == COMMITTED.read_bytes()


def test_design_file_carries_the_plant_the_trim_and_the_aircrafts_limits():
    v = model.load(COMMITTED)
    assert v.plant == {"fdm": "jsbsim", "aircraft": "f16", "gamma_deg": 0.0, "rate_hz": 400.0,
                       "fallback_limit_deg": 25.0, "fallback_rate_deg_s": 60.0}
    assert v.condition["mach"] == 0.6 and v.condition["altitude_ft"] == 15000.0
    assert v.condition["alpha_trim_deg"] == pytest.approx(1.94, abs=0.01)
    text = COMMITTED.read_text()
    assert "# Trim: jsbsim trim at Mach 0.6" in text and "FGLinearization" in text
    (elev,) = v.axes["longitudinal"].inputs
    assert (elev.max, elev.rate_max) == pytest.approx((math.degrees(0.436), math.degrees(0.436) / 0.15), abs=1e-3)
    # every tuning default says how it was chosen
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("[axes.") and any(line.endswith(s + "]") for s in (".lqr", ".adaptive", ".tuning", ".L")):
            # the lines that start a key (a matrix' rows below its key are not keys)
            keys = [j for j in range(i + 1, len(lines)) if lines[j] and not lines[j].startswith(("#", " ", "]"))]
            for j in keys:
                if lines[j].startswith("["):
                    break
                assert lines[j - 1].startswith("#"), f"no reason given for {lines[j]!r}"


def test_f16_design_certifies(f16_design):
    assert f16_design["certificate_ok"]


@pytest.mark.parametrize("numeric", ["float32", "fixed"])
def test_codegen_accepts_the_f16_design_at_400_hz(numeric, tmp_path):
    assert cli.main(["codegen", str(COMMITTED), "-o", str(tmp_path), "--numeric", numeric]) == 0
    assert {p.name for p in tmp_path.glob("f16_*.c")} == {"f16_lon.c", "f16_lat.c"}
    assert '"rate_hz": 400' in (tmp_path / "manifest.json").read_text().replace("400.0", "400")


@pytest.mark.parametrize("axis, step, t63_max_s, surfaces", [
    ("longitudinal", math.radians(10.0), 0.35, ("elevator",)),     # a 10 deg/s pitch-rate step
    ("lateral", math.radians(30.0), 1.0, ("aileron", "rudder")),   # a 30 deg roll-angle step
])
def test_closed_loop_on_the_design_plant_has_a_fighters_bandwidth(f16_design, axis, step, t63_max_s, surfaces):
    """The discrete flight code (float64 model of the generated step, adaptation on) flies the design plant."""
    d = discretize.build(f16_design, axis)
    cmds = []
    steps = 1600
    Y, _, _ = closed_loop_sequence(d, FloatModel(d), steps, step, 0.0, 0, adapt=True, commands=cmds)
    z = (d.E @ Y.T)[0, steps // 10:] / step
    U = np.array(cmds)
    t63 = np.argmax(z >= 1.0 - math.exp(-1.0)) / d.T ** -1
    assert t63 < t63_max_s                            # measured 0.25 s (pitch rate), 0.79 s (roll angle)
    assert z.max() < 1.15 and abs(z[-1] - 1.0) < 0.01   # measured overshoot 4 %, 6 %
    assert np.all(np.abs(U) <= d.u_max + 1e-9)          # within the surfaces' position limits
    assert np.all(np.abs(np.diff(U, axis=0)) <= d.du_max + 1e-9)


def one_line_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = cli.main(["linearize", "--fdm", "jsbsim", *argv])
    except SystemExit as exc:           # argparse's own errors exit from inside parse_args
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("argv, message", [
    (["--aircraft", "no_such_plane", "--mach", "0.6", "--altitude-ft", "15000", "--out", "x.toml"],
     "aircraft 'no_such_plane': no no_such_plane/no_such_plane.xml"),
    (["--mach", "0.6", "--altitude-ft", "15000", "--out", "x.toml"], "needs --aircraft"),
    (["--aircraft", "f16", "--mach", "nan", "--altitude-ft", "15000", "--out", "x.toml"], "--mach must be finite"),
    (["--aircraft", "f16", "--mach", "-1", "--altitude-ft", "15000", "--out", "x.toml"], "mach must be positive"),
    (["--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "1e6", "--out", "x.toml"], "altitude_ft must lie in"),
    (["--aircraft", "f16", "--mach", "0.6", "--out", "x.toml"], "needs --mach and --altitude-ft"),
    (["--aircraft", "f16", "--mach", "0.15", "--altitude-ft", "40000", "--out", "x.toml"],
     "no trim at Mach 0.15, 40000 ft"),
    (["--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "15000", "--roll-scale", "0.1", "--out", "x.toml"],
     "an option of the GHV plant"),
    (["--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "15000", "--set", "axes.lateral.lqr.S=1",
      "--out", "x.toml"], "not a tuning key"),
    (["--aircraft", "f16", "--aircraft-dir", "nowhere", "--mach", "0.6", "--altitude-ft", "15000",
      "--out", "x.toml"], "not a folder"),
    (["--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "15000"], "--out FILE is required"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    assert message in one_line_exit_2(argv, capsys, tmp_path, monkeypatch)
    assert not (tmp_path / "x.toml").exists()


def test_aircraft_without_a_rudder_is_one_line_naming_the_surface(capsys, tmp_path, monkeypatch):
    import jsbsim

    src = (Path(jsbsim.get_default_root_dir()) / "aircraft" / "f16" / "f16.xml").read_text()
    (tmp_path / "norudder").mkdir()
    (tmp_path / "norudder" / "norudder.xml").write_text(src.replace("fcs/rudder-pos-rad", "fcs/rudder-gone-rad"))
    err = one_line_exit_2(["--aircraft", "norudder", "--aircraft-dir", str(tmp_path), "--mach", "0.6",
                           "--altitude-ft", "15000", "--out", "x.toml"], capsys, tmp_path, monkeypatch)
    assert "the aircraft has no rudder the flight code can command" in err


def test_a_users_aircraft_folder_is_flown_with_limits_from_the_fallbacks(tmp_path):
    """A copy of the F-16 without its flight control: every limit comes from the options, and says so."""
    import re

    import jsbsim

    from sil.jsbsim import JsbsimPlant

    folder = Path(jsbsim.get_default_root_dir()) / "aircraft" / "f16"
    shutil.copytree(folder, tmp_path / "mine")              # with its Systems/ (pushback, hook)
    bare = re.sub(r"<flight_control.*?</flight_control>", "", (folder / "f16.xml").read_text(), flags=re.S)
    (tmp_path / "mine" / "f16.xml").unlink()
    (tmp_path / "mine" / "mine.xml").write_text(bare)
    plant = JsbsimPlant("mine", aircraft_dir=tmp_path, cache_dir=tmp_path / "cache", fallback_limit_deg=20.0,
                        fallback_rate_deg_s=80.0)
    assert plant.limits_deg == (20.0, 20.0, 20.0) and plant.rate_limits_deg_s == (80.0, 80.0, 80.0)
    assert all("fallback" in s.position_source for s in plant.copy.surfaces)
    plant.trim(0.6, 15000.0)
    assert plant.trim_point.alpha_deg == pytest.approx(1.94, abs=0.01)


def test_frozen_point_trim_and_tuning_overrides_are_written_with_their_reasons(tmp_path, capsys):
    out = tmp_path / "dive.toml"
    assert cli.main(["linearize", "--fdm", "jsbsim", "--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "15000",
                     "--gamma-deg", "-30", "--set", "axes.lateral.tuning.L.kalman_q=1000", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "trim: frozen-point trim" in printed and "axial acceleration kept" in printed
    text = out.read_text()
    v = model.load(out)
    assert "# Trim: frozen-point trim" in text and "--gamma-deg -30" in text.splitlines()[0]
    assert v.plant["gamma_deg"] == -30.0 and v.condition["axial_acceleration_ft_s2"] > 1.0
    assert v.axes["lateral"].kalman_q == 1000.0
    assert "# set on the command line (--set axes.lateral.tuning.L.kalman_q=...)\nkalman_q = 1000" in text
