"""Checks of a compiled axis that share nothing with the generator's model of it: every expected value is built
here from the design record's synthesised matrices (A, B, C, Bcmd, Cpz, Kx, L, S1, Gamma, sgn Lambda, the
limits) with scipy, never from the IR, the discrete axis or the reference models; the compiled step is read only
through its API (inputs, outputs, status word, state) in the units its manifest declares.

- :func:`frequency`: the step's frequency response, adaptation off and on, against the exact zero-order-hold
  sampling (scipy.signal.cont2discrete) of the continuous compensator of eqs. (3) and (5);
- :func:`update_law`: every step's change of Theta against the closed form of the sampled update law
  (Theta+ = Theta - T Gamma x_m (S1 e_y)^T sgn(Lambda), its dead-zone and projection), and Theta unchanged
  on a step with adaptation off or a refused input;
- :func:`closed_loop`: the compiled step flying the record's plant with lost effectiveness (what
  tests/test_adaptive_law.py asks of the model);
- :func:`contract`: the step's API contract on the record's limits (position and rate limits, trim, the input
  checks and the status bits).

Each returns (passed, detail); the frequency and update-law checks also state the share of their tolerance
that the compiled step used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

# status bits of the runtime's contract, as the compiled header defines them (crm_runtime.h: CRM_STATUS_<name>)
STATUS_BITS = ("POS_LIMITED", "RATE_LIMITED", "INTEGRATOR_HELD", "INPUT_FAULT", "ADAPT_FROZEN", "DEADZONE",
               "PROJECTED")
F32_EPS = 2.0 ** -24              # float32 unit roundoff
# How far the generator's sampled matrices may be from scipy's ZOH of the same record, entry by entry, as a
# fraction of the matrix's largest entry (at least 1): the float32 bound counts it as a coefficient error.
# tests/test_verify_mutation.py and tests/test_codegen_fixed_realization.py hold the generator to it
# (sampling_disagreement) on the flying design, the F-16 and the random tall plants.
SAMPLING_AGREEMENT = 1e-9
# Frequencies of the frequency check: 40 per channel, log-spaced from 0.01 rad/s to 0.9 x Nyquist.
N_FREQ = 40


@dataclass
class Truth:
    """What the design record says one axis' flight code computes (float64, scipy)."""

    T: float
    n: int
    n_e: int
    m: int
    ell: int
    Ad: np.ndarray        # exact ZOH of the compensator, x_c = [x_m; x_e], inputs [z_cmd; dy]
    Bd: np.ndarray
    Bd3: np.ndarray       # the same with the integral error v = z_cmd - E dy as an input: [z_cmd; dy; v]
    E: np.ndarray         # z = E dy
    Kc: np.ndarray        # u = Kc x_c[k+1]
    C: np.ndarray
    S1: np.ndarray
    Kx: np.ndarray
    gamma: np.ndarray
    lam: np.ndarray
    theta_max: float
    deadzone: float
    Ap: np.ndarray
    Bp: np.ndarray
    Cp: np.ndarray
    u_lo: np.ndarray
    u_hi: np.ndarray
    du: np.ndarray
    y_lo: np.ndarray
    y_hi: np.ndarray
    z_lo: np.ndarray
    z_hi: np.ndarray


