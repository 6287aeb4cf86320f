"""Robustness figures of a design axis: disk margins, margins at the plant output, peaks of S and T, and the
time-delay margin, for the state-feedback (LQR) and the output-feedback (CRM-as-observer) loops, continuous and
sampled.

Every loop is a plant and a controller in the negative-feedback convention of generator.margins:

* broken at the plant input, L_i = -K P (m x m, channels = the surfaces);
* broken at the plant output, L_o = -P K (channels = the plant's measurements: the measured outputs y_p for
  output feedback; the augmented state [x_p; x_e] for state feedback, which measures it).

The state-feedback plant is the augmented plant (A, B) with the state measured and the static gain Kx^T; the
output-feedback plant is (Ap, Bp, Cp) with the compensator from dy to u (CRM, integral state of z = E y_p + Dpz u),
command and adaptation off. Sampled loops are the plant by zero-order hold with the discrete controller
(generator.codegen.discretize), evaluated on the unit circle; the sampled model assumes no computation delay and
no actuator or sensor dynamics.

Figures:

* disk margins with skew 0 (balanced): alpha = 1 / max_w mu(S - I/2), mu over diagonal complex perturbations
  (simultaneous at every channel: multiloop; one channel broken with the others closed: loop at a time, where
  mu is |S - 1/2|). mu is bounded above by the D-scaled sigma_max, min_D sigma_max(D M D^-1), which equals mu
  for up to three channels. The disk {(1 + d/2) / (1 - d/2): |d| < alpha} gives the gain range
  [(1 - alpha/2) / (1 + alpha/2), (1 + alpha/2) / (1 - alpha/2)] and the phase 2 atan(alpha / 2);
* peaks of sigma_max(S) and sigma_max(T), with S = (I + L)^-1, T = L S;
* the time-delay margin: the smallest delay tau of every plant input together that makes the closed loop
  unstable. Continuous: det(I + L_i(jw) e^(-jw tau)) = 0, so an eigenvalue lambda of L_i(jw) on the unit circle
  with arg(lambda) = pi + w tau (mod 2 pi); over every crossing of an eigenvalue of L_i with the unit circle the
  smallest such tau. Sampled: the plant input delayed by tau = d T + theta (0 <= theta < T) in the sampled-data
  loop, exactly (the zero-order-hold input split at theta), the smallest tau whose closed loop has spectral
  radius >= 1; also the largest whole number of samples of delay that keeps it stable. (Beyond 64 samples the
  delay as e^(-jw tau) on the sampled loop's frequency response, exact at whole samples for the z^-d it
  becomes there, stands for it.)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from . import margins
from .margins import Loop

EXACT_MAX_SAMPLES = 64   # sampled delay margins beyond this many samples are the frequency-response estimate
INF = "inf"        # an infinite figure in the JSON (a stable loop whose eigenvalues never cross the unit circle)


# ------------------------------------------------------------------------------------------------------------
# Loops from a plant and a controller

class Plant:
    """x' = A x + B u (or x+ with dt), y = C x."""

    def __init__(self, A, B, C):
        self.A, self.B, self.C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))


class Controller:
    """x_k' = Ak x_k + Bk y, u = Ck x_k + Dk y (a static gain has no states)."""

    def __init__(self, Ak, Bk, Ck, Dk):
        m, p = np.atleast_2d(Dk).shape
        self.D = np.atleast_2d(np.asarray(Dk, dtype=float))
        nk = 0 if Ak is None else np.atleast_2d(Ak).shape[0]
        self.A = np.zeros((nk, nk)) if nk == 0 else np.atleast_2d(np.asarray(Ak, dtype=float))
        self.B = np.zeros((nk, p)) if nk == 0 else np.atleast_2d(np.asarray(Bk, dtype=float))
        self.C = np.zeros((m, nk)) if nk == 0 else np.atleast_2d(np.asarray(Ck, dtype=float))


