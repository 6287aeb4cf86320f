"""Margins checked against independent truth and pinned to the figures the README prints.

The loops are built here from the design object with python-control alone (not with generator.margins):
the LQR loop L = -Kx^T (sI - A)^-1 B and the CRM-as-observer compensator loop L = -K(s) P(s), both broken at
the plant input. Loop-at-a-time margins: channel i with the other channels closed, python-control's
stability_margins; singular-value margins: alpha = min sigma(I + L), beta = min sigma(I + L^-1) on a dense
grid. Pinned figures are the README's (one decimal): |value - figure| <= 0.05.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from codegen_harness import linearized_design
from generator.codegen.generate import generate

PIN = 0.05        # the README prints one decimal


def _sf_loop(ax):
    import control

    A, B, Kx = (np.array(ax[k], dtype=float) for k in ("A", "B", "Kx"))
    return control.ss(A, B, -Kx.T, np.zeros((B.shape[1], B.shape[1])))


def _of_loop(ax):
    import control

    A, B, C, Kx, L = (np.array(ax[k], dtype=float) for k in ("A", "B", "C", "Kx", "L"))
    m, p = B.shape[1], C.shape[0]
    plant = control.ss(A, B, C, np.zeros((p, m)))
    comp = control.ss(A + B @ Kx.T + L @ C, -L, Kx.T, np.zeros((m, p)))    # u = K(s) y
    return -control.series(plant, comp)                                     # L = -K P


def _loop_at_a_time(Lsys, i):
    """Channel i of L with the other channels closed by unit negative feedback: [(I + L S_o)^-1 L]_ii."""
    import control

    m = Lsys.ninputs
    S_o = np.eye(m)
    S_o[i, i] = 0.0
    closed = control.feedback(Lsys, control.ss([], [], [], S_o), sign=-1)
    return control.ss(closed.A, closed.B[:, [i]], closed.C[[i], :], closed.D[[i]][:, [i]])


def _classical(Lsys):
    """Worst loop-at-a-time margins over channels: ([lo dB or None, hi dB or None], pm deg)."""
    import control

    lo, hi, pm = -math.inf, math.inf, math.inf
    for i in range(Lsys.ninputs):
        gm, ph, *_ = control.stability_margins(_loop_at_a_time(Lsys, i), returnall=True)
        gm = [g for g in np.atleast_1d(gm) if np.isfinite(g) and 1e-8 < g < 1e8]
        lo = max([lo] + [20 * math.log10(g) for g in gm if g < 1.0])
        hi = min([hi] + [20 * math.log10(g) for g in gm if g > 1.0])
        ph = [abs(p) for p in np.atleast_1d(ph) if np.isfinite(p)]
        pm = min([pm] + ph)
    fin = lambda x: None if not math.isfinite(x) else x
    return [fin(lo), fin(hi)], fin(pm)


def _alpha_beta(Lsys):
    import control

    w = np.logspace(-4, 6, 40000)
    m = Lsys.ninputs
    Lw = np.moveaxis(np.atleast_3d(control.frequency_response(Lsys, w).complex).reshape(m, m, -1), -1, 0)
    I = np.eye(m)[None]
    alpha = np.linalg.svd(I + Lw, compute_uv=False)[:, -1].min()
    beta = np.linalg.svd(I + np.linalg.inv(Lw), compute_uv=False)[:, -1].min()
    return min(1.0, float(alpha)), float(beta)


def _axis(ghv_design, which):
    if which == "appendix-lon":
        return ghv_design["axes"]["longitudinal"]
    if which == "appendix-lat":
        return ghv_design["axes"]["lateral"]
    return linearized_design()["axes"]["lateral"]


@pytest.mark.parametrize("which", ["appendix-lon", "appendix-lat", "linearized-lat"])
def test_loop_at_a_time_margins_agree_with_python_control_built_independently(ghv_design, which):
    ax = _axis(ghv_design, which)
    for key, Lsys in (("classical", _sf_loop(ax)), ("classical_output_feedback", _of_loop(ax))):
        (lo, hi), pm = _classical(Lsys)
        mine = ax["margins"][key]
        for a, b in zip(mine["gain_margin_db"], (lo, hi)):
            assert (a is None) == (b is None), (key, mine["gain_margin_db"], (lo, hi))
            if a is not None:
                assert a == pytest.approx(b, abs=1e-3), key
        assert mine["phase_margin_deg"] == pytest.approx(pm, abs=1e-3), key


@pytest.mark.parametrize("which", ["appendix-lon", "linearized-lat"])
def test_singular_value_alpha_and_beta_agree_with_python_control(ghv_design, which):
    ax = _axis(ghv_design, which)
    for key, Lsys in (("state_feedback", _sf_loop(ax)), ("output_feedback", _of_loop(ax))):
        alpha, beta = _alpha_beta(Lsys)
        # a grid minimum is above the true one: the design's refined value is at most 2e-3 below it
        assert ax["margins"][key]["alpha"] == pytest.approx(alpha, rel=2e-3, abs=1e-6), key
        assert ax["margins"][key]["beta"] == pytest.approx(beta, rel=2e-3, abs=1e-6), key
        assert ax["margins"][key]["beta"] <= beta * (1 + 1e-9), key


# README, "Measured on the GHV": (axis, loop) -> ([lo, hi] dB (None: inf), phase deg)
README_MARGINS = {
    ("appendix-lon", "state_feedback"): ([-14.4, None], 60.0),
    ("appendix-lon", "output_feedback"): ([-14.2, 33.2], 58.6),
    ("appendix-lon", "classical"): ([-32.4, None], 68.9),
    ("appendix-lat", "state_feedback"): ([-6.5, None], 60.0),
    ("appendix-lat", "output_feedback"): ([-13.8, 49.1], 59.8),   # cond P = 1.7e12: moves with the LMI margin
    ("linearized-lat", "output_feedback"): ([-6.5, 31.1], 58.2),
}


@pytest.mark.parametrize("which,loop", sorted(README_MARGINS))
def test_design_margins_are_the_readme_figures(ghv_design, which, loop):
    (lo, hi), pm = README_MARGINS[(which, loop)]
    mg = _axis(ghv_design, which)["margins"][loop]
    got_lo, got_hi = mg["gain_margin_db"]
    assert got_lo == pytest.approx(lo, abs=PIN)
    assert (got_hi is None) if hi is None else got_hi == pytest.approx(hi, abs=PIN)
    assert mg["phase_margin_deg"] == pytest.approx(pm, abs=PIN)


# README, "Flight code": singular-value margins, continuous -> at 400 Hz, of the design the SIL flies
README_DISCRETE = {
    "longitudinal": (([-14.2, 33.2], 58.6), ([-14.1, 29.5], 57.8)),
    "lateral": (([-6.5, 31.1], 58.2), ([-6.5, 19.4], 53.0)),
}


@pytest.mark.parametrize("axis", sorted(README_DISCRETE))
def test_discrete_margins_are_the_readme_figures(axis):
    gen = generate(linearized_design(), numeric="float32", axes=[axis])
    mg = gen.axes[0].loop.margins
    for kind, ((lo, hi), pm) in zip(("continuous", "discrete"), README_DISCRETE[axis]):
        sv = mg[kind]["singular_value"]
        assert sv["gain_margin_db"][0] == pytest.approx(lo, abs=PIN), kind
        assert sv["gain_margin_db"][1] == pytest.approx(hi, abs=PIN), kind
        assert sv["phase_margin_deg"] == pytest.approx(pm, abs=PIN), kind