def truth(rec: dict, axis: str) -> Truth:
    ax = rec["axes"][axis]
    A, B, C, Bcmd, Kx, L, Cpz, Dpz, S1 = (np.array(ax[k], dtype=float) for k in
                                          ("A", "B", "C", "Bcmd", "Kx", "L", "Cpz", "Dpz", "S1"))
    if np.any(Dpz):
        raise ValueError(f"axis {axis}: D_pz != 0 is not modelled by the independent checks")
    sig = ax["signals"]
    n, m = B.shape
    n_e, ell = len(sig["regulated"]), len(sig["outputs"])
    n_p = n - n_e
    Cp = C[:ell, :n_p]
    E = Cpz @ np.linalg.pinv(Cp)
    # x_m' = (A + B Kx^T + L C) x_m - L_e x_e + Bcmd z_cmd - L_p dy;  x_e' = z_cmd - E dy
    Ak = np.block([[A + B @ Kx.T + L @ C, -L[:, ell:]], [np.zeros((n_e, n + n_e))]])
    Bk = np.block([[Bcmd, -L[:, :ell]], [np.eye(n_e), -E]])
    T = 1.0 / float(rec["rate_hz"])
    Ad, Bd, *_ = scipy.signal.cont2discrete((Ak, Bk, np.eye(n + n_e), np.zeros((n + n_e, n_e + ell))), T, "zoh")
    # the step's own form: x_e' = v, v = z_cmd - E dy computed first
    Bk3 = np.block([[Bcmd, -L[:, :ell], np.zeros((n, n_e))], [np.zeros((n_e, n_e + ell)), np.eye(n_e)]])
    _, Bd3, *_ = scipy.signal.cont2discrete((Ak, Bk3, np.eye(n + n_e), np.zeros((n + n_e, 2 * n_e + ell))), T, "zoh")
    adp = ax["adaptive"]
    arr = lambda key, lst: np.array([s[key] for s in lst], dtype=float)
    return Truth(T=T, n=n, n_e=n_e, m=m, ell=ell, Ad=Ad, Bd=Bd, Bd3=Bd3, E=E, Kc=np.hstack([Kx.T, np.zeros((m, n_e))]), C=C,
                 S1=S1, Kx=Kx, gamma=np.array(adp["gamma"], dtype=float),
                 lam=np.array(adp["lambda_sign"], dtype=float).reshape(-1), theta_max=float(adp["theta_max"]),
                 deadzone=float(adp["deadzone"]), Ap=A[:n_p, :n_p], Bp=B[:n_p, :], Cp=Cp,
                 u_lo=arr("min", sig["inputs"]), u_hi=arr("max", sig["inputs"]),
                 du=arr("rate_max", sig["inputs"]) * T, y_lo=arr("min", sig["outputs"]),
                 y_hi=arr("max", sig["outputs"]), z_lo=arr("cmd_min", sig["regulated"]),
                 z_hi=arr("cmd_max", sig["regulated"]))


def sampling_disagreement(tr: Truth, discrete: dict) -> float:
    """The largest entry of |[Ad Bd3] - [Ad Bd]| between scipy's sampling here and a record's
    (``flight_code.discrete``, the generator's), over the largest entry (at least 1): what
    SAMPLING_AGREEMENT bounds. For the tests: the checks never read the record's discrete matrices."""
    M = np.hstack([np.array(discrete["Ad"], dtype=float), np.array(discrete["Bd"], dtype=float)])
    return float(np.max(np.abs(np.hstack([tr.Ad, tr.Bd3]) - M))) / max(1.0, float(np.max(np.abs(M))))