def loop_input(P: Plant, K: Controller, dt: float | None = None) -> Loop:
    """L_i = -K P: the loop broken at the plant input."""
    n, nk = P.A.shape[0], K.A.shape[0]
    A = np.block([[P.A, np.zeros((n, nk))], [K.B @ P.C, K.A]])
    B = np.vstack([P.B, np.zeros((nk, P.B.shape[1]))])
    C = -np.hstack([K.D @ P.C, K.C])
    return Loop(A, B, C, dt)


def loop_output(P: Plant, K: Controller, dt: float | None = None) -> Loop:
    """L_o = -P K: the loop broken at the plant output (its measurements)."""
    n, nk = P.A.shape[0], K.A.shape[0]
    A = np.block([[P.A, P.B @ K.C], [np.zeros((nk, n)), K.A]])
    B = np.vstack([P.B @ K.D, K.B])
    C = -np.hstack([P.C, np.zeros((P.C.shape[0], nk))])
    return Loop(A, B, C, dt)


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = B.shape
    M = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * T)
    return M[:n, :n], M[:n, n:]


# ------------------------------------------------------------------------------------------------------------
# Disk margins

def mu_upper(M: np.ndarray, iters: int = 30, sweeps: int = 2) -> np.ndarray:
    """min over positive diagonal D of sigma_max(D M D^-1), for a stack of square matrices (N, m, m): the upper
    bound of mu over diagonal complex scalar perturbations (equal to mu for m <= 3). log sigma_max(e^X M e^-X)
    is convex in the diagonal X, so each coordinate is found by a golden-section search (coordinate descent)."""
    M = np.asarray(M, dtype=complex)
    N, m = M.shape[0], M.shape[1]
    if m == 1:
        return np.abs(M[:, 0, 0])
    if m == 2:
        # sigma_max^2 = (F + sqrt(F^2 - 4 |det M|^2)) / 2 grows with F = ||D M D^-1||_F^2, whose minimum over
        # d = D_22 / D_11 is |m11|^2 + |m22|^2 + 2 |m12| |m21|
        a = np.abs(M)
        F = a[:, 0, 0] ** 2 + a[:, 1, 1] ** 2 + 2.0 * a[:, 0, 1] * a[:, 1, 0]
        det2 = np.abs(M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]) ** 2
        return np.sqrt(0.5 * (F + np.sqrt(np.maximum(F * F - 4.0 * det2, 0.0))))
    x = np.zeros((N, m))

    def smax(xs):
        d = np.exp(xs)
        return np.linalg.svd(d[:, :, None] * M / d[:, None, :], compute_uv=False)[:, 0]

    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(sweeps):
        for i in range(1, m):
            a = np.full(N, -15.0)
            b = np.full(N, 15.0)
            for _ in range(iters):
                c, dd = b - g * (b - a), a + g * (b - a)
                xc, xd = x.copy(), x.copy()
                xc[:, i], xd[:, i] = c, dd
                left = smax(xc) < smax(xd)
                b = np.where(left, dd, b)
                a = np.where(left, a, c)
            x[:, i] = 0.5 * (a + b)
    if N <= 4:
        # a few matrices (a peak being refined): polish the scaling jointly from the coordinate-descent point
        from scipy.optimize import minimize

        for k in range(N):
            f = lambda z, k=k: float(np.linalg.svd(np.exp(np.r_[0.0, z])[:, None] * M[k]
                                                   / np.exp(np.r_[0.0, z])[None, :], compute_uv=False)[0])
            res = minimize(f, x[k, 1:], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14,
                                                                          "maxiter": 4000})
            if res.fun < f(x[k, 1:]):
                x[k, 1:] = res.x
    return np.minimum(smax(x), np.linalg.svd(M, compute_uv=False)[:, 0])


def disk_from_alpha(alpha: float) -> dict:
    """The balanced disk's gain range (dB, null for an infinite bound) and phase margin (deg)."""
    gm: list[float | None]
    if alpha >= 2.0:
        gm = [None, None]
    else:
        g = 20.0 * math.log10((1.0 + alpha / 2.0) / (1.0 - alpha / 2.0))
        gm = [-g, g]
    return {"alpha": alpha, "skew": 0, "gm_db": gm, "pm_deg": math.degrees(2.0 * math.atan(alpha / 2.0))}


