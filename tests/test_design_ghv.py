"""The GHV Appendix design reproduces the paper's margins (Sec. V) and the JSON object has the documented form."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import GHV


def _gm(axis, loop):
    return axis["margins"][loop]["gain_margin_db"]


def test_longitudinal_design_reproduces_paper_state_feedback_margins(ghv_design):
    lon = ghv_design["axes"]["longitudinal"]
    lo, hi = _gm(lon, "state_feedback")
    assert abs(lo - (-14.5)) <= 0.3
    assert hi is None  # infinite: the paper's 165.7 dB is the end of its frequency grid
    assert abs(lon["margins"]["state_feedback"]["phase_margin_deg"] - 60.0) <= 1.0


def test_lateral_design_reproduces_paper_state_feedback_margins(ghv_design):
    lat = ghv_design["axes"]["lateral"]
    lo, hi = _gm(lat, "state_feedback")
    assert abs(lo - (-6.5)) <= 0.3
    assert hi is None
    assert abs(lat["margins"]["state_feedback"]["phase_margin_deg"] - 60.0) <= 1.0


def test_longitudinal_output_feedback_margins_near_paper(ghv_design):
    lon = ghv_design["axes"]["longitudinal"]
    lo, hi = _gm(lon, "output_feedback")
    assert abs(lo - (-14.2)) <= 1.0
    assert abs(hi - 33.2) <= 1.0
    assert abs(lon["margins"]["output_feedback"]["phase_margin_deg"] - 59.0) <= 2.0


def test_longitudinal_classical_margins_match_loop_at_a_time_values(ghv_design):
    # docs/paper.md: classical loop-at-a-time margins of the LQR loop are [-32.4, inf] dB, 68.9 deg.
    cl = ghv_design["axes"]["longitudinal"]["margins"]["classical"]
    assert abs(cl["gain_margin_db"][0] - (-32.4)) <= 0.1
    assert cl["gain_margin_db"][1] is None
    assert abs(cl["phase_margin_deg"] - 68.9) <= 0.1


@pytest.mark.parametrize("axis", ["longitudinal", "lateral"])
def test_classical_margins_agree_with_python_control(ghv_design, axis):
    for loop in ("classical", "classical_output_feedback"):
        cc = ghv_design["axes"][axis]["margins"][loop]["cross_check"]
        assert cc["max_gain_margin_diff_db"] < 1e-3
        assert cc["max_phase_margin_diff_deg"] < 1e-3


def test_longitudinal_certificate_passes_with_paper_structure(ghv_design):
    lon = ghv_design["axes"]["longitudinal"]
    assert lon["certificate_ok"]
    assert all(item["ok"] for item in lon["checks"].values())
    # Transmission zero at -0.24226 (docs/paper.md) and X22 = M^T Q_eps M / (2 * 0.24226) for unit-length M.
    assert lon["zeros"] == [[pytest.approx(-0.24226, abs=1e-5), 0.0]]
    Q_eps = np.array(lon["Q_eps"])
    assert lon["X"][1][1] == pytest.approx(Q_eps[0, 0] / (2 * 0.242261), rel=1e-4)
    assert lon["X"][0][0] == 2.0


def test_lateral_report_is_honest_about_conditioning(ghv_design):
    lat = ghv_design["axes"]["lateral"]
    # The Appendix lateral data as printed: H tiny, U large, P badly conditioned (docs/paper.md, "Numerics").
    assert lat["checks"]["cond_P"]["value"] > 1e10
    assert not lat["checks"]["cond_P"]["ok"]
    assert not lat["certificate_ok"]
    assert abs(lat["U"][0][1]) > 1e4
    assert any("cond(P)" in w for w in lat["warnings"])
    assert any("-0.0725" in w for w in lat["warnings"])  # near transmission zero
    # The SPR items themselves still hold for the L found.
    for key in ("lmi18_lambda_max", "spr_frequency_min_eig", "spr_high_frequency", "remark5_crm_hurwitz",
                "PB_minus_S1C_T"):
        assert lat["checks"][key]["ok"], key


def test_design_json_has_documented_shape(tmp_path):
    from generator.cli import main

    out = tmp_path / "d.json"
    rc = main(["design", str(GHV), "--json", str(out), "--quiet"])
    assert rc == 1  # the lateral certificate fails (cond P), see above
    d = json.loads(out.read_text())
    assert d["vehicle"] == "ghv_m6_80kft"
    assert set(d["axes"]) == {"longitudinal", "lateral"}
    for name, ax in d["axes"].items():
        n, m, p = len(ax["A"]), len(ax["B"][0]), len(ax["C"])
        for key, shape in (("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("Bcmd", (n, 1)), ("Kx", (n, m)),
                           ("S1", (m, p)), ("L", (n, p)), ("P", (n, n)), ("X", (n - m, n - m)),
                           ("U", (n - p, n - m)), ("Q", (n, n))):
            assert np.array(ax[key]).shape == shape, (name, key)
        for loop in ("state_feedback", "output_feedback", "classical"):
            mg = ax["margins"][loop]
            assert len(mg["gain_margin_db"]) == 2 and "phase_margin_deg" in mg
        for item in ax["checks"].values():
            assert set(item) == {"value", "ok"} and isinstance(item["ok"], bool)
        assert set(ax["figures"]) == {"norm_L", "fastest_crm_mode_rad_s"}
        assert all(v > 0.0 for v in ax["figures"].values())
        assert isinstance(ax["warnings"], list) and "lmi" in ax["timing_s"]
    _lqr_weights_are_the_ones_that_give_kx(d, GHV)


def _lqr_weights_are_the_ones_that_give_kx(d: dict, design_file) -> None:
    """Each axis' lqr Q and R in the design object: the design file's weights (a diagonal given as its list,
    read here with tomllib), full n x n and m x m, and the ones that give Kx: -R^-1 B^T P with P scipy's
    solution of the continuous Riccati equation for the object's A, B, Q, R."""
    import tomllib

    import scipy.linalg

    src = tomllib.loads(Path(design_file).read_text())["axes"]
    for name, ax in d["axes"].items():
        A, B, Kx = (np.array(ax[k], dtype=float) for k in ("A", "B", "Kx"))
        Q, R = (np.array(ax["lqr"][k], dtype=float) for k in ("Q", "R"))
        for key, M in (("Q", Q), ("R", R)):
            given = np.array(src[name]["lqr"][key], dtype=float)
            assert np.array_equal(M, np.diag(given) if given.ndim == 1 else given), (name, key)
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
        K = np.linalg.solve(R, B.T @ P)
        assert np.max(np.abs(Kx.T + K)) <= 1e-6 * np.max(np.abs(K)), name


