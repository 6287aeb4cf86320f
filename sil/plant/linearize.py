"""Numerical linearisation of the 6-DOF at a trim, in the design's coordinates, and Lambda, Psi of eq. (1).

The rigid-body state is re-expressed in wind variables, w = [V, alpha, beta, p, q, r, phi, theta, psi, h]
(ft/s, rad, rad/s, ft), and the surfaces' deflections (deg) are the inputs (the design's B is per degree of
surface, the actuators are not part of the design plant). The Jacobian is taken by central differences, all
26 perturbations in one vectorised evaluation of the dynamics. Steps: h_j = eps^(1/3) max(|w_j|, typ_j) with
typ = 1 rad, 1 rad/s, 1 deg, the airspeed and 1e4 ft, which balances the O(h^2) truncation error against the
O(eps/h) rounding error (both about 1e-10 of the entries here). The design axes are sub-blocks:
longitudinal [alpha, q] x [elevator], lateral [beta, p, r, phi] x [aileron, rudder].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sixdof import NSTATE, derivative
from .trim import TrimPoint

WIND = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "h")
SURF = ("elevator", "aileron", "rudder")
IW = {n: i for i, n in enumerate(WIND)}
IS = {n: i for i, n in enumerate(SURF)}
AXES = {
    "longitudinal": (("alpha", "q"), ("elevator",)),
    "lateral": (("beta", "p", "r", "phi"), ("aileron", "rudder")),
}


def _wind_to_state(w: np.ndarray, d: np.ndarray) -> np.ndarray:
    V, alpha, beta = w[0], w[1], w[2]
    x = np.zeros((NSTATE,) + w.shape[1:])
    x[2] = -w[9]
    x[3] = V * np.cos(alpha) * np.cos(beta)
    x[4] = V * np.sin(beta)
    x[5] = V * np.sin(alpha) * np.cos(beta)
    x[6:9] = w[6:9]
    x[9:12] = w[3:6]
    x[12:15] = d
    return x


def wind_derivative(w: np.ndarray, d: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Time derivative of the wind variables (10, N) at deflections d (3, N), actuators at rest."""
    x = _wind_to_state(w, d)
    f = derivative(x, d, P)
    u, v, ww = x[3], x[4], x[5]
    V = np.sqrt(u * u + v * v + ww * ww)
    uw2 = u * u + ww * ww
    Vd = (u * f[3] + v * f[4] + ww * f[5]) / V
    out = np.empty_like(w)
    out[0] = Vd
    out[1] = (u * f[5] - ww * f[3]) / uw2
    out[2] = (V * f[4] - v * Vd) / (V * np.sqrt(uw2))
    out[3:6] = f[9:12]
    out[6:9] = f[6:9]
    out[9] = -f[2]
    return out


def jacobian(tp: TrimPoint, P: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Full Jacobians A (10 x 10, wind variables) and B (10 x 3, per deg) at the trim point ``tp``.

    ``P`` overrides the parameters (e.g. another vehicle's, to linearise it at this point).
    """
    P = tp.params if P is None else P
    x = tp.state
    V = float(np.sqrt(x[3] ** 2 + x[4] ** 2 + x[5] ** 2))
    w0 = np.array([V, tp.alpha_rad, tp.beta_rad, 0.0, 0.0, 0.0, 0.0, x[7], 0.0, tp.altitude_ft])
    d0 = np.array(tp.surfaces_deg)
    z0 = np.concatenate([w0, d0])
    typ = np.array([V, 1, 1, 1, 1, 1, 1, 1, 1, 1e4, 1, 1, 1], dtype=float)
    h = np.cbrt(np.finfo(float).eps) * np.maximum(np.abs(z0), typ)
    n = z0.size
    Z = np.repeat(z0[:, None], 2 * n, axis=1)
    Z[np.arange(n), np.arange(n)] += h
    Z[np.arange(n), n + np.arange(n)] -= h
    PP = np.repeat(P[:, None], 2 * n, axis=1)
    F = wind_derivative(Z[:10], Z[10:], PP)
    h_exact = Z[np.arange(n), np.arange(n)] - Z[np.arange(n), n + np.arange(n)]
    J = (F[:, :n] - F[:, n:]) / h_exact
    return J[:, :10], J[:, 10:]


def axis_matrices(A: np.ndarray, B: np.ndarray, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """The design axis' A_p, B_p from the full Jacobians."""
    states, inputs = AXES[axis]
    i = [IW[s] for s in states]
    j = [IS[s] for s in inputs]
    return A[np.ix_(i, i)], B[np.ix_(i, j)]


@dataclass(frozen=True)
class LambdaPsi:
    """Least-squares fit of a perturbed plant (A1, B1) to eq. (1) about (A0, B0): B1 = B0 Lambda,
    A1 = A0 + B0 Psi^T, with the parts that do not fit (the unmatched remainder)."""

    Lambda: np.ndarray
    Psi: np.ndarray                 # n_p x m
    lambda_residual: float          # ||B1 - B0 Lambda||_2
    psi_residual: float             # ||(A1 - A0) - B0 Psi^T||_2 (unmatched uncertainty)
    psi_norm: float                 # ||Psi||_2 (Assumption 1E-b compares it with Omega)


def lambda_psi(A0: np.ndarray, B0: np.ndarray, A1: np.ndarray, B1: np.ndarray) -> LambdaPsi:
    pinv = np.linalg.pinv(B0)
    Lam = pinv @ B1
    PsiT = pinv @ (A1 - A0)
    return LambdaPsi(Lambda=Lam, Psi=PsiT.T, lambda_residual=float(np.linalg.norm(B1 - B0 @ Lam, 2)),
                     psi_residual=float(np.linalg.norm(A1 - A0 - B0 @ PsiT, 2)),
                     psi_norm=float(np.linalg.norm(PsiT, 2)))
