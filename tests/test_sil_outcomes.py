"""The paper's three scenarios flown for their full 10 s with the real generated flight code, both back-ends,
against the README's outcome table (build/sil/summary.md): kept, phi overshoot, settle time (5 %), peak
surface and ||Theta|| at the end. The bands are the README's precision (half a unit of its last digit)."""

from __future__ import annotations

import pytest

from sil import report, runner, scenario
from sil_support import SCENARIOS, built

FLIGHT_S = 10.0
# README, "SIL": scenario -> (phi overshoot %, settle s, peak surface deg, ||Theta|| end)
README_OUTCOMES = {
    "a_nominal_baseline": (5.3, 4.9, 7.8, 0.0),
    "b_uncertain_baseline": (0.8, 3.0, 27.5, 0.0),
    "c_uncertain_adaptive": (5.6, 5.0, 27.5, 0.73),
}
# half a unit of the last printed digit
BANDS = (0.05, 0.05, 0.05, 0.005)


@pytest.fixture(scope="module", params=["float32", "fixed"])
def flights(request, tmp_path_factory):
    b = built(request.param)
    out = {}
    for name in README_OUTCOMES:
        sc = scenario.load(SCENARIOS / f"{name}.toml")
        r = runner.run(sc, b, tmp_path_factory.mktemp(f"{name}_{request.param}"), duration_s=FLIGHT_S)
        assert r.numeric == request.param
        out[name] = (r, report.metrics(r))
    return out


@pytest.mark.parametrize("name", sorted(README_OUTCOMES))
def test_scenario_keeps_the_vehicle_for_the_full_flight(flights, name):
    r, m = flights[name]
    assert not m["diverged"], r.reason
    assert m["t_end_s"] == pytest.approx(FLIGHT_S, abs=1e-9)


@pytest.mark.parametrize("name", sorted(README_OUTCOMES))
def test_scenario_outcome_is_the_readme_table(flights, name):
    _, m = flights[name]
    got = (m["phi_overshoot_pct"], m["settle_time_s"], m["max_surface_deg"], m["theta_norm_end"])
    for label, g, want, band in zip(("overshoot %", "settle s", "peak surface deg", "||Theta|| end"), got,
                                    README_OUTCOMES[name], BANDS):
        assert g is not None, label
        assert abs(g - want) <= band, f"{name}: {label} {g:.4g}, README {want}"


def test_baselines_never_adapt_and_the_adaptive_run_does(flights):
    assert flights["a_nominal_baseline"][1]["theta_norm_end"] == 0.0
    assert flights["b_uncertain_baseline"][1]["theta_norm_end"] == 0.0
    assert flights["c_uncertain_adaptive"][1]["theta_norm_end"] > 0.5
