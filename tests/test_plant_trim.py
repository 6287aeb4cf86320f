"""Trim: the paper's condition, residuals below 1e-8, knobs, and a trim that cannot be had."""

import math

import numpy as np
import pytest

from sil.plant import Plant, PlantConfig, TrimError, Uncertainty, trim
from sil.plant.trim import trim_many

CASES = [Uncertainty(), Uncertainty(effectiveness=0.6), Uncertainty(cg_shift_ft=1.6), Uncertainty(roll_scale=0.1),
         Uncertainty.paper(), Uncertainty.paper(roll_scale_controls=True)]


def test_nominal_trim_is_the_papers():
    tp = trim(PlantConfig(), 6.0, 80000.0)
    assert math.degrees(tp.alpha_rad) == pytest.approx(-0.59, abs=1e-9)
    assert math.degrees(tp.state[7]) == pytest.approx(-0.59, abs=1e-9)      # theta = alpha: level flight
    assert tp.surfaces_deg[0] == pytest.approx(7.8, abs=1e-9)
    assert tp.surfaces_deg[1:] == (0.0, 0.0)
    assert tp.qbar_psf == pytest.approx(1474.5, abs=0.05)


@pytest.mark.parametrize("unc", CASES, ids=lambda u: u.describe())
def test_trim_residuals_are_below_1e8_and_every_derivative_vanishes(unc):
    config = PlantConfig(uncertainty=unc)
    tp = trim(config, 6.0, 80000.0)
    assert tp.residual < 1e-8
    plant = Plant(config)
    plant.trim(6.0, 80000.0)
    d = plant.derivative()
    assert abs(d[0] - tp.airspeed_ft_s) < 1e-9          # north speed is the airspeed
    assert np.max(np.abs(d[1:])) < 1e-8


def test_effectiveness_scales_the_trim_deflection_and_nothing_else():
    nominal = trim(PlantConfig(), 6.0, 80000.0)
    weak = trim(PlantConfig(uncertainty=Uncertainty(effectiveness=0.6)), 6.0, 80000.0)
    assert weak.surfaces_deg[0] == pytest.approx(nominal.surfaces_deg[0] / 0.6, rel=1e-10)
    assert weak.alpha_rad == pytest.approx(nominal.alpha_rad, rel=1e-10)
    assert weak.thrust_lbf == pytest.approx(nominal.thrust_lbf, rel=1e-10)


def test_cg_shift_trim_elevator_follows_the_weight_moment():
    """Aft CG: the weight, carried by Z, adds a nose-up moment dx W that the elevator must cancel."""
    config = PlantConfig(uncertainty=Uncertainty(cg_shift_ft=1.6))
    tp = trim(config, 6.0, 80000.0)
    nominal = trim(PlantConfig(), 6.0, 80000.0)
    mg = config.mass_geometry
    weight = mg.mass_slug * config.aero().gravity_ft_s2
    m_de = 0.18561 * mg.iyy_slug_ft2                    # |M_de| Iyy, ft lbf per deg
    # First-order estimate (ignores the small change of alpha and of Z with the new elevator).
    estimate = nominal.surfaces_deg[0] + 1.6 * weight / m_de
    assert tp.surfaces_deg[0] == pytest.approx(estimate, rel=0.03)
    assert tp.surfaces_deg[0] > nominal.surfaces_deg[0]


def test_untrimmable_vehicle_is_reported_with_the_surface_and_limit():
    config = PlantConfig(uncertainty=Uncertainty(effectiveness=0.4, cg_shift_ft=1.6))
    with pytest.raises(TrimError, match=r"elevator needs .* beyond its \+-30 deg limit"):
        trim(config, 6.0, 80000.0)


def test_trim_outside_the_atmosphere_is_a_trim_error():
    with pytest.raises(TrimError, match="outside the US 1976"):
        trim(PlantConfig(), 6.0, 400000.0)


def test_batched_trim_equals_the_single_trim():
    configs = [PlantConfig(uncertainty=u) for u in CASES]
    many = trim_many(configs, 6.0, 80000.0)
    for config, tp in zip(configs, many):
        one = trim(config, 6.0, 80000.0)
        assert tp.residual < 1e-8
        np.testing.assert_allclose(tp.state, one.state, rtol=1e-10, atol=1e-12)
        assert tp.thrust_lbf == pytest.approx(one.thrust_lbf, rel=1e-10)


def test_trim_holds_for_a_second_of_flight():
    plant = Plant(PlantConfig(uncertainty=Uncertainty.paper()))
    tp = plant.trim()
    x0 = plant.state
    plant.step(tp.commands_deg, 1.0)
    x = plant.state
    assert x[0] == pytest.approx(tp.airspeed_ft_s, rel=1e-9)
    np.testing.assert_allclose(x[1:], x0[1:], atol=1e-7)


@pytest.mark.parametrize("mach", [5.0, 7.0])
def test_trim_converges_around_the_condition_and_alpha_rises_with_altitude(mach):
    alphas = []
    for alt in (70000.0, 80000.0, 90000.0):
        tp = trim(PlantConfig(), mach, alt)
        assert tp.residual < 1e-8
        # Lift balance in stability axes, from the trim's own numbers: qbar S C_L + T sin(alpha) = m g.
        cfg = PlantConfig()
        c, mg = cfg.aero().coefficients, cfg.mass_geometry
        CL = c.CL0 + c.CLa * tp.alpha_rad + c.CLde * tp.surfaces_deg[0]
        lift = tp.qbar_psf * mg.area_ft2 * CL + tp.thrust_lbf * math.sin(tp.alpha_rad)
        assert lift == pytest.approx(mg.mass_slug * cfg.aero().gravity_ft_s2, rel=1e-10)
        alphas.append(tp.alpha_rad)
    assert alphas[0] < alphas[1] < alphas[2]          # thinner air, more incidence for the same lift
