"""The discrete flight-code algorithm of one axis: exact ZOH of the compensator and its closed-loop check.

The compensator the flight code runs is the CRM of eq. (5) used as an observer, with the integral state x_e of
eq. (3) computed in the flight code itself. With y = [y_p; x_e] and L = [L_p, L_e] (columns split like y):

    x_m' = (A + B Kx^T + L C) x_m - L_e x_e + B_cmd z_cmd - L_p dy        (eq. 5, y_m = C x_m)
    x_e' = v,  v = z_cmd - z,  z = E dy + D_pz u                            (eq. 3, z from the measurements)

with dy the measured outputs relative to trim. The controller state x_c = [x_m; x_e] and the inputs
w = [z_cmd; dy; v] form one linear system, discretised jointly by a zero-order hold on w: this is exact for
the ramp that x_e describes inside a sample, and the integrator row comes out as x_e[k+1] = x_e[k] + T v[k].
Anti-windup sets v = 0 for a step, which the same matrices represent exactly.

One step (the order the C code and :mod:`.reference` follow) uses x_c[k] and the inputs of sample k, then
outputs u[k] = (Kx + Theta)^T x_m[k+1]: the CRM's fast modes settle within a sample, so the command uses the
observer state that already includes y[k] (no extra sample of delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import CertificateError, DesignFileError
from ..margins import Loop, classical_margins, singular_value_margins


@dataclass(frozen=True)
class DiscreteAxis:
    """Every matrix of the discrete step of one axis (float64), with the dimensions and limits it needs.

    Shapes: n = n_p + n_e augmented states, m inputs, ell measured outputs, n_e regulated outputs.
    ``Ad`` is (n + n_e) x (n + n_e) over x_c = [x_m; x_e]; ``Bd`` is (n + n_e) x (n_e + ell + n_e) over
    w = [z_cmd; dy; v]. ``Kx`` is n x m (u = Kx^T x_m); ``C`` p x n; ``S1`` m x p; ``gamma`` n x n.
    """

    name: str
    prefix: str
    T: float                      # sample period, s
    n: int
    n_p: int
    n_e: int
    m: int
    ell: int
    Ac: np.ndarray                # continuous compensator (for frequency-response and margin comparisons)
    Bc: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    E: np.ndarray                 # n_e x ell: z = E dy + Dz u
    Dz: np.ndarray                # n_e x m
    Kx: np.ndarray
    C: np.ndarray
    S1: np.ndarray
    gamma: np.ndarray
    lambda_sign: np.ndarray
    theta_max: float
    deadzone: float
    u_min: np.ndarray             # total command limits, deg
    u_max: np.ndarray
    du_max: np.ndarray            # per-step rate limit, deg (rate_max * T)
    y_min: np.ndarray
    y_max: np.ndarray
    z_min: np.ndarray
    z_max: np.ndarray
    xe_max: np.ndarray            # integrator clamp, per regulated output
    Ap: np.ndarray                # design plant, for the closed-loop check
    Bp: np.ndarray
    Cp: np.ndarray
    margins_continuous: dict      # the design's output-feedback margins at the plant input (singular value, classical)


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: (expm(A T), int_0^T expm(A s) ds B) from one block exponential."""
    n, k = B.shape
    M = np.zeros((n + k, n + k))
    M[:n, :n] = A
    M[:n, n:] = B
    E = sla.expm(M * T)
    return E[:n, :n], E[:n, n:]


def _mat(ax: dict, key: str, where: str) -> np.ndarray:
    try:
        return np.array(ax[key], dtype=float)
    except KeyError:
        raise DesignFileError(f"{where}: design object has no key {key!r}") from None


