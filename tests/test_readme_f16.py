"""The README's F-16 figures ("Bring your own aircraft"), each pinned at the precision it is printed with (half a
unit of its last digit): the design's margins, the tuning table's measured effects, the SIL outcome table of
scenarios/f16/ (10 s, float32, in-process), the trim limit and the campaign's result."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from sil import report, runner, scenario

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "vehicles" / "f16_m06_15kft.toml"
F16 = ROOT / "scenarios" / "f16"


def _near(got, want, digits):
    return abs(got - want) <= 0.5 * 10.0 ** -digits + 1e-12


def _margins(path):
    from codegen_harness import committed_design
    from generator import design

    d = committed_design(str(DESIGN.relative_to(ROOT))) if path == DESIGN else design.run(str(path))
    return {ax: d["axes"][ax]["margins"]["output_feedback"] for ax in ("longitudinal", "lateral")}, d


def test_readme_f16_design_margins():
    m, d = _margins(DESIGN)
    assert d["certificate_ok"]
    lon, lat = m["longitudinal"], m["lateral"]
    for got, want in zip((*lon["gain_margin_db"], lon["phase_margin_deg"]), (-15.4, 40.0, 59.3)):
        assert _near(got, want, 1)
    for got, want in zip((*lat["gain_margin_db"], lat["phase_margin_deg"]), (-12.1, 24.0, 55.9)):
        assert _near(got, want, 1)


# README tuning table: (override of the F-16 design, axis, output-feedback margins (lo dB, hi dB, PM deg) or
# ||L|| and the fastest CRM mode)
# ||L|| and the fastest CRM mode), and whether the design-time flight check passes
TUNING = [
    ('[axes.lateral.tuning]\nq_eps_factor = 1.001', "lateral", (-5.4, 3.5, 26.7), True),
    ('[axes.lateral.tuning.L]\nobjective = "feasibility"', "lateral", (-0.1, 0.1, 0.5), False),
    ('[axes.longitudinal.lqr]\nQ = [0.0, 0.0, 1e9]', "longitudinal", (-10.7, 11.9, None), False),
]


@pytest.mark.parametrize("override, axis, want, flies", TUNING)
def test_readme_tuning_table_margins(tmp_path, override, axis, want, flies):
    p = tmp_path / "tuned.toml"
    p.write_text(f'extends = "{DESIGN}"\n{override}\n')
    m, d = _margins(p)
    checks = d["axes"][axis]["checks"]
    assert all(c["ok"] for k, c in checks.items() if k != "flight_check")     # the paper's items certify it
    assert checks["flight_check"]["ok"] is flies and d["certificate_ok"] is flies
    got = (*m[axis]["gain_margin_db"], m[axis]["phase_margin_deg"])
    for g, w in zip(got, want):
        if w is not None:
            assert _near(g, w, 1), (override, got)


def test_readme_tuning_table_kalman_weight_sets_the_size_of_l(tmp_path):
    from codegen_harness import committed_design
    from generator import design

    assert _near(committed_design(str(DESIGN.relative_to(ROOT)))["axes"]["lateral"]["figures"]["norm_L"], 615, 0)
    p = tmp_path / "fast.toml"
    p.write_text(f'extends = "{DESIGN}"\n[axes.lateral.tuning.L]\nkalman_q = 1e8\n')
    f = design.run(str(p))["axes"]["lateral"]["figures"]
    assert abs(f["norm_L"] / 6.7e5 - 1) < 0.0075 and abs(f["fastest_crm_mode_rad_s"] / 6.7e5 - 1) < 0.0075


# README "Measured on the F-16": scenario -> (outcome, overshoot %, settle s, peak surface deg, ||Theta|| end);
# a lost flight: ("lost", t_end_s, peak surface, ||Theta||)
TABLE = {
    "a_nominal_roll30": ("kept", 4.1, 1.28, 11.5, 0.0),
    "b_nominal_pitch_rate": ("kept", 4.2, 0.42, 2.2, 0.0),
    "c_uncertain_baseline": ("kept", 10.0, 2.04, 21.5, 0.0),
    "d_uncertain_adaptive": ("kept", 10.9, 1.98, 21.5, 5.7),
    "e_edge_baseline": ("lost", 7.30, 25.0, 0.0),
    "f_edge_adaptive": ("lost", 7.32, 25.0, 49.8),
}


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    from test_sil_f16 import built

    b = built("float32")
    return {name: runner.run(scenario.load(F16 / f"{name}.toml"), b, tmp_path_factory.mktemp(name))
            for name in TABLE}


@pytest.mark.parametrize("name", sorted(TABLE))
def test_readme_f16_outcome_table(flights, name):
    r = flights[name]
    m = report.metrics(r)
    want = TABLE[name]
    if want[0] == "kept":
        assert not r.diverged, r.reason
        q = name.startswith("b_")
        over = m["q_overshoot_pct" if q else "phi_overshoot_pct"]
        settle = m["q_settle_time_s" if q else "settle_time_s"]
        assert _near(over, want[1], 1) and _near(settle, want[2], 2)
        assert _near(m["max_surface_deg"], want[3], 1) and _near(m["theta_norm_end"], want[4], 1)
    else:
        assert r.diverged and "alpha" in r.reason
        assert _near(r.t_end_s, want[1], 2) and _near(m["max_surface_deg"], want[2], 1)
        assert _near(m["theta_norm_end"], want[3], 1)


def test_readme_f16_edge_trim_and_no_trim_below_it():
    """(e): the trim needs 21.6 deg of the elevator's 25; with 12 % effectiveness there is no trim."""
    from sil.jsbsim import JsbsimPlant
    from sil.plant import TrimError

    p = JsbsimPlant("f16", uncertainty={"effectiveness": 0.15, "cg_shift_ft": 2.0})
    assert _near(p.trim(0.6, 15000.0).commands_deg[0], 21.6, 1)
    with pytest.raises(TrimError, match="beyond the pitch control's authority"):
        JsbsimPlant("f16", uncertainty={"effectiveness": 0.12, "cg_shift_ft": 2.0}).trim(0.6, 15000.0)


