"""Stability margins at the plant input.

Two kinds, both reported (docs/paper.md, "Which margins the paper's figures are"):

* singular-value margins (the paper's): alpha = min_w sigma_min(I + L(jw)) and beta = min_w sigma_min(I + L^-1(jw)),
  GM = [min(1/(1+alpha), 1-beta), max(1/|1-alpha|, 1+beta)], PM = max(2 asin(alpha/2), 2 asin(beta/2));
  computed as alpha = 1 / max_w sigma_max(S), beta = 1 / max_w sigma_max(T), with S = (I+L)^-1, T = L S, so L is
  never inverted;
* classical loop-at-a-time margins: each input loop broken with the others closed, gain margin interval from the
  phase crossovers and phase margin from the gain crossovers; cross-checked against python-control.

Loops use the negative-feedback convention: the closed loop is u = -L(s) u + (reference terms). A loop with a
sample time ``dt`` is a sampled loop, L(z) evaluated on the unit circle z = exp(j w dt) up to the Nyquist frequency
pi / dt; every function here serves continuous and sampled loops alike.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

W_MIN, W_MAX, N_GRID = 1e-4, 1e7, 2400   # rad/s
GM_INF = 1e8   # a gain margin beyond +-160 dB comes from |L| ~ 1e-8 (or 1e8) at the end of a grid or from rounding
               # (python-control reports 1e-16 for a loop whose phase only touches -180 deg): reported as infinite


def db(x: float) -> float | None:
    """20 log10(x) in dB; None for an infinite margin."""
    if not np.isfinite(x):
        return None
    return 20.0 * math.log10(x) if x > 0.0 else -math.inf


class Loop:
    """A square loop transfer L = C_L (sI - A_L)^-1 B_L (strictly proper), continuous (dt None) or sampled with
    sample time dt in s (L(z), z = exp(j w dt))."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, dt: float | None = None):
        self.A, self.B, self.C = A, B, C
        self.m = B.shape[1]
        self.dt = dt

    def freq(self, w: np.ndarray | float) -> np.ndarray:
        """L at the frequencies w (rad/s): array (len(w), m, m)."""
        w = np.atleast_1d(np.asarray(w, dtype=float))
        s = 1j * w if self.dt is None else np.exp(1j * w * self.dt)
        n = self.A.shape[0]
        M = s[:, None, None] * np.eye(n)[None] - self.A[None]
        X = np.linalg.solve(M, np.broadcast_to(self.B.astype(complex), (w.size,) + self.B.shape))
        return self.C[None] @ X

    def to_control(self):
        import control

        D = np.zeros((self.m, self.m))
        return control.ss(self.A, self.B, self.C, D) if self.dt is None else control.ss(self.A, self.B, self.C, D,
                                                                                       self.dt)


def state_feedback_loop(A: np.ndarray, B: np.ndarray, Kx: np.ndarray) -> Loop:
    """L(s) = -Kx^T (sI - A)^-1 B: the LQR loop broken at the plant input (u = Kx^T x)."""
    return Loop(A, B, -Kx.T)


def output_feedback_loop(A: np.ndarray, B: np.ndarray, C: np.ndarray, Kx: np.ndarray, L: np.ndarray) -> Loop:
    """The CRM-as-observer compensator loop broken at the plant input.

    Plant x' = A x + B u, y = C x; compensator x_m' = (A + B Kx^T + L C) x_m - L y, u = Kx^T x_m.
    """
    n = A.shape[0]
    m = B.shape[1]
    Acrm = A + B @ Kx.T + L @ C
    AL = np.block([[A, np.zeros((n, n))], [-L @ C, Acrm]])
    BL = np.vstack([B, np.zeros((n, m))])
    CL = np.hstack([np.zeros((m, n)), -Kx.T])
    return Loop(AL, BL, CL)


def grid(loop: Loop) -> np.ndarray:
    """W_MIN to W_MAX for a continuous loop; W_MIN to the Nyquist frequency pi / dt for a sampled one."""
    w_max = W_MAX if loop.dt is None else math.pi / loop.dt
    return np.logspace(math.log10(W_MIN), math.log10(w_max), N_GRID)