class Io:
    """The compiled step in design units, converted as its manifest declares (fixed: raw = round(x 2^frac))."""

    def __init__(self, c, manifest_axis: dict, numeric: str):
        """``manifest_axis``: the axis' entry of the generated manifest.json (a dict)."""
        self.c = c
        self.fixed = numeric == "fixed"
        self.bit = {b: int(c.const[f"CRM_STATUS_{b}"]) for b in STATUS_BITS}
        n = c.ir["dims"]["NX"]
        nc = c.ir["dims"]["NC"]
        # the state's coordinates: x_m = T z (the manifest's realization, n x N: N > n where a pole pair is
        # lifted onto more directions; T = I in the design coordinates)
        real = manifest_axis.get("realization") or {}
        T = np.array(real["T"], dtype=float).reshape(n, -1) if real.get("coordinates") == "modal" else np.eye(n)
        n_e = nc - T.shape[1]
        self.Tc = np.zeros((n + n_e, nc))
        self.Tc[:n, :T.shape[1]] = T
        self.Tc[n:, T.shape[1]:] = np.eye(n_e)
        if self.fixed:
            f = manifest_axis["formats"]
            self.fy = [e["frac_bits"] for e in f["y"]]
            self.fz = [e["frac_bits"] for e in f["zc"]]
            self.fu = [e["frac_bits"] for e in f["u"]]
            self.fxc = [e["frac_bits"] for e in f["xc"]]
            self.fth = f["theta"][0]["frac_bits"]
            # the proven error of x_m in the design coordinates ("xo" where the state is modal)
            self.xm_err = np.array([e["quantisation_error"] for e in f.get("xo", f["xm"])])

    def _raw(self, v: float, frac: int, bad: int) -> int:
        if not math.isfinite(v):
            return bad
        return int(max(-2 ** 31 + 1, min(2 ** 31 - 1, round(v * 2.0 ** frac))))

    def step(self, y, z, adapt) -> tuple[np.ndarray, int]:
        if self.fixed:
            yr = [self._raw(v, f, 2 ** 31 - 1) for v, f in zip(y, self.fy)]
            zr = [self._raw(v, f, -(2 ** 31 - 1)) for v, f in zip(z, self.fz)]
            u, s = self.c.step(yr, zr, adapt)
            return np.array([float(x) * 2.0 ** -f for x, f in zip(u, self.fu)]), s
        return self.c.step(y, z, adapt)

    def set_trim(self, y, u) -> int:
        if self.fixed:
            return self.c.set_trim([self._raw(v, f, 2 ** 31 - 1) for v, f in zip(y, self.fy)],
                                   [self._raw(v, f, 2 ** 31 - 1) for v, f in zip(u, self.fu)])
        return self.c.set_trim(y, u)

    def theta(self) -> np.ndarray:
        t = self.c.theta().astype(float)
        return t * 2.0 ** -self.fth if self.fixed else t

    def xc(self) -> np.ndarray:
        """The controller state [x_m; x_e] in the design coordinates."""
        x = self.c.xc().astype(float)
        x = x * np.array([2.0 ** -f for f in self.fxc]) if self.fixed else x
        return self.Tc @ x

    def lsb(self, what: str) -> np.ndarray | float:
        if not self.fixed:
            return 0.0
        return {"u": np.array([2.0 ** -f for f in self.fu]), "theta": 2.0 ** -self.fth}[what]


# ---- (a) frequency response ------------------------------------------------------------------------------

def _impulses(io: Io, tr: Truth, N: int, adapt: bool):
    """Per input channel ([z_cmd; dy]): (amplitude, impulse response of the compiled step, N x m) at the largest
    amplitude (halved from 0.05 of the command / 0.2 of the measurement, in design units) that no limiter acts on."""
    out = []
    for ch in range(tr.n_e + tr.ell):
        a = 0.05 if ch < tr.n_e else 0.2
        for _ in range(24):
            io.c.init()
            h = np.zeros((N, tr.m))
            if io.fixed:      # the amplitude the raw input represents
                f = io.fz[ch] if ch < tr.n_e else io.fy[ch - tr.n_e]
                a_eff = round(a * 2.0 ** f) * 2.0 ** -f
            else:
                a_eff = float(np.float32(a))
            linear = True
            for k in range(N):
                z = [a_eff if (k == 0 and ch == j) else 0.0 for j in range(tr.n_e)]
                y = [a_eff if (k == 0 and ch == tr.n_e + i) else 0.0 for i in range(tr.ell)]
                u, status = io.step(y, z, adapt)
                if status & (io.bit["POS_LIMITED"] | io.bit["RATE_LIMITED"] | io.bit["INTEGRATOR_HELD"] | io.bit["INPUT_FAULT"]):
                    linear = False
                    break
                h[k] = u / a_eff
            if linear:
                break
            a /= 2.0
        else:
            raise AssertionError(f"channel {ch}: the step limits even a tiny impulse")
        out.append((a_eff, h))
    return out


def gamma(k: int, u: float = F32_EPS) -> float:
    """gamma_k = k u / (1 - k u): the relative error bound of a k-term sum of products in the standard model."""
    return k * u / (1.0 - k * u)


