"""Margins of continuous and sampled loops by the same functions (generator.margins, a loop with a sample time),
against closed forms and a brute-force evaluation on the unit circle."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from generator import margins


def _first_order(a: float, b: float, dt: float) -> margins.Loop:
    """L(z) = b / (z - a)."""
    return margins.Loop(np.array([[a]]), np.array([[b]]), np.array([[1.0]]), dt=dt)


def test_sampled_gain_margin_is_where_the_closed_loop_pole_leaves_the_unit_circle():
    # Closed loop pole a - g b: inside the unit circle for g < (1 + a) / b, i.e. L(-1) = -b / (1 + a) at Nyquist.
    a, b = 0.5, 0.2
    mg = margins.classical_margins(_first_order(a, b, 0.01))
    assert mg["gain_margin_db"][0] is None
    assert mg["gain_margin_db"][1] == pytest.approx(20 * math.log10((1 + a) / b), abs=1e-9)
    assert mg["phase_margin_deg"] is None          # |L| <= b / (1 - a) = 0.4: no gain crossover
    assert mg["cross_check"] is None               # python-control is not asked about sampled loops


def test_sampled_phase_margin_is_the_closed_form_of_a_first_order_loop():
    # b = 1, a = 0.5: |e^(j th) - 0.5| = 1 at cos th = 0.25; the phase there is -atan2(sin th, cos th - 0.5).
    mg = margins.classical_margins(_first_order(0.5, 1.0, 0.01))
    th = math.acos(0.25)
    pm = 180.0 - math.degrees(math.atan2(math.sin(th), math.cos(th) - 0.5))
    assert mg["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    assert mg["gain_margin_db"][1] == pytest.approx(20 * math.log10(1.5), abs=1e-9)


def test_sampled_singular_value_margins_match_a_brute_force_sweep_of_the_unit_circle():
    rng = np.random.default_rng(7)
    A = np.diag([0.9, 0.5, -0.3, 0.2]) + 0.05 * rng.standard_normal((4, 4))
    B, C = rng.standard_normal((4, 2)), 0.5 * rng.standard_normal((2, 4))
    dt = 0.0025
    loop = margins.Loop(A, B, C, dt=dt)
    mg = margins.singular_value_margins(loop)
    w = np.linspace(0.0, math.pi / dt, 200_001)
    z = np.exp(1j * w * dt)
    L = C[None] @ np.linalg.solve(z[:, None, None] * np.eye(4)[None] - A[None], np.broadcast_to(B + 0j, (z.size, 4, 2)))
    alpha = np.min(np.linalg.svd(np.eye(2)[None] + L, compute_uv=False)[:, -1])
    beta = np.min(np.linalg.svd(np.eye(2)[None] + np.linalg.inv(L), compute_uv=False)[:, -1])
    assert mg["alpha"] == pytest.approx(alpha, rel=1e-6)
    assert mg["beta"] == pytest.approx(beta, rel=1e-6)


def test_sampled_margins_tend_to_the_continuous_closed_forms_as_the_sample_time_shrinks():
    # L(s) = 4 / (s + 1)^3: GM = 8 / 4 (phase crossover at sqrt 3), PM at |L| = 1, w = sqrt(4^(2/3) - 1).
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    B = np.array([[0.0], [0.0], [4.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    wc = math.sqrt(4.0 ** (2.0 / 3.0) - 1.0)
    gm, pm = 20 * math.log10(2.0), 180.0 - 3.0 * math.degrees(math.atan(wc))
    cont = margins.classical_margins(margins.Loop(A, B, C))
    assert cont["gain_margin_db"][1] == pytest.approx(gm, abs=1e-6)
    assert cont["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    for dt, tol_deg in ((1e-2, 0.5), (1e-3, 0.05)):
        Ad = sla.expm(A * dt)
        Bd = np.linalg.solve(A, (Ad - np.eye(3)) @ B)
        samp = margins.classical_margins(margins.Loop(Ad, Bd, C, dt=dt))
        # The zero-order hold lags by w dt / 2: at the crossover that is the whole difference.
        assert samp["phase_margin_deg"] == pytest.approx(pm - math.degrees(wc * dt / 2), abs=tol_deg / 10)
        assert abs(samp["gain_margin_db"][1] - gm) < tol_deg
        sv_c = margins.singular_value_margins(margins.Loop(A, B, C))
        sv_d = margins.singular_value_margins(margins.Loop(Ad, Bd, C, dt=dt))
        assert sv_d["alpha"] == pytest.approx(sv_c["alpha"], abs=tol_deg / 10)
