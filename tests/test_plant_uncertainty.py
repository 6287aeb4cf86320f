"""The uncertainty knobs produce the Lambda and Psi of eq. (1) that uncertainty.py and docs/ghv-model.md
document, shown by linearising the plant."""

import numpy as np
import pytest

from sil.plant import PlantConfig, Uncertainty, trim
from sil.plant.linearize import IW, axis_matrices, jacobian, lambda_psi


def lin(unc, at=None):
    """Axis matrices of the vehicle with knobs ``unc`` at its own trim (or at trim point ``at``)."""
    config = PlantConfig(uncertainty=unc)
    tp = trim(config, 6.0, 80000.0)
    if at is None:
        A, B = jacobian(tp)
    else:
        P = config.params(at.thrust_lbf)
        A, B = jacobian(at, P)
    return tp, {ax: axis_matrices(A, B, ax) for ax in ("longitudinal", "lateral")}


@pytest.fixture(scope="module")
def nominal():
    return lin(Uncertainty())[1]


def test_effectiveness_gives_lambda_0_6_and_no_psi(nominal):
    _, knob = lin(Uncertainty(effectiveness=0.6))
    for ax in ("longitudinal", "lateral"):
        lp = lambda_psi(*nominal[ax], *knob[ax])
        np.testing.assert_allclose(lp.Lambda, 0.6 * np.eye(lp.Lambda.shape[0]), atol=1e-7)
        assert lp.psi_norm < 1e-6
        assert lp.lambda_residual < 1e-9


def test_roll_scale_scales_the_airframe_roll_row_only(nominal):
    _, knob = lin(Uncertainty(roll_scale=0.1))
    A0, B0 = nominal["lateral"]
    A1, B1 = knob["lateral"]
    want = A0.copy()
    want[1, :3] *= 0.1                       # L_beta, L_p, L_r
    np.testing.assert_allclose(A1, want, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(B1, B0, rtol=1e-10, atol=1e-12)
    lp = lambda_psi(A0, B0, A1, B1)
    np.testing.assert_allclose(lp.Lambda, np.eye(2), atol=1e-9)
    # Psi^T = B^+ dA: matched except for the small beta-row entry of the rudder column (documented 0.0038).
    assert lp.psi_residual == pytest.approx(0.0038, abs=2e-4)
    np.testing.assert_allclose(lin(Uncertainty(roll_scale=0.1))[1]["longitudinal"][0], nominal["longitudinal"][0],
                               rtol=1e-9)


def test_roll_scale_on_controls_scales_the_roll_row_of_b(nominal):
    _, knob = lin(Uncertainty(roll_scale=0.1, roll_scale_controls=True))
    B0 = nominal["lateral"][1]
    want = B0.copy()
    want[1] *= 0.1
    np.testing.assert_allclose(knob["lateral"][1], want, rtol=1e-9, atol=1e-12)


def test_cg_shift_transfers_moments_with_the_documented_signs():
    """At one and the same state, the CG-shifted plant differs from the nominal one by exactly
    dM/Iyy = -dx dZ/Iyy and dN/Izz = +dx dY/Izz, with Z, Y the aerodynamic forces' derivatives."""
    dx = 1.6
    config = PlantConfig(uncertainty=Uncertainty(cg_shift_ft=dx))
    tp = trim(config, 6.0, 80000.0)
    A1, B1 = jacobian(tp)
    A0, B0 = jacobian(tp, PlantConfig().params(tp.thrust_lbf))   # nominal vehicle at the same state
    mg = config.mass_geometry
    c = config.aero().coefficients
    m, V, qS = mg.mass_slug, tp.airspeed_ft_s, tp.qbar_psf * mg.area_ft2
    a, de = tp.alpha_rad, tp.surfaces_deg[0]
    # Independent closed form: body Z = -qS (C_L cos a + C_D sin a), C_D = C_D0 + K_D C_Laf^2.
    CLaf = c.CL0 + c.CLa * a
    CL = CLaf + c.CLde * de
    CD = c.CD0 + c.KD * CLaf ** 2
    Z_a = -qS * ((c.CLa * np.cos(a) - CL * np.sin(a)) + (2 * c.KD * CLaf * c.CLa * np.sin(a) + CD * np.cos(a)))
    Z_de = -qS * c.CLde * np.cos(a)
    iq, ia, ib, ip, ir = IW["q"], IW["alpha"], IW["beta"], IW["p"], IW["r"]
    assert A1[iq, ia] - A0[iq, ia] == pytest.approx(-dx * Z_a / mg.iyy_slug_ft2, rel=1e-6)
    assert B1[iq, 0] - B0[iq, 0] == pytest.approx(-dx * Z_de / mg.iyy_slug_ft2, rel=1e-6)
    half = mg.span_ft / (2 * V)
    for col, Y in ((ib, qS * c.CYb), (ip, qS * c.CYp * half), (ir, qS * c.CYr * half)):
        assert A1[ir, col] - A0[ir, col] == pytest.approx(dx * Y / mg.izz_slug_ft2, rel=1e-6)
    assert B1[ir, 2] - B0[ir, 2] == pytest.approx(dx * qS * c.CYdr / mg.izz_slug_ft2, rel=1e-6)
    # Forces and the rolling moment do not change.
    for row in (IW["alpha"], IW["beta"], IW["p"], IW["V"]):
        np.testing.assert_allclose(A1[row], A0[row], rtol=1e-9, atol=1e-9)


def test_cg_shift_numbers_documented_in_ghv_model_md(nominal):
    tp, knob = lin(Uncertainty(cg_shift_ft=1.6))
    Alon, Blon = knob["longitudinal"]
    Alat, Blat = knob["lateral"]
    assert tp.surfaces_deg[0] == pytest.approx(16.18, abs=0.005)
    assert Alon[1, 0] == pytest.approx(75.68, abs=0.005)          # M_alpha, 1/s^2 (nominal 4.569)
    assert Blon[1, 0] == pytest.approx(-0.15595, abs=5e-5)          # M_de, 1/(deg s^2)
    assert Alat[2, 0] == pytest.approx(-18.79, abs=0.005)          # N_beta (nominal 1.9465)
    assert Blat[2, 1] == pytest.approx(-0.2291, abs=5e-5)          # N_dr
    lon = lambda_psi(*nominal["longitudinal"], Alon, Blon)
    lat = lambda_psi(*nominal["lateral"], Alat, Blat)
    assert lon.Lambda[0, 0] == pytest.approx(0.840, abs=5e-4)
    assert lon.psi_norm == pytest.approx(383.1, abs=0.5)
    assert lat.psi_norm == pytest.approx(136.9, abs=0.5)


def test_paper_combination_numbers_documented_in_ghv_model_md(nominal):
    tp, knob = lin(Uncertainty.paper())
    assert tp.surfaces_deg[0] == pytest.approx(26.97, abs=0.005)
    lon = lambda_psi(*nominal["longitudinal"], *knob["longitudinal"])
    lat = lambda_psi(*nominal["lateral"], *knob["lateral"])
    assert lon.Lambda[0, 0] == pytest.approx(0.504, abs=5e-4)
    np.testing.assert_allclose(lat.Lambda, [[0.600, -0.186], [0.0, 0.456]], atol=5e-4)
    assert lon.psi_norm == pytest.approx(383.1, abs=0.5)
    assert lat.psi_norm == pytest.approx(91.2, abs=0.5)