def f32_window_bound(tr: Truth, decay: np.ndarray, adapt: bool) -> np.ndarray:
    """A bound, per input channel ch ([z_cmd; dy]) and output j (array channels x m), on
    sum_k decay_k |u_j[k] - u_j exact[k]| for a unit impulse on ch of the float32 step as generated
    (templates/controller_float32.c.j2, c_runtime/crm_runtime_float32.c), decay_k = e^(-sigma T k).

    Model: fl(a op b) = (a op b)(1 + d), |d| <= u = 2^-24, and a sum of t products, in any order and with or
    without fused multiply-adds, |fl(sum c_i w_i) - sum c_i w_i| <= gamma_t sum |c_i| |w_i|,
    gamma_t = t u / (1 - t u). The step computes

    - z = E dy (ell products), then v = z_cmd - z: |v^ - v| <= gamma_(ell+1) (|z_cmd| + |E| |dy|);
    - each state row x_c+[i] = sum_j M_ij w_j, w = [x_c; z_cmd; dy; v], M = [Ad Bz By Bv] (:attr:`Truth.Bd3`),
      t = n_c + 2 n_e + ell terms (the zero coefficients the C leaves out only lower it), its coefficients the
      float32 roundings (u |M_ij|) of the generator's sampling, which is within SAMPLING_AGREEMENT max(1, max |M|)
      of scipy's (that also covers subnormal coefficients, below 2^-126): the row's error is at most
      r_i = (u + (1 + u) gamma_t) (|M| |w|)_i + SAMPLING_AGREEMENT max(1, max |M|) sum |w| + (|Bv| |v^ - v|)_i;
    - the command u = Kx^T x_c+ (n products; with adaptation 2n: the Theta terms are added one at a time) with
      Kx rounded to float32: (u + (1 + u) gamma_n) |Kc| |x_c+|; then u_trim + u and the limiter, exact at trim 0
      on a response no limiter acts on.

    The state's error obeys E[k+1] = Ad E[k] + r[k], so the command's error at sample k is at most
    sum_(i<=k) |Kc Ad^i| r[k-i] plus its own rounding. |w| is the exact model's impulse response (first order in
    u: the rounding of the rounding error, O(u^2), is left out, and so is float32 underflow, below 2^-149 per
    operation). Windowed, with decay_(i+l) = decay_i decay_l and the sum over i + l < N widened to i, l < N (an
    upper bound): (sum_i decay_i |Kc Ad^i|) (sum_l decay_l r[l]) + sum_k decay_k (the command's rounding at k).
    Theta's own contribution with adaptation on is second order in the impulse (see :func:`frequency`) and not
    in it."""
    u = F32_EPS
    nc, n_e, ell, n = tr.n + tr.n_e, tr.n_e, tr.ell, tr.n
    nch = n_e + ell
    aM = np.abs(np.hstack([tr.Ad, tr.Bd3]))
    g_row = u + (1 + u) * gamma(nc + 2 * n_e + ell)
    g_out = u + (1 + u) * gamma(2 * n if adapt else n)
    coef = SAMPLING_AGREEMENT * max(1.0, float(np.max(aM)))
    # the inputs of sample 0, one column per channel: [z_cmd; dy; v] for a unit impulse
    sel_z, sel_e = np.hstack([np.eye(n_e), np.zeros((n_e, ell))]), np.hstack([np.zeros((n_e, n_e)), tr.E])
    W0 = np.vstack([np.eye(nch), sel_z - sel_e])
    dv = gamma(ell + 1) * (np.abs(sel_z) + np.abs(sel_e))
    aBv = np.abs(tr.Bd3[:, n_e + ell:])
    aKc = np.abs(tr.Kc)
    X = tr.Bd3 @ W0                               # the state after sample 0, per channel
    # sample 0 (x_c = 0): the inputs' terms and v's rounding; then only the state's terms
    Rw = decay[0] * (g_row * (aM[:, nc:] @ np.abs(W0)) + coef * np.abs(W0).sum(axis=0) + aBv @ dv)
    Ow = decay[0] * g_out * (aKc @ np.abs(X))
    Pw = decay[0] * aKc
    P = tr.Kc.copy()
    aAd = aM[:, :nc]
    for k in range(1, len(decay)):
        aX = np.abs(X)
        Rw += decay[k] * (g_row * (aAd @ aX) + coef * aX.sum(axis=0))
        X = tr.Ad @ X
        Ow += decay[k] * g_out * (aKc @ np.abs(X))
        P = P @ tr.Ad
        Pw += decay[k] * np.abs(P)
    return (Pw @ Rw + Ow).T


