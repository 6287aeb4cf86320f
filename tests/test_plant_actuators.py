"""Actuators: second-order response against the closed form, position and rate limits inside the dynamics."""

import numpy as np
import pytest
from scipy import signal

from sil.plant import Plant, PlantConfig


def trimmed():
    plant = Plant(PlantConfig())
    tp = plant.trim()
    return plant, tp.commands_deg.copy()


def test_small_step_follows_the_second_order_transfer_function():
    plant, u = trimmed()
    step = 0.05                       # deg: the rate demand wn/(2 zeta) * 0.05 = 5.4 deg/s, far from 100
    u[1] += step                      # aileron
    t = np.arange(81) * plant.dt_s              # lsim's time starts at T[0] = 0
    got = [0.0]
    for _ in t[1:]:
        plant.step(u)
        got.append(plant.state[13])
    wn, zeta = 150.0, 0.7
    _, want = signal.step(([wn * wn], [1.0, 2 * zeta * wn, wn * wn]), T=t)
    # RK4 at |s dt| = 0.075: a global error of about 2e-7 of the step size.
    np.testing.assert_allclose(np.array(got) / step, want, atol=5e-7)


def test_large_steps_respect_position_and_rate_limits():
    plant = Plant(PlantConfig(aero_on=False))    # the surfaces alone: no airframe to depart
    plant.state = np.r_[0.0, 0.0, -80000.0, 5000.0, np.zeros(14)]
    u = np.zeros(3)
    pos, rate = [], []
    for k in range(6000):                        # 3 s: +-45 deg commands (clipped to +-30), 1 s each
        u_k = u.copy()
        u_k[:] = 45.0 if (k // 2000) % 2 == 0 else -45.0
        plant.step(u_k)
        x = plant.state
        pos.append(x[12:15].copy())
        rate.append(x[15:18].copy())
    pos, rate = np.array(pos), np.array(rate)
    assert np.max(np.abs(pos)) <= 30.0
    assert np.max(np.abs(rate)) <= 100.0
    assert np.max(pos) == 30.0 and np.min(pos) == -30.0          # reached the stops and stayed there
    assert np.max(np.abs(rate)) > 99.0                             # ran at the rate limit
    # Slewing 60 deg at 100 deg/s takes at least 0.6 s: the position never jumps.
    assert np.max(np.abs(np.diff(pos, axis=0))) <= 100.0 * plant.dt_s + 1e-12


def test_surface_at_a_stop_has_zero_outward_rate():
    plant = Plant(PlantConfig(aero_on=False))
    plant.state = np.r_[0.0, 0.0, -80000.0, 5000.0, np.zeros(14)]
    u = np.full(3, 30.0)
    plant.step(u, 1.0)
    x = plant.state
    np.testing.assert_array_equal(x[12:15], 30.0)
    assert np.all(x[15:18] <= 0.0)


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_command_beyond_the_limit_is_clipped(backend):
    plant = Plant(PlantConfig(aero_on=False), backend=backend)
    plant.state = np.r_[0.0, 0.0, -80000.0, 5000.0, np.zeros(14)]
    u = np.array([0.0, 0.0, 1e6])
    plant.step(u, 0.5)
    assert plant.state[14] == 30.0