def dc_gain(loop: Loop) -> np.ndarray | None:
    """L at w = 0 (s = 0 or z = 1), None when the loop has a pole there (or nearly)."""
    A0 = loop.A if loop.dt is None else loop.A - np.eye(loop.A.shape[0])
    if A0.size == 0 or np.linalg.cond(A0) > 1e12:
        return None
    return -loop.C @ np.linalg.solve(A0, loop.B)


def _max_with_dc(loop: Loop, f_grid, f_one, f_mat, candidates: int = 0) -> tuple[float, float]:
    """The maximum over w of a function of L(jw): on the grid, refined, and at w = 0 when L is finite there
    (a maximum approached towards the grid's lower end is the DC value, reported at w = 0)."""
    w = margins.grid(loop)
    vals = f_grid(w)
    if candidates:
        # the grid's values may stand above the function (a bound of mu from a search that stops early): the
        # largest local maxima of the grid are evaluated exactly and the best of them refined
        loc = [k for k in range(w.size)
               if (k == 0 or vals[k] >= vals[k - 1]) and (k == w.size - 1 or vals[k] >= vals[k + 1])]
        loc = sorted(loc, key=lambda k: -vals[k])[:candidates]
        exact = vals.copy()
        for k in loc:
            exact[k] = f_one(w[k])
        keep = np.zeros(w.size, dtype=bool)
        keep[loc] = True
        exact[~keep] = -np.inf
        vals = exact
    peak, wpk = margins._refine_max(f_one, w, vals)
    if int(np.argmax(vals)) == 0:
        # the grid's maximum is at its lower end: when the function keeps (or grows to) that value towards w = 0,
        # its limit, taken at w = W_MIN * 1e-5 (the loop's pole at w = 0 dominates there), is reported at w = 0
        v_lim = f_one(w[0] * 1e-5)
        if v_lim >= peak * (1.0 - 1e-6):
            return max(peak, v_lim), 0.0
    L0 = dc_gain(loop)
    if L0 is not None:
        v0 = float(f_mat(L0[None].astype(complex))[0])
        if v0 >= peak * (1.0 - 1e-9):
            return max(v0, peak), 0.0
    return peak, wpk


def _disk(loop: Loop, mu) -> dict:
    eye = np.eye(loop.m)[None]
    f_mat = lambda Lw: mu(np.linalg.inv(eye + Lw) - 0.5 * eye)
    peak, wpk = _max_with_dc(loop, lambda w: f_mat(loop.freq(w)), lambda x: float(f_mat(loop.freq(np.array([x])))[0]),
                             f_mat, candidates=12 if loop.m > 2 else 0)
    omega: float | str = wpk
    if loop.dt is None and peak < 0.5:
        # As w -> infinity S - I/2 -> I/2 for a strictly proper loop: mu -> 1/2, attained at infinity.
        peak, omega = 0.5, INF
    return {**disk_from_alpha(1.0 / peak), "omega_rad_s": omega}


def mu_for_peak(M: np.ndarray) -> np.ndarray:
    """Values whose maximum over the stack is that of mu_upper: mu_upper where it can reach the maximum, and
    the spectral radius (a lower bound of mu) where even sigma_max (an upper bound) stays below the largest
    spectral radius of the stack."""
    if M.shape[1] <= 2 or M.shape[0] == 1:
        return mu_upper(M)
    sv = np.linalg.svd(M, compute_uv=False)[:, 0]
    lb = np.max(np.abs(np.linalg.eigvals(M)), axis=1)
    need = sv >= lb.max()
    out = lb.copy()
    out[need] = mu_upper(M[need])
    return out


def disk_multiloop(loop: Loop) -> dict:
    """Balanced disk margin for simultaneous perturbations at every channel."""
    return _disk(loop, mu_for_peak)


def disk_loop_at_a_time(loop: Loop, names: list[str]) -> list[dict]:
    """Balanced disk margin of each channel broken, the others closed."""
    out = []
    for i, name in enumerate(names):
        li = margins.loop_at_a_time(loop, i)
        out.append({"channel": name, **_disk(li, lambda M: np.abs(M[:, 0, 0]))})
    return out


