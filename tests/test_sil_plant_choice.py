"""The SIL flies the design's plant (sil/plantspec.py): a scenario naming another plant, aircraft or aircraft
folder is refused in one line before anything is generated or built, with nothing written; one naming none flies
the design's, its folder included."""

from __future__ import annotations

import re
import shutil
import time
from pathlib import Path

import pytest

from generator import cli, model

ROOT = Path(__file__).resolve().parents[1]
F16_DESIGN = ROOT / "vehicles" / "f16_m06_15kft.toml"
GHV_DESIGN = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"
F16_ROLL = ROOT / "scenarios" / "f16" / "a_nominal_roll30.toml"
GHV_NOMINAL = ROOT / "scenarios" / "a_nominal_baseline.toml"


def _scenario(tmp_path, src: Path, plant_lines: str, name: str = "s.toml") -> Path:
    """``src`` with its [plant] table's model/aircraft lines replaced by ``plant_lines``."""
    text = re.sub(r'(?m)^(model|aircraft|aircraft_dir) *=.*\n', "", src.read_text())
    p = tmp_path / name
    p.write_text(text.replace("[plant]\n", "[plant]\n" + plant_lines, 1))
    return p


def _refused_before_build(argv, tmp_path, capsys) -> str:
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert cli.main(["sil", "run", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and not out.exists(), err           # nothing generated, nothing built
    assert time.perf_counter() - t0 < 5.0                       # no codegen, no compiler ran
    return err


@pytest.fixture(scope="module")
def copied_f16(tmp_path_factory):
    """Two copies of JSBSim's F-16 folder, and a design file `crmgen linearize` wrote from the first."""
    import jsbsim

    base = tmp_path_factory.mktemp("aircraft")
    src = Path(jsbsim.get_default_root_dir()) / "aircraft" / "f16"
    for d in ("mine", "other"):
        shutil.copytree(src, base / d / "f16")
    design = base / "f16_mine.toml"
    assert cli.main(["linearize", "--fdm", "jsbsim", "--aircraft", "f16", "--aircraft-dir", str(base / "mine"),
                     "--mach", "0.6", "--altitude-ft", "15000", "--out", str(design), "--quiet"]) == 0
    return base, design


def test_a_scenario_naming_another_aircraft_is_refused_before_anything_is_built(tmp_path, capsys):
    sc = _scenario(tmp_path, F16_ROLL, 'model = "jsbsim"\naircraft = "c172p"\n')
    err = _refused_before_build([str(sc), "--design", str(F16_DESIGN)], tmp_path, capsys)
    assert err == (f"crmgen: {sc}: plant.aircraft: 'c172p', but the design f16_m06_15kft.toml was linearised from "
                   f"'f16' (the SIL flies the design's plant)")


def test_a_scenario_naming_another_plant_is_refused_before_anything_is_built(tmp_path, capsys):
    sc = _scenario(tmp_path, GHV_NOMINAL, 'model = "ghv"\n')
    err = _refused_before_build([str(sc), "--design", str(F16_DESIGN)], tmp_path, capsys)
    assert "plant.model: 'ghv', but the design f16_m06_15kft.toml was linearised from 'jsbsim'" in err
    # a GHV design that names its plant ([plant] fdm = "ghv"; a design that names none, as the committed GHV
    # designs, flies the plant the scenario names)
    ghv = tmp_path / "ghv.toml"
    ghv.write_text(GHV_DESIGN.read_text().replace("[condition]", '[plant]\nfdm = "ghv"\n\n[condition]', 1))
    sc = _scenario(tmp_path, F16_ROLL, 'model = "jsbsim"\naircraft = "f16"\n', "f16.toml")
    err = _refused_before_build([str(sc), "--design", str(ghv)], tmp_path, capsys)
    assert "plant.model: 'jsbsim', but the design ghv.toml was linearised from 'ghv'" in err


def test_a_scenario_naming_another_aircraft_folder_is_refused_before_anything_is_built(copied_f16, tmp_path,
                                                                                       capsys):
    base, design = copied_f16
    assert model.load(design).plant["aircraft_dir"] == str((base / "mine").resolve())
    other = _scenario(tmp_path, F16_ROLL, f'model = "jsbsim"\naircraft = "f16"\naircraft_dir = "{base / "other"}"\n')
    err = _refused_before_build([str(other), "--design", str(design)], tmp_path, capsys)
    assert f"plant.aircraft_dir: {(base / 'other').resolve()}, but the design f16_mine.toml was linearised from the " \
           f"aircraft in {(base / 'mine').resolve()}" in err
    # the design of the installed F-16 and a scenario naming a folder of its own
    err = _refused_before_build([str(other), "--design", str(F16_DESIGN)], tmp_path, capsys)
    assert "linearised from the aircraft installed with jsbsim" in err


def test_a_scenario_naming_no_folder_flies_the_designs_aircraft_from_the_designs_folder(copied_f16, tmp_path):
    """The installed F-16 and the copy are the same aircraft by name: the scenario that names only the name
    flies the design's copy (the folder the design was read from), not the installed one."""
    from sil import flight, scenario

    base, design = copied_f16
    sc = scenario.load(_scenario(tmp_path, F16_ROLL, 'model = "jsbsim"\naircraft = "f16"\n'))
    v = model.load(design)
    manifest = {"plant": v.plant, "design_file": design.name, "condition": v.condition}
    plant = flight.make_plant(sc, manifest)
    assert Path(plant.aircraft_dir).resolve() == (base / "mine").resolve()
    assert str((base / "mine").resolve()) in plant.describe()[0]
    bare = scenario.load(_scenario(tmp_path, F16_ROLL, "", "bare.toml"))     # no model, no aircraft at all
    assert bare.plant_model is None and flight.make_plant(bare, manifest).aircraft_dir == plant.aircraft_dir


def test_a_knob_the_designs_plant_lacks_is_refused_before_anything_is_built(tmp_path, capsys):
    sc = _scenario(tmp_path, F16_ROLL, 'model = "jsbsim"\naircraft = "f16"\n')
    sc.write_text(sc.read_text().replace("[plant]\n", "[plant]\ncl_scale = 0.5\n", 1))
    err = _refused_before_build([str(sc), "--design", str(F16_DESIGN)], tmp_path, capsys)
    assert "plant.cl_scale: not an uncertainty the JSBSim plant (f16) implements" in err


def test_a_design_whose_aircraft_folder_is_relative_is_refused_naming_the_key(tmp_path, capsys):
    design = tmp_path / "d.toml"
    design.write_text(F16_DESIGN.read_text().replace('aircraft = "f16"\n', 'aircraft = "f16"\naircraft_dir = "ac"\n'))
    err = _refused_before_build([str(F16_ROLL), "--design", str(design)], tmp_path, capsys)
    assert err.startswith("crmgen: d.toml: plant.aircraft_dir: 'ac' is not an absolute path")