def frequency(io: Io, tr: Truth, adapt: bool = False) -> tuple[bool, str, float]:
    """The compiled step's frequency response against the exact ZOH of the record's continuous compensator.

    Impulse responses of every input channel, N samples, z-transformed on |z| = e^(sigma T) (sigma = 5 1/s
    fixed point, as in verify/harness.py; 2 1/s float32, N = 40 / (sigma T) samples) at N_FREQ frequencies; the expected response is the
    same N-sample sum of the independent model's impulse response h_k = Kc Ad^k Bd, so truncation is common to
    both. Tolerance, per output j and channel: sum_k e^(-sigma T k) e_j(k) / a, e_j(k) the bound on
    |u_j[k] - u_j exact[k]| that the back-end guarantees:

    * fixed point, tighter than the stationary bound: e_j(k) = sum_{i<=k} |Kc Ad^i T_c|_j delta + 1 LSB of
      u_j, delta = 1 LSB of every state per step in the coordinates the state is held in (x_c = T_c z, the
      manifest's realization; 0.5 LSB of rounding and the coefficients' quantisation on an impulse-sized input)
      carried by the exact recursion up to sample k; the range analysis' proven x_m bound
      (manifest quantisation_error) is its limit k -> infinity, far above it inside the e^(-sigma T k) window;
    * float32: :func:`f32_window_bound`, a rounding-error bound of the C step derived in the same structure
      (each state's rounding per step carried by the exact recursion, plus the output's own rounding).

    With ``adapt`` the same impulses run with adaptation on, from Theta = 0: Theta's change is the product of
    two signals of the impulse's size (second order), so it leaves the linear response (the linearisation of
    the update law around the zero trajectory) and the same tolerance holds. Returns (passed, detail, share
    of the tolerance used)."""
    sigma = 5.0 if io.fixed else 2.0
    N = int(np.ceil(40.0 / (sigma * tr.T)))
    H = _impulses(io, tr, N, adapt)
    # the exact model's impulse response: u[0] = Kc Bd w[0], u[k] = Kc Ad^k Bd w[0]
    hm = np.zeros((N, tr.m, tr.n_e + tr.ell))
    X = tr.Bd.copy()
    for k in range(N):
        hm[k] = tr.Kc @ X
        X = tr.Ad @ X
    decay = np.exp(-sigma * tr.T * np.arange(N))
    if io.fixed:
        # e(k) = sum_{i<=k} |Kc Ad^i T_c| delta + 1 LSB of u: delta = 1 LSB of every state per step (its rounding,
        # 0.5 LSB, and its coefficients' quantisation on an impulse-sized input, in the state's coordinates: x_c =
        # T_c z) carried by the exact recursion
        lsb_xc = np.array([2.0 ** -f for f in io.fxc])
        e = np.zeros((N, tr.m))
        acc = np.zeros(tr.m)
        P = np.eye(tr.n + tr.n_e)
        for k in range(N):
            acc = acc + np.abs(tr.Kc @ P @ io.Tc) @ lsb_xc
            e[k] = acc + io.lsb("u")
            P = tr.Ad @ P
    else:
        e = None
    ws = np.logspace(-2, math.log10(0.9 * math.pi / tr.T), N_FREQ)
    Zk = decay * np.exp(-1j * np.outer(ws, tr.T * np.arange(N)))
    f32 = None if io.fixed else f32_window_bound(tr, decay, adapt)
    worst, where = 0.0, ""
    for ch, (a, h) in enumerate(H):
        allowed = decay @ e / a if io.fixed else f32[ch]
        errs = np.abs(Zk @ (h - hm[:, :, ch]))
        for w, err in zip(ws, errs):
            r = float(np.max(err / allowed))
            if r > worst:
                worst, where = r, f"channel {ch}, w = {w:.3g} rad/s"
    ok = worst <= 1.0
    return ok, f"{worst:.3g} x the tolerance ({where}; adaptation {'on' if adapt else 'off'}, {N_FREQ} " \
               f"frequencies x {len(H)} channels)", worst