# ------------------------------------------------------------------------------------------------------------
# Peaks of S and T

def peaks(loop: Loop) -> tuple[dict, dict]:
    """max_w sigma_max(S) and max_w sigma_max(T), with their frequencies."""
    out = []
    for k in range(2):
        def f_mat(Lw, k=k):
            return margins.sigma_max_S_T(Lw)[k]

        v, wv = _max_with_dc(loop, lambda w, f=f_mat: f(loop.freq(w)),
                             lambda x, f=f_mat: float(f(loop.freq(np.array([x])))[0]), f_mat)
        omega: float | str = wv
        if k == 0 and loop.dt is None and v < 1.0:      # S -> I at infinite frequency
            v, omega = 1.0, INF
        out.append({"value": v, "db": 20.0 * math.log10(v), "omega_rad_s": omega})
    return out[0], out[1]


# ------------------------------------------------------------------------------------------------------------
# Time-delay margin

def _eig_crossings(loop: Loop) -> list[tuple[float, complex]]:
    """Frequencies where an eigenvalue of L crosses the unit circle, with that eigenvalue: sign changes of
    prod_i (|lambda_i|^2 - 1), a continuous function of w, refined by Brent's method."""
    w = margins.grid(loop)

    def g(ws):
        lam = np.linalg.eigvals(loop.freq(ws))
        return np.prod(np.abs(lam) ** 2 - 1.0, axis=1), lam

    gv, _ = g(w)
    out = []
    for k in range(w.size - 1):
        if gv[k] == 0.0 or gv[k] * gv[k + 1] < 0.0:
            if gv[k] == 0.0:
                lw = math.log10(w[k])
            else:
                lw = brentq(lambda x: g(np.array([10.0 ** x]))[0][0], math.log10(w[k]), math.log10(w[k + 1]),
                            xtol=1e-13)
            wc = 10.0 ** lw
            lam = g(np.array([wc]))[1][0]
            out.append((wc, complex(lam[int(np.argmin(np.abs(np.abs(lam) - 1.0)))])))
    return out


def delay_from_crossings(crossings: list[tuple[float, complex]]) -> tuple[float, float | None]:
    """Smallest tau > 0 with arg(lambda) = pi + w tau (mod 2 pi) over the crossings: (tau, w)."""
    best, wbest = math.inf, None
    for wc, lam in crossings:
        tau = ((math.atan2(lam.imag, lam.real) - math.pi) % (2.0 * math.pi)) / wc
        if tau < best:
            best, wbest = tau, wc
    return best, wbest


def delay_margin_continuous(loop: Loop, names: list[str]) -> dict:
    """The continuous loop's delay margin at all inputs together, and per channel (that channel delayed, the
    others not)."""
    tau, wc = delay_from_crossings(_eig_crossings(loop))
    chans = []
    for i, name in enumerate(names):
        ti, wi = (tau, wc) if len(names) == 1 else \
            delay_from_crossings(_eig_crossings(margins.loop_at_a_time(loop, i)))
        chans.append({"channel": name, "value": ti if math.isfinite(ti) else INF,
                      "omega_rad_s": wi})
    return {"value": tau if math.isfinite(tau) else INF, "omega_rad_s": wc, "channel": "all", "channels": chans}


def _split_hold(Ap: np.ndarray, Bp: np.ndarray, T: float, theta: float, cache: dict | None):
    """(Phi, Gamma, G0, G1): the ZOH over T, the input held over the period's last T - theta (G0) and over its
    first theta, propagated to the period's end (G1)."""
    key = round(theta / T, 15)
    if cache is not None and key in cache:
        return cache[key]
    if cache is not None and "full" in cache:
        Phi, G_full = cache["full"]
    else:
        Phi, G_full = zoh(Ap, Bp, T)
        if cache is not None:
            cache["full"] = (Phi, G_full)
    Phi_a, G0 = zoh(Ap, Bp, T - theta)
    G1 = Phi_a @ zoh(Ap, Bp, theta)[1] if theta > 0.0 else np.zeros_like(Bp)
    out = (Phi, G_full, G0, G1)
    if cache is not None:
        cache[key] = out
    return out