def build(design: dict, axis: str, recorded: dict | None = None) -> DiscreteAxis:
    """The discrete algorithm of one axis of a design object (the dict of ``crmgen design --json``) or of a
    design record (generator/record.py).

    The matrices that take floating-point linear algebra (``Ad``, ``Bd`` by the matrix exponential, ``E`` by a
    pseudo-inverse, the integrator clamp ``xe_max`` by a solve) are computed here, or taken from ``recorded``
    (the ``discrete`` entry of a record's axis, see :func:`recorded`) as they are: then nothing of the flight
    code's numbers depends on this machine's arithmetic. ``Ac`` and ``Bc``, the continuous compensator that
    checks and tests compare against, are always computed.

    Raises
    ------
    DesignFileError
        If z cannot be computed from the measured outputs (C_pz not in the row space of C_p), or a limit is
        missing.
    """
    where = f"{design.get('design_file', '<design>')}: axes.{axis}"
    ax = design["axes"][axis]
    T = 1.0 / float(design["rate_hz"])
    A, B, C, Bcmd = (_mat(ax, k, where) for k in ("A", "B", "C", "Bcmd"))
    Kx, S1, L = (_mat(ax, k, where) for k in ("Kx", "S1", "L"))
    Cpz, Dpz = _mat(ax, "Cpz", where), _mat(ax, "Dpz", where)
    sig = ax["signals"]
    n, m = B.shape
    n_e = len(sig["regulated"])
    ell = len(sig["outputs"])
    n_p = n - n_e
    Cp = C[:ell, :n_p]
    Lp, Le = L[:, :ell], L[:, ell:]
    Acrm = A + B @ Kx.T + L @ C
    Ac = np.block([[Acrm, -Le], [np.zeros((n_e, n)), np.zeros((n_e, n_e))]])
    Bc = np.block([[Bcmd, -Lp, np.zeros((n, n_e))], [np.zeros((n_e, n_e + ell)), np.eye(n_e)]])
    if recorded is None:
        # z from the measurements: Cpz = E Cp must hold exactly (to rounding).
        E = Cpz @ np.linalg.pinv(Cp)
        resid = np.linalg.norm(E @ Cp - Cpz) / max(1.0, float(np.linalg.norm(Cpz)))
        if resid > 1e-9:
            raise DesignFileError(f"{where}.Cpz: the regulated output z cannot be computed from the measured "
                                  f"outputs y_p (||E Cp - Cpz|| / ||Cpz|| = {resid:.3g}); measure it or change Cpz")
        E[np.abs(E) < 1e-14] = 0.0
        Ad, Bd = zoh(Ac, Bc, T)
        # The integrator rows are exact by construction; remove the rounding of expm there.
        Ad[n:, :] = np.hstack([np.zeros((n_e, n)), np.eye(n_e)])
        Bd[n:, :] = np.hstack([np.zeros((n_e, n_e + ell)), T * np.eye(n_e)])
    else:
        E, Ad, Bd = (np.array(recorded[k], dtype=float).reshape(shape) for k, shape in
                     (("E", (n_e, ell)), ("Ad", (n + n_e, n + n_e)), ("Bd", (n + n_e, n_e + ell + n_e))))

    ins, outs, regs = sig["inputs"], sig["outputs"], sig["regulated"]
    u_min = np.array([s["min"] for s in ins], dtype=float)
    u_max = np.array([s["max"] for s in ins], dtype=float)
    rate = np.array([s["rate_max"] for s in ins], dtype=float)
    y_min = np.array([s["min"] for s in outs], dtype=float)
    y_max = np.array([s["max"] for s in outs], dtype=float)
    z_min = np.array([s["cmd_min"] for s in regs], dtype=float)
    z_max = np.array([s["cmd_max"] for s in regs], dtype=float)
    for label, arr in (("inputs", np.concatenate([u_min, u_max, rate])), ("outputs", np.concatenate([y_min, y_max])),
                       ("regulated", np.concatenate([z_min, z_max]))):
        if not np.all(np.isfinite(arr)):
            raise DesignFileError(f"{where}.{label}: every signal needs finite limits for code generation")
    if recorded is None:
        effectiveness = float((ax.get("requirements") or {}).get("effectiveness", 1.0))
        held = steady_integrator(Ad, Bd, E, Dpz, Kx, A[:n_p, :n_p], B[:n_p, :], Cp, T, effectiveness)
        xe_max = integrator_clamp(Acrm, Le, Kx, u_max - u_min, held, np.maximum(np.abs(z_min), np.abs(z_max)))
    else:
        xe_max = np.array(recorded["xe_max"], dtype=float)
    adp = ax["adaptive"]
    return DiscreteAxis(
        name=axis, prefix=ax["prefix"], T=T, n=n, n_p=n_p, n_e=n_e, m=m, ell=ell, Ac=Ac, Bc=Bc, Ad=Ad, Bd=Bd,
        E=E, Dz=Dpz, Kx=Kx, C=C, S1=S1, gamma=np.array(adp["gamma"], dtype=float),
        lambda_sign=np.array(adp["lambda_sign"], dtype=float).reshape(-1), theta_max=float(adp["theta_max"]),
        deadzone=float(adp["deadzone"]), u_min=u_min, u_max=u_max, du_max=rate * T, y_min=y_min, y_max=y_max,
        z_min=z_min, z_max=z_max, xe_max=xe_max, Ap=A[:n_p, :n_p], Bp=B[:n_p, :], Cp=Cp,
        margins_continuous={"singular_value": ax["margins"]["output_feedback"],
                            "classical": ax["margins"]["classical_output_feedback"]})


def record_entry(d: DiscreteAxis) -> dict:
    """What a design record holds of the discrete axis: the matrices :func:`build` computes with floating-point
    linear algebra, as lists (each float reads back exactly from JSON)."""
    return {"Ad": d.Ad.tolist(), "Bd": d.Bd.tolist(), "E": d.E.tolist(), "xe_max": d.xe_max.tolist()}


