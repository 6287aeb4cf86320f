"""A trim is one to design about or it is refused: translational acceleration left beyond the bound (1 g by
default, ``--max-residual-g``) is a one-line error with nothing written; the thrust is said as JSBSim gives it;
roll and yaw accelerations left by a wings-level trim are said with what it takes to balance them."""

from __future__ import annotations

import math
import re

import pytest

from generator import cli, model
from sil.jsbsim import JsbsimPlant, trim as trim_mod
from sil.jsbsim.linearize import linearize


def _refused(argv, tmp_path, capsys) -> str:
    out = tmp_path / "x.toml"
    assert cli.main(["linearize", "--fdm", "jsbsim", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and not out.exists(), err
    return err


@pytest.mark.parametrize("argv, g", [
    (["--aircraft", "c172p", "--mach", "0.9", "--altitude-ft", "5000"], 3.7),      # a light aircraft at Mach 0.9
    (["--aircraft", "X15", "--mach", "10", "--altitude-ft", "80000"], 2.0),        # the X-15 at Mach 10, unpowered
])
def test_a_trim_that_leaves_more_than_a_g_unbalanced_is_refused_with_nothing_written(argv, g, tmp_path, capsys):
    err = _refused(argv, tmp_path, capsys)
    said = re.search(r"the frozen-point trim keeps (\S+) ft/s\^2 along the flight path .*: ([0-9.]+) g unbalanced, "
                     r"beyond the 1 g a trim may leave \(--max-residual-g\)$", err)
    assert said, err
    assert float(said.group(2)) > g and abs(float(said.group(1))) / trim_mod.G_FT_S2 > g


def test_the_bound_is_an_option_the_design_file_keeps_for_the_sil(tmp_path, capsys):
    """With --max-residual-g 5 the c172p at Mach 0.9 is written, its deceleration stated, and the bound recorded
    in [plant], from which the SIL rebuilds the plant."""
    from sil.flight import jsbsim_options

    out = tmp_path / "c172p.toml"
    assert cli.main(["linearize", "--fdm", "jsbsim", "--aircraft", "c172p", "--mach", "0.9", "--altitude-ft", "5000",
                     "--max-residual-g", "5", "--out", str(out), "--quiet"]) == 0
    v = model.load(out)
    assert v.plant["max_residual_g"] == 5.0 and v.condition["axial_acceleration_ft_s2"] < -3.0 * trim_mod.G_FT_S2
    assert "--max-residual-g 5" in out.read_text().splitlines()[0]
    plant = JsbsimPlant("c172p", **jsbsim_options({"plant": v.plant}))
    assert plant.max_residual_g == 5.0
    plant.trim(0.9, 5000.0)                               # the SIL's trim holds the design's bound
    err = _refused(["--aircraft", "c172p", "--mach", "0.9", "--altitude-ft", "5000", "--max-residual-g", "0"],
                   tmp_path, capsys)
    assert "--max-residual-g must be a positive number" in err


def test_the_thrust_is_what_jsbsim_gives_and_an_unpowered_engine_is_said_to_be_so():
    """The X-15's tanks are empty as installed: at Mach 4, 70,000 ft its rocket gives 0 lbf at every throttle, and
    the trim says so instead of holding a throttle "at its maximum"."""
    plant = JsbsimPlant("X15")
    plant.trim(4.0, 70000.0)
    tp = plant.trim_point
    assert tp.kind == "frozen-point" and tp.thrust_lbf == 0.0 and "(thrust 0 lbf)" in tp.summary()
    assert "the engines give no thrust at any throttle (tanks 0, 2 empty)" in tp.note
    assert "held at its maximum" not in tp.note
    for throttle in (0.0, 1.0):                                   # JSBSim itself, at both ends of the throttle
        plant.apply_ic(tp.ic, tp.surfaces_deg, throttle)
        assert plant.fdm["propulsion/engine[0]/thrust-lbs"] == 0.0
    assert plant.fdm["propulsion/tank[0]/contents-lbs"] == 0.0
    f16 = JsbsimPlant("f16")
    f16.trim(0.6, 15000.0)
    assert f16.trim_point.thrust_lbf == pytest.approx(f16.fdm["propulsion/engine[0]/thrust-lbs"])
    assert f16.trim_point.thrust_lbf > 4000.0


def test_a_wings_level_trims_roll_residual_is_said_with_the_deflections_that_balance_it(monkeypatch, tmp_path,
                                                                                         capsys):
    """The PA-28's propeller rolls it: the Newton trim (wings level, aileron and rudder centred) leaves p-dot
    -0.46 rad/s^2 at Mach 0.15. The command says so with the deflections the linearisation gives, and JSBSim
    with those deflections has (to first order) no roll acceleration left."""
    from sil.jsbsim import cli as jcli

    monkeypatch.setattr(trim_mod, "_jsbsim_trim", lambda *a: "not used here")
    out = tmp_path / "pa28.toml"
    assert cli.main(["linearize", "--fdm", "jsbsim", "--aircraft", "pa28", "--mach", "0.15", "--altitude-ft",
                     "3000", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    line = next(ln for ln in printed.splitlines() if ln.startswith("warning: the trim leaves p-dot"))
    said = re.search(r"takes ([-+0-9.]+) deg of aileron \((\d+) % of its travel\), ([-+0-9.]+) deg of rudder", line)
    assert said and int(said.group(2)) > 10
    assert "warning: the trim leaves p-dot" in out.read_text()
    plant = JsbsimPlant("pa28")
    plant.trim(0.15, 3000.0)
    tp = plant.trim_point
    assert jcli.lateral_residual(plant, linearize(plant)) == line.removeprefix("warning: ")
    plant.apply_ic(tp.ic, (tp.surfaces_deg[0], float(said.group(1)), float(said.group(3))), tp.throttle_cmd)
    assert abs(plant.fdm["accelerations/pdot-rad_sec2"]) < 0.05 * abs(tp.residuals["pdot"])
    assert math.isfinite(plant.fdm["accelerations/rdot-rad_sec2"])