def sampled_delay_closed_loop(Ap: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, K: Controller, T: float,
                              tau: float, channels: list[int] | None = None, cache: dict | None = None) -> np.ndarray:
    """State matrix of the sampled-data loop with the plant inputs ``channels`` (all by default) delayed by tau
    seconds: the continuous plant (Ap, Bp) sees, over [kT, kT + T), u[k-d-1] until kT + theta and u[k-d] after,
    tau = d T + theta; the controller samples y = Cp x_p at kT and computes u[k] at once.

    State [x_p; x_k; u[k-1]; ...; u[k-d-1]].
    """
    n, m = Bp.shape
    nk = K.A.shape[0]
    S = np.zeros(m, dtype=bool)
    S[list(range(m)) if channels is None else channels] = True
    d = int(math.floor(tau / T + 1e-12))
    theta = tau - d * T
    if theta < 1e-12 * T:
        theta = 0.0
    Phi, G_full, G0, G1 = _split_hold(Ap, Bp, T, theta, cache)
    nb = d + 1                                      # u[k-1] .. u[k-d-1]
    N = n + nk + nb * m
    M = np.zeros((N, N))
    # u[k] = Ck x_k + Dk Cp x_p as a row block over the state
    U = np.zeros((m, N))
    U[:, :n] = K.D @ Cp
    U[:, n:n + nk] = K.C

    def buf(j):          # columns of u[k-j], j = 1 .. nb
        s = n + nk + (j - 1) * m
        return slice(s, s + m)

    # plant: undelayed channels see u[k] over the whole period
    M[:n, :n] = Phi
    M[:n] += G_full[:, ~S] @ U[~S]
    # delayed channels: u[k-d] after theta, u[k-d-1] before
    Gd0, Gd1 = G0[:, S], G1[:, S]
    if d == 0:
        M[:n] += Gd0 @ U[S]
    else:
        blk = np.zeros((n, m))
        blk[:, S] = Gd0
        M[:n, buf(d)] += blk
    blk = np.zeros((n, m))
    blk[:, S] = Gd1
    M[:n, buf(d + 1)] += blk
    # controller
    M[n:n + nk, :n] = K.B @ Cp
    M[n:n + nk, n:n + nk] = K.A
    # shift register: u[k] -> first slot, u[k-j] -> slot j+1
    M[buf(1)] = U
    for j in range(2, nb + 1):
        M[buf(j), buf(j - 1)] = np.eye(m)
    return M


def _rho(M: np.ndarray) -> tuple[float, complex]:
    ev = np.linalg.eigvals(M)
    k = int(np.argmax(np.abs(ev)))
    return float(abs(ev[k])), complex(ev[k])


