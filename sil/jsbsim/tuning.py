"""Starting tuning for a design file of a JSBSim aircraft, each default with the reason it was chosen.

The LQR weights follow Bryson's rule for the inputs (a full deflection costs 1: R = 1 / limit^2, the limit the
shorter side of the surface's travel) and put a
small weight on the measured rates for damping; the weight on the integral of the tracking error is then
chosen (bisection on its logarithm) so that the state-feedback loop of the design plant answers a command
step with the time constant TARGET_TAU_S (the time to 63 % of the step): the bandwidth a newcomer expects of
a fighter's inner loops. The adaptive and CRM settings start from those of this repository's GHV design
(vehicles/ghv_m6_80kft.toml, after Wiese et al. 2014, Sec. V), which the certificate and codegen's
sampled-loop check then judge for this plant.
"""

from __future__ import annotations

import math
import re

import numpy as np
import scipy.linalg

from .linearize import Linearization, axis_matrices

#: Target time constant of the state-feedback response to a command step, s, per axis (regulated output).
TARGET_TAU_S = {"longitudinal": 0.25, "lateral": 0.6}
#: Weight on the measured rates' squares (per (rad/s)^2), relative to the full-deflection cost of 1.
RATE_WEIGHT = 1.0
#: Sideslip the lateral LQR trades against a full deflection (Bryson: weight 1 / BETA_REF_RAD^2): it makes the
#: rudder coordinate the roll instead of rolling the aircraft through its dihedral.
BETA_REF_RAD = math.radians(1.0)


GHV = "vehicles/ghv_m6_80kft.toml"
#: How design_file.apply_sets marks a setting given on the command line.
SET = "set on the command line"


def _augmented(Ap, Bp, Cpz):
    n_p, n_e = Ap.shape[0], Cpz.shape[0]
    A = np.block([[Ap, np.zeros((n_p, n_e))], [Cpz, np.zeros((n_e, n_e))]])
    B = np.vstack([Bp, np.zeros((n_e, Bp.shape[1]))])
    return A, B


def lqr(A, B, Q, R):
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def step_tau(Ap, Bp, Cpz, Q, R, t_end: float = 10.0, dt: float = 1e-3) -> float:
    """Time to 63 % of a unit command step of the state-feedback loop u = -K x (x = [x_p; x_e], x_e' = z -
    z_cmd), s (inf if not reached within t_end); exact discretisation at dt."""
    A, B = _augmented(Ap, Bp, Cpz)
    K = lqr(A, B, Q, R)
    n_p, n_e = Ap.shape[0], Cpz.shape[0]
    Acl = A - B @ K
    Bcmd = np.vstack([np.zeros((n_p, n_e)), -np.eye(n_e)])
    Ad = scipy.linalg.expm(Acl * dt)
    bd = np.linalg.solve(Acl, (Ad - np.eye(len(Ad))) @ Bcmd)[:, 0]
    c = np.concatenate([Cpz[0], np.zeros(n_e)])
    x = np.zeros(len(Ad))
    target = 1.0 - math.exp(-1.0)
    for k in range(int(t_end / dt)):
        x = Ad @ x + bd
        if c @ x >= target:
            return (k + 1) * dt
    return math.inf


def _integral_weight(Ap, Bp, Cpz, Qx, R, tau_target) -> tuple[float, float]:
    lo, hi = -4.0, 8.0                  # log10 of the weight
    tau = math.inf
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        Q = np.diag(np.concatenate([Qx, [10.0 ** mid]]))
        tau = step_tau(Ap, Bp, Cpz, Q, R)
        if tau > tau_target:
            lo = mid
        else:
            hi = mid
    w = float(f"{10.0 ** hi:.3g}")
    Q = np.diag(np.concatenate([Qx, [w]]))
    return w, step_tau(Ap, Bp, Cpz, Q, R)


def _matrix(value, n: int) -> np.ndarray | None:
    """A weight as the design file takes it (a matrix, or a list: its diagonal) as an n x n array; None if it is
    not one (the design file's reader then says why)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None
    a = np.diag(a) if a.ndim == 1 else a
    return a if a.shape == (n, n) and np.all(np.isfinite(a)) else None


def restate(tuning: dict, lin: Linearization) -> None:
    """After --set: the integral weight's comment says the time constant it achieved with the default weights;
    where Q or R was set on the command line, it says the one the file's weights give (or, if they are not
    valid weights, nothing the design file's reader will not say itself)."""
    for axis, states, z in (("longitudinal", ("alpha", "q"), "q"), ("lateral", ("beta", "p", "r", "phi"), "phi")):
        lqr = tuning[axis]["lqr"]
        (q, q_why), (r, r_why) = lqr["Q"], lqr["R"]
        if SET not in q_why and SET not in r_why:
            continue
        Ap, Bp = axis_matrices(lin.A, lin.B, axis)
        Cpz = np.array([[1.0 if s == z else 0.0 for s in states]])
        Q, R = _matrix(q, len(states) + 1), _matrix(r, Bp.shape[1])
        if Q is None or R is None or np.any(np.linalg.eigvalsh(0.5 * (R + R.T)) <= 0.0) or \
                np.any(np.linalg.eigvalsh(0.5 * (Q + Q.T)) < 0.0):
            continue
        tau = step_tau(Ap, Bp, Cpz, Q, R)
        now = f"{tau:.3f} s" if math.isfinite(tau) else "not reached in 10 s"
        if SET in q_why:
            lqr["Q"] = (q, f"{q_why}; with this file's Q and R the state-feedback step time constant is {now}")
        else:
            lqr["Q"] = (q, re.sub(r"\(achieved ([^)]*)\)", _achieved_with_r(now), q_why))


