"""Sensors: true channels, and seeded noise, bias and delay."""

import math

import numpy as np
import pytest

from sil.plant import CHANNELS, Plant, PlantConfig, SensorErrors, SensorModel


def trimmed():
    plant = Plant(PlantConfig())
    tp = plant.trim()
    return plant, tp


def test_design_outputs_and_attitude_are_the_states():
    plant, tp = trimmed()
    plant.step(tp.commands_deg + np.array([0.5, 1.0, -1.0]), 0.1)
    x, y = plant.state, plant.sensors()
    assert set(y) == set(CHANNELS)
    assert (y["p"], y["q"], y["r"]) == (x[9], x[10], x[11])
    assert y["phi"] == pytest.approx(x[6]) and y["theta"] == x[7]
    V = math.sqrt(x[3] ** 2 + x[4] ** 2 + x[5] ** 2)
    assert y["airspeed"] == pytest.approx(V, rel=1e-15)
    assert y["alpha"] == pytest.approx(math.atan2(x[5], x[3]), rel=1e-15)
    assert y["beta"] == pytest.approx(math.asin(x[4] / V), rel=1e-15)
    assert y["altitude"] == -x[2]


def test_accelerometers_read_minus_gravity_in_level_trim():
    plant, tp = trimmed()
    y = plant.sensors()
    g = plant.config.aero().gravity_ft_s2
    theta = tp.state[7]
    # In unaccelerated flight the specific force balances gravity: f = -g_body = (g sin theta, 0, -g cos theta).
    assert y["ax"] == pytest.approx(g * math.sin(theta), rel=1e-9)
    assert y["ay"] == pytest.approx(0.0, abs=1e-12)
    assert y["az"] == pytest.approx(-g * math.cos(theta), rel=1e-9)
    assert y["mach"] == pytest.approx(6.0, rel=1e-12)
    assert y["qbar"] == pytest.approx(tp.qbar_psf, rel=1e-12)


def test_noise_bias_and_delay_are_deterministic_for_a_seed():
    errors = SensorErrors(noise={"q": 1e-3, "phi": 2e-3}, bias={"p": 0.01}, delay_s=0.01, seed=7)
    truths = [{name: float(k) for name in CHANNELS} for k in range(20)]
    a = [SensorModel(errors, rate_hz=400.0).read(t) for t in truths[:1]]
    m1, m2 = SensorModel(errors, rate_hz=400.0), SensorModel(errors, rate_hz=400.0)
    r1 = [m1.read(t) for t in truths]
    r2 = [m2.read(t) for t in truths]
    assert r1 == r2
    assert a[0]["p"] == pytest.approx(0.01)
    assert m1.delay_samples == 4
    for k, y in enumerate(r1):
        shown = max(k - 4, 0)                    # 10 ms at 400 Hz = 4 samples; the first value fills the line
        assert y["r"] == shown
        assert y["p"] == pytest.approx(shown + 0.01)
    noise = np.array([y["q"] - max(k - 4, 0) for k, y in enumerate(r1)])
    assert 0.0 < np.std(noise) < 3e-3
    r3 = [SensorModel(SensorErrors(noise={"q": 1e-3}, seed=8)).read(t)["q"] for t in truths[:3]]
    assert r3 != [y["q"] for y in r1[:3]]


def test_unknown_channel_is_rejected_with_its_name():
    with pytest.raises(ValueError, match="unknown channel 'gyro_x'"):
        SensorErrors(noise={"gyro_x": 0.1})
