"""Invariants of the rigid body: attitude kinematics against scipy's rotations, energy and angular momentum
with aerodynamics and thrust off."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sil.plant import Plant, PlantConfig


def free_body(x0, seconds, backend="c"):
    plant = Plant(PlantConfig(aero_on=False), backend=backend)
    plant.set_thrust(0.0)
    plant.state = x0
    plant.step((0.0, 0.0, 0.0), seconds)
    return plant


def initial(attitude, rates, velocity=(5000.0, 300.0, -200.0)):
    x = np.zeros(18)
    x[2] = -80000.0
    x[3:6] = velocity
    x[6:9] = attitude
    x[9:12] = rates
    return x


@pytest.mark.parametrize("rates", [(0.8, 0.0, 0.0), (0.0, 0.3, -0.2)])
def test_euler_kinematics_follow_the_exact_rotation(rates):
    """With Iyy = Izz these body rates are constant (torque-free), so the attitude is R0 exp(t [w]x)."""
    attitude = (0.2, 0.3, 1.0)
    t = 1.5
    plant = free_body(initial(attitude, rates), t)
    np.testing.assert_allclose(plant.state[9:12], rates, atol=1e-13)
    r0 = Rotation.from_euler("ZYX", attitude[::-1])
    exact = r0 * Rotation.from_rotvec(np.array(rates) * t)
    psi, theta, phi = exact.as_euler("ZYX")
    got = plant.state[6:9]
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
    np.testing.assert_allclose(wrap(got - [phi, theta, psi]), 0.0, atol=1e-10)


def test_energy_and_angular_momentum_are_conserved_without_aero_and_thrust():
    x0 = initial((0.1, -0.2, 0.4), (0.3, -0.2, 0.25), velocity=(4000.0, 200.0, 150.0))
    plant = free_body(x0, 0.01)
    cfg = plant.config
    g = cfg.aero().gravity_ft_s2
    mg = cfg.mass_geometry
    J = np.array([[mg.ixx_slug_ft2, 0.0, -mg.ixz_slug_ft2], [0.0, mg.iyy_slug_ft2, 0.0],
                  [-mg.ixz_slug_ft2, 0.0, mg.izz_slug_ft2]])

    def invariants(x):
        w = x[9:12]
        energy = 0.5 * mg.mass_slug * x[3:6] @ x[3:6] + 0.5 * w @ J @ w + mg.mass_slug * g * (-x[2])
        att = Rotation.from_euler("ZYX", x[6:9][::-1])
        h_inertial = att.apply(J @ w)       # angular momentum, NED axes
        return energy, h_inertial

    e0, h0 = invariants(x0)
    plant = free_body(x0, 3.0)
    e1, h1 = invariants(plant.state)
    assert abs(e1 - e0) / e0 < 1e-11
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-9 * np.linalg.norm(h0))
    # The rates genuinely changed (a non-trivial torque-free motion was integrated).
    assert np.max(np.abs(plant.state[9:12] - x0[9:12])) > 1e-3


def test_ballistic_position_follows_gravity():
    """No aero, no thrust, no rotation: NED position is x0 + v t + g t^2 / 2 (down)."""
    x0 = initial((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), velocity=(5000.0, 0.0, 0.0))
    t = 2.0
    plant = free_body(x0, t)
    g = plant.config.aero().gravity_ft_s2
    assert plant.state[0] == pytest.approx(5000.0 * t, rel=1e-12)
    assert plant.state[2] == pytest.approx(-80000.0 + 0.5 * g * t * t, rel=1e-12)