def delay_margin_sampled(Ap: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, K: Controller, T: float,
                         loop: Loop, channels: list[int] | None = None) -> dict:
    """The sampled loop's delay margin (s) by the exact delayed sampled-data loop, the largest whole number of
    samples of delay it stays stable with, and the frequency of the critical pole (|arg z| / T).

    The closed loop's spectrum (but for eigenvalues at 0) moves continuously with tau, across whole samples
    too, so the loop first goes unstable where its spectral radius first reaches 1. The search runs in steps of
    T / 2 up to twice the estimate from the sampled loop's frequency response
    (eigenvalues of L(e^(jwT)) on the unit circle with the delay as e^(-jw tau)) plus four samples, then bisects
    the first step that is unstable (``method`` "exact"). No crossing of the unit circle by an eigenvalue of L:
    infinite. An estimate beyond EXACT_MAX_SAMPLES samples (160 ms at 400 Hz) is reported as it is (``method``
    "frequency response"): the exact loop would need that many delayed inputs as states."""
    sub = loop if channels is None else margins.loop_at_a_time(loop, channels[0])
    est, w_est = delay_from_crossings(_eig_crossings(sub))
    if not math.isfinite(est):
        return {"value": INF, "samples": INF, "omega_rad_s": None, "method": "frequency response"}
    if est > EXACT_MAX_SAMPLES * T:
        # the exact loop would carry est / T delayed inputs as states: the estimate is given, said as such
        return {"value": est, "samples": int(math.ceil(est / T - 1e-9)) - 1, "omega_rad_s": w_est,
                "method": "frequency response"}
    cache: dict = {}
    rho = lambda tau: _rho(sampled_delay_closed_loop(Ap, Bp, Cp, K, T, tau, channels, cache))
    r0, _ = rho(0.0)
    if r0 >= 1.0:
        return {"value": None, "samples": None, "omega_rad_s": None,
                "reason": f"the sampled loop without delay is unstable (spectral radius {r0:.4g})"}
    hi_t = 2.0 * est + 4.0 * T
    step = T / 2.0
    t_prev, t = 0.0, step
    found = None
    while t <= hi_t + 1e-15:
        if rho(t)[0] >= 1.0:
            found = t
            break
        t_prev, t = t, t + step
    if found is None:
        return {"value": None, "samples": None, "omega_rad_s": None,
                "reason": f"no instability found up to {hi_t:.4g} s although the loop's eigenvalues cross the "
                          f"unit circle (frequency-response estimate {est:.4g} s)"}
    lo, hi = t_prev, found
    rho_b = lambda tau: _rho(sampled_delay_closed_loop(Ap, Bp, Cp, K, T, tau, channels, cache))
    # rho is continuous in tau: Brent's method on rho - 1 over the bracketing step
    hi = brentq(lambda tau: rho_b(tau)[0] - 1.0, lo, hi, xtol=1e-7 * T, rtol=1e-12) if rho_b(lo)[0] < 1.0 else lo
    _, zc = rho_b(hi)
    # every delay below hi is stable: the whole samples strictly below it
    samples = int(math.ceil(hi / T - 1e-9)) - 1
    return {"value": hi, "samples": samples, "omega_rad_s": abs(math.atan2(zc.imag, zc.real)) / T,
            "method": "exact"}


# ------------------------------------------------------------------------------------------------------------
# One loop's figures, one axis' figures

def figures(P: Plant, K: Controller, in_names: list[str], out_names: list[str], T: float | None,
            Pc: Plant | None = None) -> dict:
    """Every figure of one loop (the shape of ``robustness.<loop>.<continuous|sampled>``). ``P`` is the plant
    as the loop sees it (sampled when ``T`` is given, then ``Pc`` is the continuous plant it samples)."""
    li = loop_input(P, K, T)
    lo = loop_output(P, K, T)
    ev = np.linalg.eigvals(li.A - li.B @ li.C)
    rho = float(np.max(np.abs(ev))) if T is not None else float(np.max(ev.real))
    stable = rho < 1.0 if T is not None else rho < 0.0
    if not stable:
        what = "spectral radius" if T is not None else "largest real part"
        return {"stable": False, "reason": f"the closed loop is unstable ({what} {rho:.4g}): no margin exists"}
    pS, pT = peaks(li)
    sv_o = margins.singular_value_margins(lo)
    cl_o = margins.classical_margins(lo)
    for i, name in enumerate(out_names):
        cl_o["channels"][str(i)]["name"] = name
    if T is None:
        dm = delay_margin_continuous(li, in_names)
    else:
        if Pc is None:
            raise ValueError("figures: a sampled loop needs the continuous plant it samples (Pc)")
        dm = delay_margin_sampled(Pc.A, Pc.B, Pc.C, K, T, li)
        chans = []
        for i, name in enumerate(in_names):
            di = dm if len(in_names) == 1 else delay_margin_sampled(Pc.A, Pc.B, Pc.C, K, T, li, [i])
            chans.append({"channel": name, **di})
        dm = {**dm, "channel": "all", "channels": chans}
    return {"stable": True,
            "disk_loop_at_a_time": disk_loop_at_a_time(li, in_names),
            "disk_multiloop": disk_multiloop(li),
            "output": {"classical": _clean(cl_o), "singular_value": _clean(sv_o), "channels": out_names},
            "peak_S": pS, "peak_T": pT,
            "delay_margin_s": dm}