def test_design_json_is_deterministic_apart_from_timing(ghv_design):
    import copy

    from generator import design

    def strip(d):
        for ax in d["axes"].values():
            ax.pop("timing_s")
            ax["tuning"]["solver"].pop("solve_time_s", None)
        return json.dumps(d, sort_keys=True)

    assert strip(design.run(GHV)) == strip(copy.deepcopy(ghv_design))   # the session's run, made earlier


def test_feasibility_objective_gives_poorer_margins_than_kalman_target(tmp_path):
    # docs/paper.md: a plain feasibility L gives poor output-feedback margins; the default objective recovers
    # the state-feedback loop.
    from generator import design

    f = tmp_path / "feas.toml"
    f.write_text(f'extends = "{GHV}"\n[axes.longitudinal.tuning.L]\nobjective = "feasibility"\n')
    d = design.run(f)
    feas = d["axes"]["longitudinal"]
    assert all(item["ok"] for k, item in feas["checks"].items() if k.startswith(("lmi", "spr", "PB")))
    pm_feas = feas["margins"]["output_feedback"]["phase_margin_deg"]
    assert pm_feas < 58.0


@pytest.mark.parametrize("axis", ["longitudinal", "lateral"])
def test_singular_value_margins_agree_with_python_control_frequency_response(ghv_design, axis):
    """alpha = min sigma_min(I + L(jw)) from python-control's frequency response of the same loops."""
    import control

    from generator import margins

    ax = ghv_design["axes"][axis]
    A, B, C, Kx, L = (np.array(ax[k]) for k in ("A", "B", "C", "Kx", "L"))
    w = np.logspace(-3, 6, 3000)
    for key, loop in (("state_feedback", margins.state_feedback_loop(A, B, Kx)),
                      ("output_feedback", margins.output_feedback_loop(A, B, C, Kx, L))):
        sys_ = control.ss(loop.A, loop.B, loop.C, np.zeros((loop.m, loop.m)))
        resp = control.frequency_response(sys_, w)
        Lw = np.moveaxis(np.atleast_3d(resp.complex).reshape(loop.m, loop.m, -1), -1, 0)
        smin = np.linalg.svd(np.eye(loop.m)[None] + Lw, compute_uv=False)[:, -1]
        alpha_pc = min(1.0, float(smin.min()))
        assert ax["margins"][key]["alpha"] == pytest.approx(alpha_pc, rel=2e-3, abs=1e-6)