# ---- (b) the update law, one step at a time --------------------------------------------------------------

def _valid(tr: Truth, y, z) -> bool:
    return bool(np.all(np.isfinite(y)) and np.all(np.isfinite(z)) and np.all((y >= tr.y_lo) & (y <= tr.y_hi))
                and np.all((z >= tr.z_lo) & (z <= tr.z_hi)))


def expected_theta(tr: Truth, theta, xc, y, z, adapt: bool, clip_entries: bool = False) -> np.ndarray:
    """Theta after one step, from the closed form of the sampled law (trim 0): Euler step of
    Theta' = -Gamma x_m (S1 e_y)^T sgn(Lambda), e_y = [y; x_e] - C x_m at sample k; frozen with adaptation off
    or an input refused; no change inside the dead-zone ||S1 e_y|| <= deadzone; projected radially onto
    ||Theta||_F <= theta_max. ``clip_entries``: each entry first clamped to +-theta_max (what the ball implies;
    the fixed back-end does it to keep the increment's sum in range), then the projection."""
    if not adapt or not _valid(tr, y, z):
        return theta.copy()
    xm, xe = xc[:tr.n], xc[tr.n:]
    ey = np.concatenate([y, xe]) - tr.C @ xm
    s = tr.lam * (tr.S1 @ ey)
    if float(s @ s) <= tr.deadzone ** 2:
        return theta.copy()
    new = theta - tr.T * np.outer(tr.gamma @ xm, s)
    if clip_entries:
        new = np.clip(new, -tr.theta_max, tr.theta_max)
    nrm = float(np.linalg.norm(new))
    return new * (tr.theta_max / nrm) if nrm > tr.theta_max else new


def update_law(io: Io, tr: Truth, sequences) -> tuple[bool, str, float]:
    """Each step's Theta (read from the compiled state) against :func:`expected_theta` from the state before
    it. Tolerance per step: 1e-3 of the step's expected change plus 1e-6 of |Theta| (float32) or plus 2 LSB
    of Theta and the change the x_m and e_y rounding makes (T |Gamma| xm_err |s| + T |Gamma x_m| |S1 lam| |C|
    xm_err, fixed point). Returns (passed, detail, share of the tolerance used)."""
    worst, where, moved, frozen = 0.0, "", 0, 0
    for kind, (Y, Z, A) in sequences.items():
        io.c.init()
        for k in range(len(A)):
            th0, xc0 = io.theta(), io.xc()
            exp = expected_theta(tr, th0, xc0, Y[k], Z[k], bool(A[k]), clip_entries=io.fixed)
            io.step(Y[k], Z[k], bool(A[k]))
            th1 = io.theta()
            if not np.all(np.isfinite(th1)):
                return False, f"{kind}: Theta not finite at step {k}", math.inf
            d_exp = exp - th0
            tol = 1e-3 * float(np.max(np.abs(d_exp))) + (1e-6 * float(np.max(np.abs(th0))) if not io.fixed else 0.0)
            if io.fixed:
                xm, xe = xc0[:tr.n], xc0[tr.n:]
                with np.errstate(invalid="ignore"):
                    s = np.abs(tr.S1 @ (np.concatenate([Y[k], xe]) - tr.C @ xm))
                ds = np.abs(tr.S1) @ np.abs(tr.C[:, :tr.n]) @ io.xm_err
                tol += 2 * io.lsb("theta") + tr.T * float(np.max(np.outer(np.abs(tr.gamma) @ io.xm_err, s)
                                                                + np.outer(np.abs(tr.gamma @ xm), ds)))
            tol = max(tol, 1e-12)
            err = float(np.max(np.abs(th1 - exp)))
            if np.any(d_exp != 0.0):
                moved += 1
            else:
                frozen += 1
            r = err / tol
            if r > worst:
                worst, where = r, f"{kind} step {k}"
    ok = worst <= 1.0
    return ok, f"{worst:.3g} x the tolerance ({where}; {moved} steps adapting, {frozen} frozen/dead-zone)", worst


