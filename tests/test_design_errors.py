"""Bad input: every violated assumption and every malformed file gives exit code 2 and one line, no traceback."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import GHV, ROOT
from randplants import design_toml, tall_plant


def _refused(capsys, path) -> str:
    """crmgen design on path must refuse it: exit code 2 and exactly one line "crmgen: ..."; that line."""
    from generator.cli import main

    rc = main(["design", str(path), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("crmgen: "), err
    return err


def _write(tmp_path, text, name="bad.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def _override(tmp_path, text):
    return _write(tmp_path, f'extends = "{GHV}"\n' + text)


@pytest.mark.parametrize("override, expect", [
    # Unstable transmission zero: the longitudinal zero sits where Bp's alpha entry puts it; flip the sign
    # of the alpha-row entry of Bp (from -1e-4 to +1e-3) to move it into the right half plane.
    ("[axes.longitudinal]\nBp = [[0.02], [-0.18561]]\n", "Assumption 2d: transmission zero at +"),
    # Rank-deficient CB: the lateral rudder column mirrors the aileron column in the measured rows.
    ("[axes.lateral]\nBp = [[0.0, 0.0], [-8.1073, -8.1073], [0.0320, 0.0320], [0.0, 0.0]]\n",
     "Assumption 2c: B is rank deficient"),
    # Uncontrollable: a decoupled alpha that no input reaches.
    ("[axes.longitudinal]\nAp = [[-0.2398, 0.0], [0.0, -0.1189]]\nBp = [[0.0], [-0.18561]]\n", "Assumption 2a"),
    # Unobservable: alpha never reaches q.
    ("[axes.longitudinal]\nAp = [[-0.2398, 1.0], [0.0, -0.1189]]\n", "Assumption 2b"),
    # Rank condition 1D: a zero at s = 0 from elevator to q (rank [[Ap, Bp], [-Cpz, Dpz]] = 2 < 3).
    ("[axes.longitudinal]\nAp = [[0.0, 1.0], [4.5689, -0.1189]]\nBp = [[0.0], [-0.18561]]\n",
     "Assumption 1D: rank"),
])
def test_violated_assumption_names_it_with_exit_code_2(tmp_path, capsys, override, expect):
    assert expect in _refused(capsys, _override(tmp_path, override))


def test_square_system_is_refused_as_assumption_2f(tmp_path, capsys):
    # Lateral with p = m: measure only phi (and x_e); two inputs.
    text = ('[axes.lateral]\noutputs = [{ name = "phi", unit = "rad", min = -3.2, max = 3.2 }]\n'
            'Cp = [[0.0, 0.0, 0.0, 1.0]]\n')
    err = _refused(capsys, _override(tmp_path, text))
    assert "Assumption 2f" in err and "square" in err


def test_wide_system_is_refused_as_assumption_2f(tmp_path, capsys):
    rng = np.random.default_rng(3)
    Ap, Bp, Cp, Cpz = tall_plant(rng, 4, 3, 3)
    Cp = Cp[:1]
    Cpz = Cp.copy()
    err = _refused(capsys, _write(tmp_path, design_toml(Ap, Bp, Cp, Cpz)))
    assert "Assumption 2f" in err and "wide" in err


@pytest.mark.parametrize("override, key", [
    ("[axes.longitudinal]\nBp = [[-0.0001, 0.0], [-0.18561, 1.0]]\n", "axes.longitudinal.Bp"),
    ("[axes.longitudinal]\nAp = [[-0.2398, 1.0], [4.5689]]\n", "axes.longitudinal.Ap"),
    ("[axes.longitudinal]\nCp = [[0.0, \"one\"]]\n", "axes.longitudinal.Cp"),
    ("[axes.longitudinal]\nCp = [[0.0, nan]]\n", "axes.longitudinal.Cp"),
    ("[axes.longitudinal]\nBq = [[1.0]]\n", "axes.longitudinal.Bq"),
    ("[axes.longitudinal.lqr]\nQ = [0.0, -0.3, 170.0]\n", "axes.longitudinal.lqr.Q"),
    ("[axes.longitudinal.lqr]\nR = [0.0]\n", "axes.longitudinal.lqr.R"),
    ("[axes.lateral.adaptive]\nomega = -1.0\n", "axes.lateral.adaptive.omega"),
    ("[axes.lateral.adaptive]\nlambda_sign = [1, 0]\n", "axes.lateral.adaptive.lambda_sign"),
    ("[axes.lateral.tuning]\nq_eps_factor = 1.0\n", "axes.lateral.tuning.q_eps_factor"),
    ("[axes.lateral.tuning.L]\nobjective = \"fastest\"\n", "axes.lateral.tuning.L.objective"),
    ("[flight_code]\nrate_hz = \"fast\"\n", "flight_code.rate_hz"),
    ("[axes.longitudinal]\ninputs = [{ name = \"elevator\", unit = \"deg\", min = 30.0, max = -30.0, rate_max = 100.0 }]\n",
     "axes.longitudinal.inputs[0].max"),
])
def test_malformed_file_names_the_key_path(tmp_path, capsys, override, key):
    assert f": {key}: " in _refused(capsys, _override(tmp_path, override))


def test_missing_key_and_missing_file(tmp_path, capsys):
    text = (ROOT / "vehicles" / "ghv_m6_80kft.toml").read_text().replace("Cpz = [[0.0, 1.0]]\n", "", 1)
    assert "axes.longitudinal.Cpz: missing key" in _refused(capsys, _write(tmp_path, text))
    assert "no such file" in _refused(capsys, tmp_path / "nope.toml")
    assert "not valid TOML" in _refused(capsys, _write(tmp_path, "vehicle = [unclosed\n", "broken.toml"))


def test_remark4_on_plant_without_full_rank_h_is_refused(tmp_path, capsys):
    err = _refused(capsys, _override(tmp_path, "[axes.longitudinal.tuning]\nX22 = [[13.3]]\n"))
    assert "Remark 4" in err and "full column rank" in err


def test_cli_error_is_one_line_without_traceback_as_a_process(tmp_path):
    f = _override(tmp_path, "[axes.longitudinal]\nBp = [[0.02], [-0.18561]]\n")
    p = subprocess.run([sys.executable, "-m", "generator.cli", "design", str(f)], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("rate", ["333.3", "0.0001", "2e6", "401.0"])
def test_rate_that_is_not_a_whole_number_of_microseconds_is_refused_at_load(tmp_path, capsys, rate):
    f = _override(tmp_path, f"[flight_code]\nrate_hz = {rate}\n")
    err = _refused(capsys, f)
    assert f"{f}: flight_code.rate_hz: " in err and " us" in err


def test_rate_of_a_whole_microsecond_period_is_accepted_with_that_period(tmp_path):
    from fractions import Fraction

    from generator import model

    for period in (2500, 3000, 1000, 7):
        rate = 1e6 / period            # 333.3333333333333 Hz for 3000 us: as a user would write it
        f = _override(tmp_path, f"[flight_code]\nrate_hz = {rate!r}\n")
        v = model.load(str(f))
        assert model.period_us(v.rate_hz) == period
        assert abs(Fraction(10**6) / Fraction(v.rate_hz) - period) < Fraction(1, 10**6)


def test_a_plant_rate_that_is_not_a_whole_multiple_of_the_flight_code_rate_is_refused(tmp_path):
    """The SIL steps the plant a whole number of its own steps per period: 1000 Hz under 400 Hz is refused at
    load, in one line naming the key."""
    from generator import model
    from generator.errors import DesignFileError

    root = ROOT
    p = tmp_path / "f16_1000.toml"
    p.write_text(f'extends = "{root / "vehicles" / "f16_m06_15kft.toml"}"\n[plant]\nrate_hz = 1000.0\n')
    with pytest.raises(DesignFileError, match=r"plant\.rate_hz: 1000 Hz is not a whole multiple of "
                                              r"flight_code\.rate_hz 400 Hz"):
        model.load(p)
    ok = tmp_path / "f16_800.toml"
    ok.write_text(f'extends = "{root / "vehicles" / "f16_m06_15kft.toml"}"\n[plant]\nrate_hz = 800.0\n')
    assert model.load(ok).plant["rate_hz"] == 800.0
    proc = subprocess.run([sys.executable, "-m", "generator.cli", "design", str(p), "--quiet"],
                          capture_output=True, text=True, cwd=root)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
