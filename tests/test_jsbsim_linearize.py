"""The JSBSim plant's linearisation: the two methods agree, the linear model predicts the nonlinear response to
small doublets, and the knobs move it as the physics says."""

import math

import numpy as np
import pytest
import scipy.linalg

from sil.jsbsim import JsbsimPlant
from sil.jsbsim.linearize import axis_matrices, linearize
from sil.plant.linearize import IW, lambda_psi

#: The two linearisations agree on every entry of the design axes' [Ap Bp] to this fraction of the row's largest
#: entry (measured: 1.8e-11 longitudinal, 6.6e-10 lateral).
METHODS_AGREE = 1e-6
#: Doublets (1 s, 400 Hz): the linear model driven by the actuators' positions follows the nonlinear plant to
#: this fraction of the response's peak (measured: see each case).
DOUBLET_TOL = 0.02


@pytest.fixture(scope="module")
def nominal():
    plant = JsbsimPlant("f16")
    plant.trim(0.6, 15000.0)
    return plant, linearize(plant)


def test_central_differences_agree_with_fglinearization(nominal):
    _, lin = nominal
    for axis in ("longitudinal", "lateral"):
        assert lin.disagreement[axis] < METHODS_AGREE
        a, b = lin.axis(axis)
        af, bf = lin.axis(axis, fgl=True)
        np.testing.assert_allclose(a, af, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(b, bf, rtol=1e-6, atol=1e-9)
    # The dropped cross-coupling of a symmetric aircraft in wings-level flight is small, and reported.
    assert all(v < 1e-3 for v in lin.coupling.values())


@pytest.mark.parametrize("surface, amp_deg, channels", [
    (0, 0.5, ("q", "alpha")),        # measured 7.2e-3 of the peak
    (1, 1.0, ("p", "r", "phi")),     # measured 6.9e-3
    (2, 1.0, ("p", "r", "beta")),    # measured 5.8e-3
])
def test_small_doublet_linear_and_nonlinear_responses_agree(nominal, surface, amp_deg, channels):
    err = doublet_errors(*nominal, surface, amp_deg, channels)
    assert all(e < DOUBLET_TOL for e in err.values()), err


def doublet_errors(plant, lin, surface, amp_deg, channels) -> dict[str, float]:
    """A 1 s doublet of one surface on the nonlinear plant and on the linear model driven by the positions the
    actuators reached (the design plant has no actuator): {channel: largest difference / the linear peak}."""
    tp = plant.trim_point
    plant.set_initial({})
    dt = 1.0 / 400.0
    n = lin.A.shape[0]
    M = scipy.linalg.expm(np.block([[lin.A, lin.B], [np.zeros((3, n + 3))]]) * dt)
    Phi, Gam = M[:n, :n], M[:n, n:]
    u0 = np.array(tp.surfaces_deg)
    x = np.zeros(n)
    y0 = plant.sensors()
    nl, li = [], []
    for k in range(600):
        du = np.zeros(3)
        du[surface] = amp_deg if k < 200 else -amp_deg if k < 400 else 0.0
        plant.step(tuple(u0 + du), dt)
        x = Phi @ x + Gam @ (np.array(plant.truth().surface_deg) - u0)
        y = plant.sensors()
        nl.append([y[c] - y0[c] for c in channels])
        li.append([x[IW[c]] for c in channels])
    nl, li = np.array(nl), np.array(li)
    err = np.abs(nl - li).max(axis=0) / np.abs(li).max(axis=0)
    return {c: float(e) for c, e in zip(channels, err)}


def axis_lin(unc):
    plant = JsbsimPlant("f16", uncertainty=unc)
    plant.trim(0.6, 15000.0)
    return plant, linearize(plant)


def test_surface_effectiveness_is_lambda(nominal):
    _, lin0 = nominal
    _, lin1 = axis_lin({"effectiveness_elevator": 0.5, "effectiveness_rudder": 0.8})
    for axis, expect in (("longitudinal", [0.5]), ("lateral", [1.0, 0.8])):
        a0, b0 = axis_matrices(lin0.A, lin0.B, axis)
        a1, b1 = axis_matrices(lin1.A, lin1.B, axis)
        lp = lambda_psi(a0, b0, a1, b1)
        np.testing.assert_allclose(lp.Lambda, np.diag(expect), atol=1e-6)
        assert lp.psi_norm < 1e-3                 # the airframe is unchanged (the trim elevator moves)


def test_cg_shift_moves_m_alpha_by_minus_dx_z_alpha_over_iyy(nominal):
    plant0, lin0 = nominal
    dx = 0.5
    plant1, lin1 = axis_lin({"cg_shift_ft": dx})
    f = plant0.fdm
    m, iyy, V = f["inertia/mass-slugs"], f["inertia/iyy-slugs_ft2"], plant0.trim_point.airspeed_ft_s
    assert plant1.fdm["inertia/cg-x-in"] - f["inertia/cg-x-in"] == pytest.approx(12.0 * dx)
    assert plant1.fdm["inertia/iyy-slugs_ft2"] == pytest.approx(iyy, rel=1e-9)     # about the moved CG
    a0, _ = axis_matrices(lin0.A, lin0.B, "longitudinal")
    a1, _ = axis_matrices(lin1.A, lin1.B, "longitudinal")
    z_alpha = m * V * a0[0, 0]                   # alpha-dot = Z / (m V) + q: Z_alpha, lbf/rad
    # The moment about a CG dx aft gains -dx Z: M_alpha grows by -dx Z_alpha / Iyy (less static stability).
    assert a1[1, 0] - a0[1, 0] == pytest.approx(-dx * z_alpha / iyy, rel=0.02)   # measured 0.35 %


def test_mass_scale_divides_z_alpha_by_the_mass(nominal):
    plant0, lin0 = nominal
    plant1, lin1 = axis_lin({"mass_scale": 1.2})
    m0, m1 = plant0.fdm["inertia/mass-slugs"], plant1.fdm["inertia/mass-slugs"]
    assert m1 / m0 == pytest.approx((1.2 * 17400.0 + 230.0 + 3000.0) / 20630.0, rel=1e-6)  # empty weight scaled
    a0, _ = axis_matrices(lin0.A, lin0.B, "longitudinal")
    a1, _ = axis_matrices(lin1.A, lin1.B, "longitudinal")
    # Z_alpha / (m V): the force per alpha is nearly that of the nominal trim, the mass is not.
    assert a1[0, 0] / a0[0, 0] == pytest.approx(m0 / m1, rel=0.01)                  # measured 0.06 %
    # The extra weight is carried by extra alpha: d_alpha = dm g / -Z_alpha (measured within 1 %).
    z_alpha = m0 * plant0.trim_point.airspeed_ft_s * a0[0, 0]
    d_alpha = math.radians(plant1.trim_point.alpha_deg - plant0.trim_point.alpha_deg)
    assert d_alpha == pytest.approx((m1 - m0) * plant0.fdm["accelerations/gravity-ft_sec2"] / -z_alpha, rel=0.03)
    assert math.isclose(plant1.fdm["inertia/iyy-slugs_ft2"] / plant0.fdm["inertia/iyy-slugs_ft2"], 1.2, rel_tol=0.02)


def test_where_the_methods_differ_the_nonlinear_plant_sides_with_central_differences():
    """JSBSim's F-15 has alpha-dot aerodynamics (C_L_alpha-dot, C_m_alpha-dot): there FGLinearization's alpha row
    is 4 % off (measured 4.3e-2 of the row), and an elevator doublet on the nonlinear plant follows the central
    differences (measured 0.6 % of the peak alpha) rather than FGLinearization (3.7 %)."""
    import dataclasses

    plant = JsbsimPlant("f15")
    plant.trim(0.8, 25000.0)
    lin = linearize(plant)
    assert lin.disagreement["longitudinal"] > 1e-2
    fgl = dataclasses.replace(lin, A=lin.A_fgl, B=lin.B_fgl)
    central_err = doublet_errors(plant, lin, 0, 0.5, ("alpha",))["alpha"]
    fgl_err = doublet_errors(plant, fgl, 0, 0.5, ("alpha",))["alpha"]
    assert central_err < DOUBLET_TOL < fgl_err