# ---- (c) closed-loop behaviour ---------------------------------------------------------------------------

def _fly(io: Io, tr: Truth, lam: float, adapt: bool, z_amp: float, t_end: float):
    """Square wave of commands (period 10 s) on the record's plant, input effectiveness ``lam``; returns
    (kept, rms of the output error over the second half, ||Theta||_F at the end)."""
    Phi, Gam, *_ = scipy.signal.cont2discrete((tr.Ap, tr.Bp, tr.Cp, np.zeros((tr.ell, tr.m))), tr.T, "zoh")
    io.c.init()
    x = np.zeros(tr.Ap.shape[0])
    n = int(round(t_end / tr.T))
    ey = []
    for k in range(n):
        t = k * tr.T
        z = np.full(tr.n_e, z_amp if (t % 10.0) < 5.0 else -z_amp)
        y = tr.Cp @ x
        u, _ = io.step(y, z, adapt)
        x = Phi @ x + Gam @ (lam * u)
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e3:
            return False, math.inf, float(np.linalg.norm(io.theta()))
        if t > t_end / 2:
            ym = (tr.C @ io.xc()[: tr.n])[: tr.ell]
            ey.append(np.linalg.norm(y - ym))
    return True, float(np.sqrt(np.mean(np.square(ey)))), float(np.linalg.norm(io.theta()))


def closed_loop(io: Io, tr: Truth, axis: str) -> tuple[bool, str]:
    """The behaviour tests/test_adaptive_law.py asks of the model, asked of the compiled step: lateral, 30 %
    effectiveness (beyond the baseline's gain margin): the baseline loses the axis, adaptation keeps it within
    ||Theta|| <= theta_max and the plant follows the CRM (rms e_y < 5e-3); longitudinal, 20 %: adaptation
    lowers the rms output error below 0.95 of the baseline's; both axes at full effectiveness: adaptation
    changes the rms output error by less than 10 %."""
    bad = []
    if axis == "lateral":
        kb, _, _ = _fly(io, tr, 0.3, False, 0.3, 30.0)
        ka, rms, th = _fly(io, tr, 0.3, True, 0.3, 30.0)
        if kb:
            bad.append("the baseline keeps 30 % effectiveness")
        if not ka or th > tr.theta_max * (1 + 1e-4) + 1e-6 or rms >= 5e-3:
            bad.append(f"adaptive at 30 %: kept {ka}, rms e_y {rms:.3g}, ||Theta|| {th:.3g}")
        detail = f"30 %: baseline kept {kb}, adaptive kept {ka} rms {rms:.3g}"
        za = 0.05
    else:
        kb, rb, _ = _fly(io, tr, 0.2, False, 0.05, 30.0)
        ka, ra, th = _fly(io, tr, 0.2, True, 0.05, 30.0)
        if not (kb and ka and th > 0.0 and ra < 0.95 * rb):
            bad.append(f"20 %: kept {kb}/{ka}, rms {rb:.3g} -> {ra:.3g}, ||Theta|| {th:.3g}")
        detail = f"20 %: rms {rb:.3g} -> {ra:.3g}"
        za = 0.05
    _, rb, _ = _fly(io, tr, 1.0, False, za, 20.0)
    _, ra, _ = _fly(io, tr, 1.0, True, za, 20.0)
    if not (abs(ra - rb) <= 0.1 * rb + 1e-5):
        bad.append(f"nominal: rms {rb:.3g} -> {ra:.3g} with adaptation")
    detail += f"; nominal rms {rb:.3g} -> {ra:.3g}"
    return (not bad), ("; ".join(bad) if bad else detail)


# ---- (d) the API contract --------------------------------------------------------------------------------