def steady_state(Ad, Bd, E, Dz, Kx, Phi, Gam, Cp, r: np.ndarray, u_offset: np.ndarray):
    """(x_c, u) at rest of the linear closed loop of a sampled plant (Phi, Gam: effectiveness included) and the
    discrete flight code without limits or adaptation, under the constant command ``r``; ``u`` is the flight
    code's total command, ``u_offset`` its trim (it enters only through the regulated output's feedthrough).
    None where the loop has no unique steady state."""
    n_e, m, n_p = r.size, Kx.shape[1], Phi.shape[0]
    ell = Cp.shape[0]
    nc = Ad.shape[0]
    Kc = np.hstack([Kx.T, np.zeros((m, n_e))])
    Bz, By, Bv = Bd[:, :n_e], Bd[:, n_e:n_e + ell], Bd[:, n_e + ell:]
    M = np.block([[np.eye(n_p) - Phi, -Gam @ Kc], [-(By - Bv @ E) @ Cp, np.eye(nc) - Ad + Bv @ Dz @ Kc]])
    rhs = np.concatenate([np.zeros(n_p), (Bz + Bv) @ r - Bv @ Dz @ u_offset])
    try:
        if np.linalg.cond(M) > 1e14:
            return None
        sol = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(sol)):
        return None
    xc = sol[n_p:]
    return xc, u_offset + Kc @ xc


def steady_integrator(Ad, Bd, E, Dz, Kx, Ap, Bp, Cp, T: float, effectiveness: float) -> list[np.ndarray]:
    """The integral states at rest per unit command (n_e x n_e, column k: a unit step of command k), on the
    design plant at full effectiveness and at ``effectiveness``: one matrix per effectiveness whose loop has a
    steady state."""
    n_e = (Bd.shape[1] - Cp.shape[0]) // 2
    n = Ad.shape[0] - n_e
    out = []
    for lam in sorted({1.0, effectiveness}):
        Phi, Gam = zoh(Ap, Bp * lam, T)
        cols = []
        for k in range(n_e):
            r = np.zeros(n_e)
            r[k] = 1.0
            ss = steady_state(Ad, Bd, E, Dz, Kx, Phi, Gam, Cp, r, np.zeros(Kx.shape[1]))
            if ss is None:
                break
            cols.append(ss[0][n:])
        if len(cols) == n_e:
            out.append(np.column_stack(cols))
    return out


def integrator_clamp(Acrm: np.ndarray, Le: np.ndarray, Kx: np.ndarray, u_span: np.ndarray,
                     held: tuple[np.ndarray, ...] | list[np.ndarray] = (),
                     z_abs: np.ndarray | None = None) -> np.ndarray:
    """Bound on |x_e|: the larger of what any command of the range needs at rest and what alone would command
    twice a surface's full travel.

    G = Kx^T Acrm^-1 L_e is the steady command per unit x_e through the CRM (y held); an integral state that
    alone would command twice a surface's full travel carries no more information, so x_e may be clamped at
    2 max_i(span_i / |G_ij|). But the clamp must never cut off a set-point the loop can reach: at rest under a
    command r the integral states are H r (``held``: H per effectiveness, :func:`steady_integrator`), so over the
    command range (|r_k| <= z_abs_k) they need sum_k |H_jk| z_abs_k; the clamp is at least 1.5 times that, on the
    nominal plant and on the design's uncertain one. This also gives the fixed-point range analysis a finite
    bound on x_e.
    """
    G = Kx.T @ np.linalg.solve(Acrm, Le)
    out = np.empty(G.shape[1])
    for j in range(G.shape[1]):
        g = np.abs(G[:, j])
        ok = g > 1e-12 * max(1.0, float(np.max(g)))
        out[j] = 2.0 * float(np.max(u_span[ok] / g[ok])) if np.any(ok) else math.inf
    for H in held:
        out = np.maximum(out, 1.5 * (np.abs(H) @ z_abs))
    if not np.all(np.isfinite(out)):
        raise DesignFileError("integrator has no steady effect on any surface: cannot bound x_e")
    return out


# ------------------------------------------------------------------------------------------------------------
# Closed loops and margins