def sigma_max_S_T(Lw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sigma_max of S = (I + L)^-1 and of T = L S at each frequency of a response L, array (len(w), m, m).

    Their reciprocals are the curves behind the singular-value margins: sigma_min(I + L) = 1 / sigma_max(S) and
    sigma_min(I + L^-1) = 1 / sigma_max(T) (L is never inverted).
    """
    S = np.linalg.inv(np.eye(Lw.shape[1])[None] + Lw)
    smax_S = np.linalg.svd(S, compute_uv=False)[:, 0]
    smax_T = np.linalg.svd(Lw @ S, compute_uv=False)[:, 0]
    return smax_S, smax_T


def _sigma_max_S_T(loop: Loop, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return sigma_max_S_T(loop.freq(w))


def _refine_max(f, w: np.ndarray, vals: np.ndarray) -> tuple[float, float]:
    """Refine a grid maximum of f(w) by a bounded scalar search in log w between the neighbours."""
    k = int(np.argmax(vals))
    lo = math.log10(w[max(k - 1, 0)])
    hi = math.log10(w[min(k + 1, w.size - 1)])
    if hi <= lo:
        return float(vals[k]), float(w[k])
    res = minimize_scalar(lambda lw: -f(10.0 ** lw), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    best = -float(res.fun)
    if best >= vals[k]:
        return best, float(10.0 ** res.x)
    return float(vals[k]), float(w[k])


def singular_value_margins(loop: Loop) -> dict:
    """The paper's singular-value margins (multiloop, simultaneous perturbations at every input).

    Returns
    -------
    dict with gain_margin_db [lo, hi] (None for an infinite bound), phase_margin_deg, alpha, beta and the
    frequencies (rad/s) at which they occur.
    """
    w = grid(loop)
    sS, sT = _sigma_max_S_T(loop, w)
    fS = lambda x: _sigma_max_S_T(loop, np.array([x]))[0][0]
    fT = lambda x: _sigma_max_S_T(loop, np.array([x]))[1][0]
    mS, wS = _refine_max(fS, w, sS)
    mT, wT = _refine_max(fT, w, sT)
    if loop.dt is None:
        # As w -> infinity, S -> I for a strictly proper loop: sigma_max(S) >= 1 in the limit.
        mS = max(mS, 1.0)
    return {**sv_margins_from_peaks(mS, mT), "w_alpha_rad_s": wS, "w_beta_rad_s": wT}


def sv_margins_from_peaks(max_sigma_S: float, max_sigma_T: float) -> dict:
    """The margins of the formula above from the peaks of sigma_max(S) and sigma_max(T) (any loop, continuous
    or sampled): gain_margin_db [lo, hi] (None for an infinite bound), phase_margin_deg, alpha, beta."""
    alpha = 1.0 / max_sigma_S
    beta = 1.0 / max_sigma_T
    lo_a, hi_a = 1.0 / (1.0 + alpha), (math.inf if abs(1.0 - alpha) < 1e-9 else 1.0 / abs(1.0 - alpha))
    lo_b, hi_b = (1.0 - beta) if beta < 1.0 else 0.0, 1.0 + beta
    lo = min(lo_a, lo_b) if lo_b > 0.0 else lo_a
    hi = max(hi_a, hi_b)
    pm = max(2.0 * math.asin(min(alpha, 2.0) / 2.0), 2.0 * math.asin(min(beta, 2.0) / 2.0))
    return {"gain_margin_db": [db(lo), db(hi)], "phase_margin_deg": math.degrees(pm), "alpha": alpha, "beta": beta}


def loop_at_a_time(loop: Loop, i: int) -> Loop:
    """Loop i broken, the others closed: A_i = A_L - B_L S_o C_L (S_o selects the other channels)."""
    S_o = np.eye(loop.m)
    S_o[i, i] = 0.0
    Ai = loop.A - loop.B @ S_o @ loop.C
    return Loop(Ai, loop.B[:, [i]], loop.C[[i], :], loop.dt)


def _siso_margins(loop: Loop) -> dict:
    """Classical SISO margins from the frequency response: GM interval (phase crossovers), PM (gain crossovers).
    Computed from the frequency response, not from python-control's polynomial roots, which are unreliable for
    sampled loops with poles near z = 0."""
    w = grid(loop)
    Lw = loop.freq(w)[:, 0, 0]
    mag = np.abs(Lw)
    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    f_im = lambda x: loop.freq(np.array([x]))[0, 0, 0]
    from scipy.optimize import brentq

    # Phase crossovers: Im L = 0 with Re L < 0 (L real negative: -1/L is the critical gain), including w = 0
    # when L has no pole there (a finite negative DC gain bounds the gain reduction) and, for a sampled loop, the
    # Nyquist frequency, where L is real.
    A0 = loop.A if loop.dt is None else loop.A - np.eye(loop.A.shape[0])      # pole at s = 0 or at z = 1
    if abs(np.linalg.det(A0)) > 0.0 and np.linalg.cond(A0) < 1e12:
        dc = float((-loop.C @ np.linalg.solve(A0, loop.B))[0, 0])
        if dc < 0.0:
            g = 1.0 / abs(dc)
            if 1.0 / GM_INF < g < GM_INF:
                (upper if g > 1.0 else lower).append((g, 0.0))
    if loop.dt is not None and abs(Lw[-1].imag) <= 1e-9 * abs(Lw[-1]) and Lw[-1].real < 0.0:
        g = 1.0 / abs(Lw[-1].real)
        if g < GM_INF:
            (upper if g > 1.0 else lower).append((g, w[-1]))
    im = Lw.imag
    for k in range(w.size - 1):
        if im[k] == 0.0 or im[k] * im[k + 1] < 0.0:
            wc = brentq(lambda lw: f_im(10.0 ** lw).imag, math.log10(w[k]), math.log10(w[k + 1]), xtol=1e-12) \
                if im[k] != 0.0 else math.log10(w[k])
            val = f_im(10.0 ** wc)
            if val.real < 0.0:
                g = 1.0 / abs(val.real)
                if 1.0 / GM_INF < g < GM_INF:
                    (upper if g > 1.0 else lower).append((g, 10.0 ** wc))
    # Gain crossovers: |L| = 1.
    pms = []
    lm = np.log(mag)
    for k in range(w.size - 1):
        if lm[k] * lm[k + 1] < 0.0:
            wc = brentq(lambda lw: math.log(abs(f_im(10.0 ** lw))), math.log10(w[k]), math.log10(w[k + 1]),
                        xtol=1e-12)
            val = f_im(10.0 ** wc)
            pm = math.degrees(math.atan2(val.imag, val.real)) + 180.0
            pm = (pm + 180.0) % 360.0 - 180.0
            pms.append((pm, 10.0 ** wc))
    gm_lo: tuple[float, float | None] = max(lower, default=(0.0, None))
    gm_hi: tuple[float, float | None] = min(upper, default=(math.inf, None))
    pm_w: tuple[float, float | None] = min(pms, key=lambda t: abs(t[0]), default=(math.inf, None))
    return {"gain_margin_db": [db(gm_lo[0]) if gm_lo[0] > 0.0 else None, db(gm_hi[0])],
            "phase_margin_deg": None if not np.isfinite(pm_w[0]) else abs(pm_w[0]),
            "w_phase_crossover_rad_s": [gm_lo[1], gm_hi[1]], "w_gain_crossover_rad_s": pm_w[1]}


def classical_margins(loop: Loop) -> dict:
    """Loop-at-a-time margins per input channel, with python-control's stability_margins as a cross-check.

    Returns
    -------
    dict: per channel index (as str) the SISO margins; ``gain_margin_db`` / ``phase_margin_deg`` at the top
    level are the worst over channels; ``cross_check`` holds python-control's answer and the largest
    disagreement (dB, deg), for a continuous loop only (None for a sampled one: python-control's margins of a
    discrete loop come from polynomial roots, unreliable with poles near z = 0).
    """
    channels = {}
    worst_lo, worst_hi, worst_pm = -math.inf, math.inf, math.inf
    max_dgm, max_dpm = 0.0, 0.0
    for i in range(loop.m):
        li = loop_at_a_time(loop, i)
        mine = _siso_margins(li)
        if loop.dt is None:
            pc = _python_control_margins(li)
            for a, b in zip(mine["gain_margin_db"], pc["gain_margin_db"]):
                if a is not None and b is not None:
                    max_dgm = max(max_dgm, abs(a - b))
                elif (a is None) != (b is None):
                    max_dgm = math.inf
            if mine["phase_margin_deg"] is not None and pc["phase_margin_deg"] is not None:
                max_dpm = max(max_dpm, abs(mine["phase_margin_deg"] - pc["phase_margin_deg"]))
            mine["python_control"] = pc
        channels[str(i)] = mine
        lo, hi = mine["gain_margin_db"]
        worst_lo = max(worst_lo, lo if lo is not None else -math.inf)
        worst_hi = min(worst_hi, hi if hi is not None else math.inf)
        if mine["phase_margin_deg"] is not None:
            worst_pm = min(worst_pm, mine["phase_margin_deg"])
    return {"gain_margin_db": [None if not np.isfinite(worst_lo) else worst_lo,
                               None if not np.isfinite(worst_hi) else worst_hi],
            "phase_margin_deg": None if not np.isfinite(worst_pm) else worst_pm,
            "channels": channels,
            "cross_check": None if loop.dt is not None else {"max_gain_margin_diff_db": max_dgm,
                                                                "max_phase_margin_diff_deg": max_dpm}}


def _python_control_margins(loop: Loop) -> dict:
    """python-control's stability_margins of a SISO loop, in the form of _siso_margins (the cross-check)."""
    import control

    gm_all, pm_all, _, _, _, _ = control.stability_margins(loop.to_control(), returnall=True)
    gm_all = np.atleast_1d(gm_all)
    pm_all = np.atleast_1d(pm_all)
    ups = [g for g in gm_all if np.isfinite(g) and 1.0 < g < GM_INF]
    los = [g for g in gm_all if np.isfinite(g) and 1.0 / GM_INF < g < 1.0]
    return {"gain_margin_db": [db(max(los)) if los else None, db(min(ups)) if ups else None],
            "phase_margin_deg": float(np.min(np.abs(pm_all))) if pm_all.size and np.all(np.isfinite(pm_all)) else None}
