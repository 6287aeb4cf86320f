"""The adaptive law does what Theorem 2 promises on the design's own (linear) plant with lost effectiveness.

The discrete flight-code algorithm (generator.codegen.reference.FloatModel, which the C matches back to back)
flies the design plant x' = Ap x + Bp (Lambda u) through a square wave of commands. Lambda = 0.3 I on the lateral
axis is beyond the baseline's gain margin (-6.5 dB at the input, factor 0.47): the baseline loses it, the
adaptive code keeps it.
"""

import numpy as np
import pytest

from conftest import ROOT

DESIGN = ROOT / "vehicles" / "ghv_m6_80kft_linearized.toml"


@pytest.fixture(scope="module")
def discrete_axes():
    from codegen_harness import committed_design
    from generator.codegen import discretize

    d = committed_design("vehicles/ghv_m6_80kft_linearized.toml")
    return {axis: discretize.build(d, axis) for axis in ("longitudinal", "lateral")}


def fly(D, lam, adapt, z_amp, t_end_s):
    """Square wave of period 10 s; returns (kept, rms of e_y over the second half, ||Theta|| at the end)."""
    from generator.codegen import discretize, reference

    Phi, Gam = discretize.zoh(D.Ap, D.Bp, D.T)
    mdl = reference.FloatModel(D)
    mdl.init()
    x = np.zeros(D.n_p)
    n = int(round(t_end_s / D.T))
    ey = []
    for k in range(n):
        t = k * D.T
        z = z_amp if (t % 10.0) < 5.0 else -z_amp
        y = D.Cp @ x
        u, _ = mdl.step(y, np.array([z]), adapt)
        x = Phi @ x + Gam @ (lam * np.asarray(u, dtype=float))
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e3:
            return False, np.inf, float(np.linalg.norm(mdl.theta))
        if t > t_end_s / 2:
            y_m = (D.C @ mdl.xc[: D.n])[: D.ell]
            ey.append(np.linalg.norm(y - y_m))
    return True, float(np.sqrt(np.mean(np.square(ey)))), float(np.linalg.norm(mdl.theta))


def test_adaptation_keeps_the_lateral_axis_the_baseline_loses_at_30_percent_effectiveness(discrete_axes):
    D = discrete_axes["lateral"]
    kept_base, _, _ = fly(D, 0.3, adapt=False, z_amp=0.3, t_end_s=30.0)
    kept_adapt, rms, theta = fly(D, 0.3, adapt=True, z_amp=0.3, t_end_s=30.0)
    assert not kept_base
    assert kept_adapt
    assert theta <= D.theta_max + 1e-9
    assert rms < 5e-3  # rad: the plant follows the CRM


def test_adaptation_reduces_the_output_error_under_lost_elevator_effectiveness(discrete_axes):
    D = discrete_axes["longitudinal"]
    kept_b, rms_b, _ = fly(D, 0.2, adapt=False, z_amp=0.05, t_end_s=30.0)
    kept_a, rms_a, theta = fly(D, 0.2, adapt=True, z_amp=0.05, t_end_s=30.0)
    assert kept_b and kept_a
    assert theta > 0.0
    assert rms_a < 0.95 * rms_b


def test_without_uncertainty_adaptation_changes_little(discrete_axes):
    D = discrete_axes["longitudinal"]
    _, rms_b, _ = fly(D, 1.0, adapt=False, z_amp=0.05, t_end_s=20.0)
    _, rms_a, theta = fly(D, 1.0, adapt=True, z_amp=0.05, t_end_s=20.0)
    assert rms_a == pytest.approx(rms_b, rel=0.1, abs=1e-5)
