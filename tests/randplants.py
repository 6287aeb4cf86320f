"""Random tall plants that satisfy Assumption 2, written as design files (for property tests)."""

from __future__ import annotations

import numpy as np


def tall_plant(rng: np.random.Generator, n_p: int, m: int, ell: int, zero: float | None = None):
    """A random plant (Ap, Bp, Cp, Cpz) with ell > m measured outputs, z = the first measured output.

    With ``zero`` (< 0), the plant gets that transmission zero by construction: a direction x0 with Cp x0 = 0
    and an input u0 such that Ap x0 + Bp u0 = zero * x0, so [Ap - zero I, Bp; Cp, 0] [x0; u0] = 0.
    """
    Ap = rng.standard_normal((n_p, n_p))
    Bp = rng.standard_normal((n_p, m))
    Cp = rng.standard_normal((ell, n_p))
    if zero is not None:
        ns = np.linalg.svd(Cp)[2][ell:].T          # null space of Cp (n_p > ell)
        x0 = ns @ rng.standard_normal(ns.shape[1])
        x0 /= np.linalg.norm(x0)
        u0 = rng.standard_normal(m)
        Ap = Ap + np.outer(zero * x0 - Bp @ u0 - Ap @ x0, x0)
    Cpz = Cp[:1].copy()
    return Ap, Bp, Cp, Cpz


def _mat(M) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in np.atleast_2d(M)) + "]"


def design_toml(Ap, Bp, Cp, Cpz, omega: float = 0.1, kalman_q: float = 100.0) -> str:
    n_p, m = Bp.shape
    ell = Cp.shape[0]
    n = n_p + 1
    p = ell + 1
    states = ", ".join(f'{{ name = "x{i}", unit = "1" }}' for i in range(n_p))
    inputs = ", ".join(f'{{ name = "u{i}", unit = "deg", min = -30.0, max = 30.0, rate_max = 100.0 }}'
                       for i in range(m))
    outputs = ", ".join(f'{{ name = "y{i}", unit = "1", min = -10.0, max = 10.0 }}' for i in range(ell))
    return f"""schema = 1
vehicle = "random"
[flight_code]
rate_hz = 400.0
[axes.a]
prefix = "rnd"
states = [{states}]
inputs = [{inputs}]
outputs = [{outputs}]
regulated = [{{ name = "z0", unit = "1", cmd_min = -1.0, cmd_max = 1.0 }}]
Ap = {_mat(Ap)}
Bp = {_mat(Bp)}
Cp = {_mat(Cp)}
Cpz = {_mat(Cpz)}
[axes.a.lqr]
Q = {[1.0] * n}
R = {[1.0] * m}
[axes.a.adaptive]
omega = {omega}
lambda_sign = {[1] * m}
gamma = {[1.0] * n}
theta_max = 10.0
[axes.a.tuning]
X11 = {[1.0] * (p - m)}
X22 = "eq34"
q_eps_factor = 2.0
[axes.a.tuning.L]
objective = "kalman"
kalman_q = {kalman_q}
"""
