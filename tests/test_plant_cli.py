"""`crmgen linearize`: its design file loads and reproduces the plant; bad input is one line, exit 2."""

from pathlib import Path

import numpy as np
import pytest

from generator import cli, model
from sil.plant.aero import APPENDIX_LAT_A, APPENDIX_LON_A

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "vehicles" / "ghv_m6_80kft.toml"
COMMITTED = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"


def run(argv):
    return cli.main(["linearize", "--base", str(BASE), "--quiet", *argv])


def test_output_loads_and_keeps_the_base_settings(tmp_path):
    out = tmp_path / "lin.toml"
    assert run(["--out", str(out)]) == 0
    lin, base = model.load(out), model.load(BASE)
    for name in ("longitudinal", "lateral"):
        a, b = lin.axes[name], base.axes[name]
        np.testing.assert_array_equal(a.lqr_Q, b.lqr_Q)
        np.testing.assert_array_equal(a.gamma, b.gamma)
        assert a.omega == b.omega and a.prefix == b.prefix
        np.testing.assert_array_equal(a.Cp, b.Cp)
        np.testing.assert_array_equal(a.Cpz, b.Cpz)
    np.testing.assert_allclose(lin.axes["longitudinal"].Ap, APPENDIX_LON_A, rtol=1e-6)
    np.testing.assert_allclose(lin.axes["lateral"].Ap[:3], np.array(APPENDIX_LAT_A)[:3], rtol=1e-6, atol=1e-9)
    assert lin.axes["lateral"].Ap[3, 1] == pytest.approx(1.0)         # rigid-body phi row
    assert lin.condition["mach"] == 6.0


def test_knobs_and_overrides_reach_the_file(tmp_path):
    out = tmp_path / "cg.toml"
    assert run(["--cg-shift-ft", "1.6", "--set", 'axes.lateral.tuning.X22="eq34"', "--out", str(out)]) == 0
    lin = model.load(out)
    assert lin.axes["lateral"].X22 is None
    assert lin.axes["longitudinal"].Ap[1, 0] == pytest.approx(75.68, abs=0.005)


def test_committed_linearisation_is_what_the_command_regenerates(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)              # the command of mk/plant.mk, run where make runs it
    out = tmp_path / "again.toml"
    assert cli.main(["linearize", "--quiet", "--set", 'axes.lateral.tuning.X22="eq34"', "--out", str(out)]) == 0
    body = lambda p: [line for line in p.read_text().splitlines() if not line.startswith("#")]  # noqa: E731
    assert body(out) == body(COMMITTED)


@pytest.mark.parametrize("argv, message", [
    (["--mach", "abc", "--out", "x.toml"], "invalid float value: 'abc'"),
    (["--effectiveness", "0", "--out", "x.toml"], "effectiveness: must be positive"),
    (["--mach", "6", "--altitude-ft", "500000", "--out", "x.toml"], "outside the US 1976"),
    (["--effectiveness", "0.3", "--cg-shift-ft", "1.6", "--out", "x.toml"], "beyond its +-30 deg limit"),
    (["--set", "axes.nothing.X22=1", "--out", "x.toml"], "axes.nothing is not a table"),
    ([], "--out FILE is required"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = run(argv)
    except SystemExit as exc:           # argparse's own errors exit from inside parse_args
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.toml").exists()


def test_missing_base_names_the_file(capsys, tmp_path):
    code = cli.main(["linearize", "--base", str(tmp_path / "none.toml"), "--out", str(tmp_path / "x.toml")])
    err = capsys.readouterr().err
    assert code == 2 and "none.toml: no such file" in err and len(err.strip().splitlines()) == 1


def test_crmgen_design_accepts_the_committed_linearisation():
    from generator import design

    d = design.run(COMMITTED)
    assert d["certificate_ok"] is True