def _achieved_with_r(now: str):
    """re.sub's replacement of "(achieved X)" in a Q default's reason, once the command line sets R."""
    return lambda m: f"(achieved {m.group(1)} with Bryson's R; {now} with the R set on the command line below)"


def tuning_defaults(plant, lin: Linearization, tau_s: dict | None = None, why_tau: dict | None = None) -> dict:
    """{axis: {section: {key: (value, why)}}} for the design file; ``tau_s``: the state-feedback step time
    constant per axis (default TARGET_TAU_S), ``why_tau``: why it differs from the default."""
    tau_s = {**TARGET_TAU_S, **(tau_s or {})}
    why_tau = why_tau or {}
    out = {}
    for axis, states, inputs, z in (("longitudinal", ("alpha", "q"), ("elevator",), "q"),
                                    ("lateral", ("beta", "p", "r", "phi"), ("aileron", "rudder"), "phi")):
        Ap, Bp = axis_matrices(lin.A, lin.B, axis)
        Cpz = np.array([[1.0 if s == z else 0.0 for s in states]])
        # Bryson's full deflection: the shorter side of each surface's travel (a surface that moves -28 and +23
        # deg costs 1 at 23 deg either way)
        lims = [min(-plant.surfaces[s].position_min_deg, plant.surfaces[s].position_max_deg) for s in inputs]
        R = np.diag([float(f"{1.0 / lim ** 2:.4g}") for lim in lims])
        rates = {"q", "p", "r"}
        Qx = np.array([RATE_WEIGHT if s in rates and s != z else 1.0 / BETA_REF_RAD ** 2 if s == "beta" else 0.0
                       for s in states])
        w, tau = _integral_weight(Ap, Bp, Cpz, Qx, R, tau_s[axis])
        n = len(states) + 1
        m = len(inputs)
        ell = 1 if axis == "longitudinal" else 3
        lqr = {
            "Q": ([*Qx.tolist(), w],
                  f"diagonal on [{', '.join(states)}, integral of {z} error]: {RATE_WEIGHT:g} per (rad/s)^2 on the "
                  f"measured rates other than {z} (damping)"
                  + (f", 1 / ({math.degrees(BETA_REF_RAD):g} deg)^2 on beta (the rudder coordinates the roll)"
                     if "beta" in states else "")
                  + f", 0 on the rest;\nthe integral weight by bisection for a state-feedback step time constant of "
                    f"{tau_s[axis]:g} s (achieved {tau:.3f} s)" + (f": {why_tau[axis]}" if axis in why_tau else "")),
            "R": (np.diag(R).tolist(), "Bryson's rule: 1 / limit^2 per surface (deg^-2, the shorter side of "
                                        "its travel), a full deflection costs 1"),
        }
        adaptive = {
            "omega": (0.6, f"as the GHV design ({GHV}): the bound on ||Psi|| of Assumption 1E-b"),
            "lambda_sign": ([1] * m, "nominal effectiveness is positive: sgn(Lambda) = +1 per surface"),
            "gamma": ([1000.0] * n, f"as the GHV design ({GHV}), the same on every regressor"),
            "theta_max": (400.0 if axis == "longitudinal" else 200.0, f"as the GHV design ({GHV})"),
            "deadzone": (0.0, "no dead-zone: the SIL's sensors are exact unless a scenario adds noise"),
        }
        tuning = {
            "X11": ((2.0 * np.eye(ell + 1 - m)).tolist(),
                    f"as the GHV design ({GHV})"),
            "X22": ("eq34", "from the Lyapunov equation (34)"),
            "q_eps_factor": (1.05 if axis == "longitudinal" else 5.0, f"as the GHV design ({GHV})"),
        }
        L = {
            "objective": ("kalman", f"L steered toward a Kalman gain, as the GHV design ({GHV})"),
            "kalman_q": (5300.0 if axis == "longitudinal" else 3000.0, f"as the GHV design ({GHV})"),
            "kalman_w0": (0.001, f"as the GHV design ({GHV})"),
        }
        out[axis] = {"lqr": lqr, "adaptive": adaptive, "tuning": tuning, "tuning.L": L}
    return out