def _controller_ss(d: DiscreteAxis, discrete: bool):
    """The compensator from dy to u (z_cmd = 0, adaptation off, no limits) as (A, B, C, D)."""
    n_e, ell = d.n_e, d.ell
    Kc = np.hstack([d.Kx.T, np.zeros((d.m, n_e))])
    if discrete:
        Ad, Bd = d.Ad, d.Bd
        By = Bd[:, n_e:n_e + ell]
        Bv = Bd[:, n_e + ell:]
        if np.any(d.Dz):
            # u_prev is an extra state: v = -E dy - Dz u_prev.
            Ak = np.block([[Ad, -Bv @ d.Dz], [Kc @ Ad, -Kc @ Bv @ d.Dz]])
            Bk = np.vstack([By - Bv @ d.E, Kc @ (By - Bv @ d.E)])
            Ck = np.hstack([Kc @ Ad, -Kc @ Bv @ d.Dz])
        else:
            Ak, Bk, Ck = Ad, By - Bv @ d.E, Kc @ Ad
        Dk = Kc @ (By - Bv @ d.E)
        return Ak, Bk, Ck, Dk
    By = d.Bc[:, n_e:n_e + ell]
    Bv = d.Bc[:, n_e + ell:]
    Ak = d.Ac - Bv @ d.Dz @ Kc
    return Ak, By - Bv @ d.E, Kc, np.zeros((d.m, ell))


def closed_loop_discrete(d: DiscreteAxis) -> np.ndarray:
    """State matrix of design plant (ZOH) + discrete flight code (adaptation off, no limits)."""
    Phi, Gam = zoh(d.Ap, d.Bp, d.T)
    Ak, Bk, Ck, Dk = _controller_ss(d, True)
    # u[k] = Ck xk[k] + Dk Cp xp[k];  xp+ = Phi xp + Gam u;  xk+ = Ak xk + Bk Cp xp
    return np.block([[Phi + Gam @ Dk @ d.Cp, Gam @ Ck], [Bk @ d.Cp, Ak]])


def closed_loop_continuous(d: DiscreteAxis) -> np.ndarray:
    Ak, Bk, Ck, _ = _controller_ss(d, False)
    return np.block([[d.Ap, d.Bp @ Ck], [Bk @ d.Cp, Ak]])


def loop_at_input(d: DiscreteAxis) -> Loop:
    """Sampled loop (design plant by ZOH, discrete flight code) broken at the plant input, negative-feedback
    convention: L = -K P (strictly proper: the ZOH plant has no feedthrough)."""
    Ak, Bk, Ck, Dk = _controller_ss(d, True)
    Pa, Pb = zoh(d.Ap, d.Bp, d.T)
    n_p = d.n_p
    A = np.block([[Pa, np.zeros((n_p, Ak.shape[0]))], [Bk @ d.Cp, Ak]])
    B = np.vstack([Pb, np.zeros((Ak.shape[0], d.m))])
    Cl = -np.hstack([Dk @ d.Cp, Ck])
    return Loop(A, B, Cl, dt=d.T)


def sampled_state_feedback_loop(A: np.ndarray, B: np.ndarray, Kx: np.ndarray, T: float) -> Loop:
    """The LQR loop sampled: the augmented plant (A, B) by ZOH with u[k] = Kx^T x[k], broken at the plant input
    (L = -Kx^T (zI - Phi)^-1 Gamma, the convention of generator.margins.state_feedback_loop). The flight code runs
    the output-feedback loop (loop_at_input); this one separates what sampling costs from what the observer
    costs."""
    Phi, Gam = zoh(A, B, T)
    return Loop(Phi, Gam, -Kx.T, dt=T)


def margins(d: DiscreteAxis) -> dict:
    """Margins at the plant input: the design's continuous output-feedback compensator (from the design
    object, never recomputed here) against the discrete flight code on the sampled plant, by the same
    functions as the design's (generator.margins) with the sample time; the difference is what discretisation
    costs."""
    loop = loop_at_input(d)
    pick = lambda mg: {"gain_margin_db": mg["gain_margin_db"], "phase_margin_deg": mg["phase_margin_deg"]}
    return {"continuous": d.margins_continuous,
            "discrete": {"singular_value": pick(singular_value_margins(loop)),
                         "classical": pick(classical_margins(loop))}}


@dataclass(frozen=True)
class LoopCheck:
    rho: float                    # spectral radius of the discrete closed loop
    ok: bool
    margins: dict


def unstable_message(axis: str, rho: float, rate_hz: float) -> str:
    return (f"axis {axis}: the discrete closed loop (design plant + flight code at {rate_hz:g} Hz) is unstable: "
            f"spectral radius {rho:.4g} >= 1")


def check_closed_loop(d: DiscreteAxis, force: bool = False) -> LoopCheck:
    """Stability of design plant + discrete flight code at the design rate.

    Raises
    ------
    CertificateError
        If the sampled loop is unstable (spectral radius >= 1) and ``force`` is not set.
    """
    rho = float(np.max(np.abs(np.linalg.eigvals(closed_loop_discrete(d)))))
    ok = rho < 1.0
    if not ok and not force:
        raise CertificateError(unstable_message(d.name, rho, 1.0 / d.T) + " (use --force to generate anyway)")
    try:
        marg = margins(d) if ok else {}
    except (np.linalg.LinAlgError, ValueError) as exc:
        marg = {"error": str(exc)}
    return LoopCheck(rho=rho, ok=ok, margins=marg)