def contract(io: Io, tr: Truth, sequences) -> tuple[bool, str]:
    """On the given sequences (trim 0): every output within the record's position limits and within one rate
    step of the previous; POS_LIMITED only with an output on a limit (or a rate step off it), RATE_LIMITED
    only with a full rate step; INPUT_FAULT set exactly when an input is outside its declared range or not
    finite; ADAPT_FROZEN exactly when adaptation is off or an input was refused, and then Theta unchanged;
    DEADZONE and PROJECTED never with ADAPT_FROZEN; the integral state x_e unchanged on the step after a limited
    one (anti-windup). Then trim: after set_trim(y0, u0) in range, a step with
    y = y0 and no command outputs u0 (within 2 LSB); a set_trim out of range is refused and changes nothing."""
    lsb_u = io.lsb("u")
    B = io.bit
    # fixed point: u is a whole number of LSB and the limits are rounded to the nearest one
    slack = lambda: (0.5 * lsb_u if io.fixed else 1e-6 * np.maximum(np.abs(tr.u_lo), np.abs(tr.u_hi)))
    for kind, (Y, Z, A) in sequences.items():
        io.c.init()
        prev = np.zeros(tr.m)
        limited = False
        for k in range(len(A)):
            th0, xe0 = io.theta(), io.xc()[tr.n:]
            u, st = io.step(Y[k], Z[k], bool(A[k]))
            th1, xe1 = io.theta(), io.xc()[tr.n:]
            if limited and not np.array_equal(xe0, xe1):
                return False, f"{kind} step {k}: the integral state moved after a limited step (anti-windup)"
            limited = bool(st & (B["POS_LIMITED"] | B["RATE_LIMITED"]))
            valid = _valid(tr, Y[k], Z[k])
            where = f"{kind} step {k}"
            if not np.all(np.isfinite(u)):
                return False, f"{where}: u not finite"
            if np.any(u < tr.u_lo - slack()) or np.any(u > tr.u_hi + slack()):
                return False, f"{where}: u {u} outside the position limits"
            if np.any(np.abs(u - prev) > tr.du + slack()):
                return False, f"{where}: |u - u_prev| {np.abs(u - prev)} beyond the rate limit {tr.du}"
            on_limit = np.any(np.abs(u - tr.u_lo) <= slack()) or np.any(np.abs(u - tr.u_hi) <= slack())
            if bool(st & B["POS_LIMITED"]) and not on_limit and not st & B["RATE_LIMITED"]:
                return False, f"{where}: POS_LIMITED without an output on a limit"
            if bool(st & B["RATE_LIMITED"]) and not np.any(np.abs(np.abs(u - prev) - tr.du) <= slack()):
                return False, f"{where}: RATE_LIMITED without a full rate step"
            if bool(st & B["INPUT_FAULT"]) != (not valid):
                return False, f"{where}: INPUT_FAULT {bool(st & B['INPUT_FAULT'])} with the inputs {'valid' if valid else 'refused'}"
            frozen = (not A[k]) or (not valid)
            if bool(st & B["ADAPT_FROZEN"]) != frozen:
                return False, f"{where}: ADAPT_FROZEN {bool(st & B['ADAPT_FROZEN'])}, expected {frozen}"
            if frozen and not np.array_equal(th0, th1):
                return False, f"{where}: Theta changed on a frozen step"
            if frozen and st & (B["DEADZONE"] | B["PROJECTED"]):
                return False, f"{where}: DEADZONE/PROJECTED on a frozen step"
            prev = u
    # trim: the step at rest on the trim outputs the trim command
    y0 = 0.2 * tr.y_hi
    u0 = 0.3 * tr.u_hi
    io.c.init()
    if io.set_trim(y0, u0) != 0:
        return False, "set_trim refused a trim inside the limits"
    for k in range(3):
        u, _ = io.step(y0, np.zeros(tr.n_e), False)
        if np.any(np.abs(u - u0) > np.maximum(slack(), 1e-5 * np.abs(u0))):
            return False, f"trim: step {k} at rest on the trim outputs {u}, expected {u0}"
    io.c.init()
    if io.set_trim(2.0 * tr.y_hi + 1.0, u0) == 0:
        return False, "set_trim accepted an output trim outside the limits"
    u, _ = io.step(np.zeros(tr.ell), np.zeros(tr.n_e), False)
    if np.any(np.abs(u) > slack()):
        return False, f"a refused set_trim changed the command at rest: {u}"
    return True, f"{sum(len(s[2]) for s in sequences.values())} steps and the trim cases hold"