def _clean(x):
    """Infinite floats as null (the margins' convention)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _arr(ax: dict, key: str) -> np.ndarray:
    return np.atleast_2d(np.array(ax[key], dtype=float))


def continuous_output_feedback(ax: dict) -> tuple[Plant, Controller] | str:
    """The output-feedback plant (Ap, Bp, Cp) and compensator from y_p to u (continuous), from the design
    object; a string saying why when z is not a function of the measured outputs."""
    A, B, C, Kx, L, Cpz, Dpz = (_arr(ax, k) for k in ("A", "B", "C", "Kx", "L", "Cpz", "Dpz"))
    n_e = len(ax["signals"]["regulated"])
    ell = len(ax["signals"]["outputs"])
    n = A.shape[0]
    n_p = n - n_e
    Ap, Bp, Cp = A[:n_p, :n_p], B[:n_p], C[:ell, :n_p]
    E = Cpz @ np.linalg.pinv(Cp)
    if np.linalg.norm(E @ Cp - Cpz) > 1e-9 * max(1.0, float(np.linalg.norm(Cpz))):
        return "z is not a function of the measured outputs (Cpz not in the row space of Cp)"
    Lp, Le = L[:, :ell], L[:, ell:]
    Acrm = A + B @ Kx.T + L @ C
    # x_m' = Acrm x_m - Lp y_p - Le x_e;  x_e' = -(E y_p + Dpz u), u = Kx^T x_m
    Ak = np.block([[Acrm, -Le], [-Dpz @ Kx.T, np.zeros((n_e, n_e))]])
    Bk = np.vstack([-Lp, -E])
    Ck = np.hstack([Kx.T, np.zeros((Kx.shape[1], n_e))])
    return Plant(Ap, Bp, Cp), Controller(Ak, Bk, Ck, np.zeros((Kx.shape[1], ell)))


def axis_robustness(ax: dict, rate_hz: float, d=None) -> dict:
    """``robustness`` of one axis of the design object: state and output feedback, continuous and sampled (the
    sampled output-feedback loop is the flight code's, from the discrete axis ``d`` of
    generator.codegen.discretize; without it that entry is null with a reason)."""
    A, B, Kx = (_arr(ax, k) for k in ("A", "B", "Kx"))
    sig = ax["signals"]
    ins = [s["name"] for s in sig["inputs"]]
    states = [s["name"] for s in sig["states"]] + [f"x_e({s['name']})" for s in sig["regulated"]]
    outs = [s["name"] for s in sig["outputs"]]
    T = 1.0 / float(rate_hz)
    n = A.shape[0]
    sf_plant = Plant(A, B, np.eye(n))
    sf_K = Controller(None, None, None, Kx.T)
    Phi, Gam = zoh(A, B, T)
    out: dict[str, dict] = {"state_feedback": {"continuous": figures(sf_plant, sf_K, ins, states, None),
                              "sampled": figures(Plant(Phi, Gam, np.eye(n)), sf_K, ins, states, T, sf_plant)},
           "output_feedback": {}}
    of = continuous_output_feedback(ax)
    if isinstance(of, str):
        out["output_feedback"] = {"continuous": None, "continuous_reason": of, "sampled": None, "sampled_reason": of}
        return out
    P, K = of
    out["output_feedback"]["continuous"] = figures(P, K, ins, outs, None)
    if d is None:
        out["output_feedback"]["sampled"] = None
        out["output_feedback"]["sampled_reason"] = "no flight code can be made for this axis"
    else:
        from .codegen import discretize

        Kd = Controller(*discretize._controller_ss(d, True))
        Pd = Plant(*zoh(d.Ap, d.Bp, d.T), d.Cp)
        out["output_feedback"]["sampled"] = figures(Pd, Kd, ins, outs, d.T, Plant(d.Ap, d.Bp, d.Cp))
    return out