def test_readme_f16_campaign_result(tmp_path):
    """campaigns/f16_roll30.toml, 40 cases of 10 s: no flight lost by either controller; phi RMSE p50 7.46 deg
    for both, p90 8.77 deg baseline and 8.84 deg adaptive."""
    import numpy as np

    from sil.campaign import config, engine, sim
    from test_sil_f16 import OUT, built

    built("float32")
    camp = config.load(ROOT / "campaigns" / "f16_roll30.toml")
    flight = sim.Flight(campaign=dataclasses.replace(camp, full_stack_sample=0), gen=str(OUT / "gen" / "float32"))
    rows = []
    engine.LocalEngine().run(flight, engine.batches(range(camp.cases), camp.batch_size), rows.extend)
    assert len(rows) == 2 * camp.cases == 80
    for ctl, p90 in (("baseline", 8.77), ("adaptive", 8.84)):
        mine = [r for r in rows if r["controller"] == ctl]
        assert not any(r["lost"] for r in mine)
        rmse = np.array([r["phi_rmse_deg"] for r in mine])
        assert _near(float(np.percentile(rmse, 50)), 7.46, 2) and _near(float(np.percentile(rmse, 90)), p90, 2)
    assert math.isfinite(rows[0]["phi_rmse_deg"])


def test_readme_f16_gear_up_trims_at_alpha_1_95_and_moves_the_design_axes_under_1_percent():
    import numpy as np

    from sil.jsbsim import JsbsimPlant

    down, up = JsbsimPlant("f16"), JsbsimPlant("f16", retract_gear=True)
    down.trim(0.6, 15000.0)
    t = up.trim(0.6, 15000.0)
    assert _near(math.degrees(t.alpha_rad), 1.95, 2)
    a, b = down.linearize(), up.linearize()
    for axis in a:
        for m_down, m_up in zip(a[axis], b[axis]):
            assert np.linalg.norm(m_up - m_down) < 0.01 * np.linalg.norm(m_down), axis
