"""sil/report.py's metrics on synthetic traces whose answers are known in closed form: a first-order step
(no overshoot, settle time tau ln(1/band), RMS error from the integral), an underdamped second-order step
(overshoot exp(-pi zeta / sqrt(1 - zeta^2))), a step down, a run that never settles and a diverged run."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from sil import report
from sil.scenario import Setpoint

DT = 1e-4
RAD = math.pi / 180.0


def _result(t, phi_deg, setpoints, band_pct=5.0, diverged=False, theta=(0.0, 0.0), q_deg_s=None):
    phi_cmd = np.zeros_like(t)
    q_cmd = np.zeros_like(t)
    for sp in setpoints:
        phi_cmd[t >= sp.t_s] = sp.phi_deg
        q_cmd[t >= sp.t_s] = sp.q_deg_s
    zeros = np.zeros_like(t)
    q = zeros if q_deg_s is None else q_deg_s * RAD
    traces = {"t": t, "phi": phi_deg * RAD, "phi_cmd": phi_cmd * RAD, "q": q, "q_cmd": q_cmd * RAD,
              "pos_elev": zeros + 1.5, "pos_ail": -2.5 + zeros, "pos_rud": zeros,
              "rate_elev": zeros, "rate_ail": zeros + 4.0, "rate_rud": zeros}
    sc = SimpleNamespace(name="synthetic", setpoints=tuple(setpoints), settle_band_pct=band_pct)
    tel = {"t": np.array([t[-1]]), "theta_norm_lon": np.array([theta[0]]), "theta_norm_lat": np.array([theta[1]])}
    counts = {"gcs_sent": 0, "gcs_received": 0}
    return SimpleNamespace(traces=traces, scenario=sc, t_end_s=float(t[-1]), diverged=diverged, telemetry=tel,
                           counts=counts, wall_s=1.0)


def test_first_order_step_has_no_overshoot_and_settles_at_tau_ln_20():
    tau, t0, amp, T = 0.4, 1.0, 10.0, 6.0
    t = np.arange(0.0, T + DT / 2, DT)
    phi = np.where(t >= t0, amp * (1.0 - np.exp(-(t - t0) / tau)), 0.0)
    m = report.metrics(_result(t, phi, [Setpoint(0.0, 0.0, 0.0), Setpoint(t0, amp, 0.0)]))
    assert m["phi_overshoot_pct"] == 0.0
    assert m["settle_time_s"] == pytest.approx(tau * math.log(20.0), abs=2 * DT)
    # RMS of the error: (1/T) int_0^(T - t0) amp^2 e^(-2 s / tau) ds
    ms = amp ** 2 * tau / 2.0 * (1.0 - math.exp(-2.0 * (T - t0) / tau)) / T
    assert m["phi_rmse_deg"] == pytest.approx(math.sqrt(ms), rel=1e-3)
    assert m["max_surface_deg"] == 2.5 and m["max_surface_rate_deg_s"] == 4.0


def test_a_pitch_rate_step_has_its_own_overshoot_settling_and_rms_error():
    """A first-order q step (no roll step): the q metrics follow the closed form, the roll ones stay empty."""
    tau, t0, amp, T = 0.2, 0.5, 3.0, 4.0
    t = np.arange(0.0, T + DT / 2, DT)
    q = np.where(t >= t0, amp * (1.0 - np.exp(-(t - t0) / tau)), 0.0)
    m = report.metrics(_result(t, np.zeros_like(t), [Setpoint(0.0, 0.0, 0.0), Setpoint(t0, 0.0, amp)], q_deg_s=q))
    assert m["q_overshoot_pct"] == 0.0
    assert m["q_settle_time_s"] == pytest.approx(tau * math.log(20.0), abs=2 * DT)
    ms = amp ** 2 * tau / 2.0 * (1.0 - math.exp(-2.0 * (T - t0) / tau)) / T
    assert m["q_rmse_deg_s"] == pytest.approx(math.sqrt(ms), rel=1e-3)
    assert m["phi_overshoot_pct"] == 0.0 and m["settle_time_s"] is None and m["phi_rmse_deg"] == 0.0


def test_underdamped_step_overshoot_matches_the_second_order_closed_form():
    zeta, wn, t0, amp = 0.3, 4.0, 0.5, 20.0
    t = np.arange(0.0, 12.0, DT)
    s = np.clip(t - t0, 0.0, None)
    wd = wn * math.sqrt(1.0 - zeta ** 2)
    y = 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1.0 - zeta ** 2) * np.sin(wd * s))
    m = report.metrics(_result(t, amp * y, [Setpoint(0.0, 0.0, 0.0), Setpoint(t0, amp, 0.0)]))
    assert m["phi_overshoot_pct"] == pytest.approx(100.0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)),
                                                   rel=1e-4)
    # the envelope bound of the 5 % settling time, 3 / (zeta wn) at most, and more than one period
    assert 2 * math.pi / wd < m["settle_time_s"] <= -math.log(0.05 * math.sqrt(1 - zeta ** 2)) / (zeta * wn) + DT


def test_step_down_counts_overshoot_below_the_new_command():
    t = np.arange(0.0, 4.0, DT)
    # from 10 to 0 at t = 1, dipping to -1.5 (15 % of the 10 deg step) at t = 2, then back to 0
    phi = np.where(t < 1.0, 10.0, np.where(t < 2.0, 10.0 - 11.5 * (t - 1.0), -1.5 + 1.5 * np.clip(t - 2.0, 0, 1)))
    m = report.metrics(_result(t, phi, [Setpoint(0.0, 10.0, 0.0), Setpoint(1.0, 0.0, 0.0)]))
    assert m["phi_overshoot_pct"] == pytest.approx(15.0, abs=1e-6)
    # inside |phi| <= 0.5 (5 % of 10) from t = 2 + 1/1.5 on
    assert m["settle_time_s"] == pytest.approx(1.0 + 1.0 / 1.5, abs=2 * DT)


def test_a_run_that_never_settles_or_diverged_has_no_settle_time():
    t = np.arange(0.0, 3.0, DT)
    phi = np.where(t >= 1.0, 10.0 + 2.0 * np.sin(20.0 * t), 0.0)     # +-20 % ripple forever
    sps = [Setpoint(0.0, 0.0, 0.0), Setpoint(1.0, 10.0, 0.0)]
    assert report.metrics(_result(t, phi, sps))["settle_time_s"] is None
    calm = np.where(t >= 1.0, 10.0, 0.0)
    assert report.metrics(_result(t, calm, sps))["settle_time_s"] == 0.0
    assert report.metrics(_result(t, calm, sps, diverged=True))["settle_time_s"] is None


def test_theta_norm_end_combines_both_axes_as_one_frobenius_norm():
    t = np.arange(0.0, 1.0, 0.01)
    m = report.metrics(_result(t, np.zeros_like(t), [Setpoint(0.0, 0.0, 0.0)], theta=(3.0, 4.0)))
    assert m["theta_norm_end"] == pytest.approx(5.0, abs=1e-12)
    assert m["phi_overshoot_pct"] == 0.0 and m["phi_rmse_deg"] == 0.0
