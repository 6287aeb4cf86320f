"""What the commands say is what is so: the linearisation warning names the entry and blames only a cause the
aircraft has, codegen prints a margin as design does, a comment states the time constant the file's own weights
give, the SIL's peak surface is the deflection from trim of a named surface, a lost flight has no overshoot, and
``--out`` into a missing folder is refused before anything is computed."""

from __future__ import annotations

import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from generator import cli, model

ROOT = Path(__file__).resolve().parents[1]
F16 = ROOT / "vehicles" / "f16_m06_15kft.toml"
JSBSIM_F16 = ["--fdm", "jsbsim", "--aircraft", "f16", "--mach", "0.6", "--altitude-ft", "15000"]


@pytest.mark.parametrize("plant", [[], JSBSIM_F16], ids=["ghv", "jsbsim"])
@pytest.mark.parametrize("where", ["no/such/dir/x.toml", "."], ids=["missing folder", "a folder"])
def test_out_into_a_missing_folder_or_onto_a_folder_is_one_line_and_exit_2_with_nothing_written(
        plant, where, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["linearize", *plant, "--out", where]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("crmgen: linearize: --out ") and "\n" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_codegen_prints_a_missing_lower_gain_margin_as_minus_inf_as_design_does(tmp_path, capsys):
    """The F-16's longitudinal loop-at-a-time margins have no lower gain margin (the design JSON's None): both
    commands print -inf dB."""
    from codegen_harness import committed_design

    d = committed_design("vehicles/f16_m06_15kft.toml")
    classical = d["axes"]["longitudinal"]["margins"]["classical_output_feedback"]
    assert classical["gain_margin_db"][0] is None
    assert cli.main(["design", str(F16)]) == 0
    assert re.search(r"output feedback \(loop at a time\)\s+\[-inf, inf\] dB", capsys.readouterr().out)
    assert cli.main(["codegen", str(F16), "-o", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "classical       continuous [-inf, inf] dB" in printed and "[inf," not in printed


def test_the_integral_weights_comment_states_the_time_constant_the_files_own_weights_give(tmp_path, capsys):
    """With lqr.R set on the command line the comment keeps what the default R achieved and adds what the
    file's R gives: the time to 63 % of a unit step of the LQR loop, computed here with python-control."""
    import control

    out = tmp_path / "f16.toml"
    assert cli.main(["linearize", *JSBSIM_F16, "--set", "axes.longitudinal.lqr.R=[0.01]", "--out", str(out),
                     "--quiet"]) == 0
    text = out.read_text()
    said = re.search(r"\(achieved ([0-9.]+) s with Bryson's R; ([0-9.]+) s with the R set on the command line "
                     r"below\)\nQ = ", text)
    assert said, text
    ax = model.load(out).axes["longitudinal"]
    Ap, Bp, Cpz = (np.array(m, dtype=float) for m in (ax.Ap, ax.Bp, ax.Cpz))
    A = np.block([[Ap, np.zeros((2, 1))], [Cpz, np.zeros((1, 1))]])
    B = np.vstack([Bp, [[0.0]]])
    K, _, _ = control.lqr(A, B, ax.lqr_Q, ax.lqr_R)
    closed = control.ss(A - B @ K, np.array([[0.0], [0.0], [-1.0]]), np.array([[0.0, 1.0, 0.0]]), 0.0)
    t = np.arange(0.0, 5.0, 1e-4)
    _, y = control.step_response(closed, t)
    assert float(said.group(2)) == pytest.approx(t[np.argmax(y >= 1.0 - math.exp(-1.0))], abs=1.5e-3)
    assert float(said.group(1)) == pytest.approx(0.251, abs=1e-3)       # the committed file's, Bryson's R


def test_the_linearisation_warning_names_the_entry_and_blames_alpha_dot_only_where_the_aerodynamics_read_it(
        tmp_path, capsys):
    """JSBSim's F-15 reads aero/alphadot-rad_sec: its longitudinal difference is blamed on it; the lateral one,
    where no such term acts, says no cause is known. The entry named is the one the file carries."""
    out = tmp_path / "f15.toml"
    assert cli.main(["linearize", "--fdm", "jsbsim", "--aircraft", "f15", "--mach", "0.8", "--altitude-ft", "25000",
                     "--out", str(out)]) == 0
    warnings = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("warning:")]
    lon = next(w for w in warnings if w.startswith("warning: longitudinal:"))
    assert "aero/alphadot-rad_sec" in lon and "d(alpha-dot)/d(q)" in lon
    v = model.load(out)
    for w in warnings:
        axis = w.split(":")[1].strip()
        if axis == "lateral":
            assert "alpha" not in w.split("; ")[-1] and "no cause is known" in w
        m = re.search(r"d\((\w+)-dot\)/d\((\w+)\): central differences (\S+),", w)
        ax = v.axes[axis]
        states = [s.name for s in ax.states]
        row = states.index(m.group(1))
        col = m.group(2)
        entry = ax.Ap[row][states.index(col)] if col in states else ax.Bp[row][[s.name for s in ax.inputs].index(col)]
        assert float(m.group(3)) == pytest.approx(entry, rel=1e-5)


def _run(pos, diverged=False):
    from sil.scenario import Setpoint

    t = np.arange(0.0, 2.0, 0.01)
    zeros = np.zeros_like(t)
    traces = {"t": t, "phi": zeros, "phi_cmd": zeros + 0.1, "q": zeros, "q_cmd": zeros,
              **{f"pos_{k}": v for k, v in pos(t).items()},
              "rate_elev": zeros, "rate_ail": zeros, "rate_rud": zeros}
    sc = SimpleNamespace(name="s", setpoints=(Setpoint(0.0, 0.0, 0.0), Setpoint(0.5, 10.0, 0.0)),
                         settle_band_pct=5.0)
    return SimpleNamespace(traces=traces, scenario=sc, t_end_s=float(t[-1]), diverged=diverged,
                           telemetry={"t": np.array([1.0]), "theta_norm_lon": np.array([0.0]),
                                      "theta_norm_lat": np.array([0.0])},
                           counts={"gcs_sent": 0, "gcs_received": 0}, wall_s=1.0)


def test_the_peak_surface_is_the_deflection_from_trim_and_names_the_surface():
    """An elevator held at its trim of -20 deg and an aileron moving 6 deg: the flight code moved the aileron."""
    from sil import report

    m = report.metrics(_run(lambda t: {"elev": -20.0 + 0.0 * t, "ail": 6.0 * np.sin(t), "rud": 0.5 * t}))
    assert m["max_surface_deg"] == 20.0                              # the position, trim included
    assert m["max_elevator_from_trim_deg"] == 0.0
    assert m["max_aileron_from_trim_deg"] == pytest.approx(6.0, abs=1e-3)
    assert report.peak_deflection(m) == ("aileron", m["max_aileron_from_trim_deg"])
    line = report.surfaces_line(m)
    assert line.startswith("peak deflection from trim 6.0 deg (aileron), peak surface position 20.0 deg")


def test_a_lost_flight_reports_no_overshoot_and_its_line_says_lost():
    from sil import report

    m = report.metrics(_run(lambda t: {"elev": 0.0 * t, "ail": 0.0 * t, "rud": 0.0 * t}, diverged=True))
    assert m["phi_overshoot_pct"] is None and m["settle_time_s"] is None
    from sil.scenario import Setpoint

    line = report.tracking(SimpleNamespace(setpoints=(Setpoint(0.0, 0.0, 0.0), Setpoint(0.5, 10.0, 0.0))), m)
    assert "until lost" in line and "overshoot" not in line and "%" not in line
