"""Trim: straight and level, wings level flight at a given Mach number and altitude.

Unknowns z = [alpha (rad), beta (rad), thrust (lbf), elevator, aileron, rudder (deg)], with phi = 0,
theta = alpha (so that the flight path is level for any beta), psi = 0, p = q = r = 0 and every actuator at
rest at its deflection. Equations: the six body-axis accelerations u', v', w' (ft/s^2) and p', q', r'
(rad/s^2) vanish. scipy's MINPACK hybrid solver finds the root, then Newton steps with a central-difference
Jacobian polish it until the largest residual is below 1e-8 (typically about 1e-13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from .atmosphere import atmosphere
from .config import PlantConfig
from .errors import TrimError
from .sixdof import IP, NSTATE, derivative

TOL = 1e-8


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition."""

    mach: float
    altitude_ft: float
    airspeed_ft_s: float
    qbar_psf: float
    alpha_rad: float
    beta_rad: float
    thrust_lbf: float
    surfaces_deg: tuple[float, float, float]   # elevator, aileron, rudder
    state: np.ndarray                          # (18,) plant state at trim
    params: np.ndarray                         # (NPARAM,) parameters with the trim thrust
    residual: float                            # largest |acceleration| left, ft/s^2 or rad/s^2

    @property
    def commands_deg(self) -> np.ndarray:
        """The surface commands that hold the trim."""
        return np.array(self.surfaces_deg)

    @property
    def summary(self) -> str:
        """One line for the logs: the trim and its residual."""
        return (f"GHV trim at Mach {self.mach:g}, {self.altitude_ft:g} ft: alpha {math.degrees(self.alpha_rad):.4f} "
                f"deg, elevator {self.surfaces_deg[0]:.4f} deg, thrust {self.thrust_lbf:.2f} lbf, residual "
                f"{self.residual:.1e}")


def trim_state(z: np.ndarray, airspeed: float, altitude_ft: float) -> np.ndarray:
    """Plant state for trim unknowns z (columns: z may be (6,) or (6, N))."""
    z = np.asarray(z, dtype=float)
    alpha, beta = z[0], z[1]
    x = np.zeros((NSTATE,) + z.shape[1:])
    x[2] = -altitude_ft
    x[3] = airspeed * np.cos(alpha) * np.cos(beta)
    x[4] = airspeed * np.sin(beta)
    x[5] = airspeed * np.sin(alpha) * np.cos(beta)
    x[7] = alpha
    x[12:15] = z[3:6]
    return x


def _residuals(z: np.ndarray, airspeed: float, altitude_ft: float, P: np.ndarray) -> np.ndarray:
    """Accelerations at the trim unknowns z, (6,) or (6, N)."""
    x = trim_state(z, airspeed, altitude_ft)
    two_d = x.ndim == 2
    if not two_d:
        x = x[:, None]
        z = z[:, None]
    PP = np.repeat(P[:, None], x.shape[1], axis=1)
    PP[IP["thrust"]] = z[2]
    d = derivative(x, x[12:15], PP)
    res = np.concatenate([d[3:6], d[9:12]])
    return res if two_d else res[:, 0]


def trim(config: PlantConfig, mach: float, altitude_ft: float) -> TrimPoint:
    """Trim the vehicle of ``config`` at ``mach`` and ``altitude_ft`` (geometric).

    Raises
    ------
    TrimError
        If the solver does not reach residuals below 1e-8, or a surface would exceed its position limit.
    """
    if not (math.isfinite(mach) and mach > 0.0):
        raise TrimError(f"trim: Mach must be a positive number, got {mach:g}")
    try:
        _, _, rho, a = atmosphere(altitude_ft)
    except ValueError as exc:
        raise TrimError(f"trim: {exc}") from None
    V = mach * a
    cal = config.calibration
    P = config.params(0.0)
    z0 = np.array([math.radians(cal.alpha_deg), 0.0, config.aero().thrust_lbf, cal.elevator_deg, 0.0, 0.0])
    scale = np.array([1e-2, 1e-2, 1e2, 1.0, 1.0, 1.0])

    sol = root(lambda s: _residuals(z0 + scale * s, V, altitude_ft, P), np.zeros(6), method="hybr",
               options={"xtol": 1e-14, "maxfev": 2000})
    z = z0 + scale * sol.x
    # Newton polish with a central-difference Jacobian (all 12 perturbations in one vectorised call).
    for _ in range(8):
        r = _residuals(z, V, altitude_ft, P)
        if np.max(np.abs(r)) < 1e-13:
            break
        h = 1e-6 * scale
        Z = np.repeat(z[:, None], 12, axis=1)
        Z[np.arange(6), np.arange(6)] += h
        Z[np.arange(6), 6 + np.arange(6)] -= h
        R = _residuals(Z, V, altitude_ft, P)
        J = (R[:, :6] - R[:, 6:]) / (2.0 * h)
        z = z - np.linalg.solve(J, r)
    r = _residuals(z, V, altitude_ft, P)
    resid = float(np.max(np.abs(r)))
    if not np.all(np.isfinite(z)) or resid >= TOL:
        raise TrimError(f"trim at Mach {mach:g}, {altitude_ft:g} ft ({config.uncertainty.describe()}): "
                        f"no convergence (largest residual {resid:.3g})")
    act = config.actuators
    for name, value in zip(("elevator", "aileron", "rudder"), z[3:6]):
        if abs(value) > act.pos_max_deg:
            raise TrimError(f"trim at Mach {mach:g}, {altitude_ft:g} ft ({config.uncertainty.describe()}): "
                            f"{name} needs {value:.2f} deg, beyond its +-{act.pos_max_deg:g} deg limit")
    if z[2] < 0.0:
        raise TrimError(f"trim at Mach {mach:g}, {altitude_ft:g} ft: needs negative thrust ({z[2]:.1f} lbf)")
    Pt = P.copy()
    Pt[IP["thrust"]] = z[2]
    return TrimPoint(mach=mach, altitude_ft=altitude_ft, airspeed_ft_s=V, qbar_psf=0.5 * rho * V * V,
                     alpha_rad=float(z[0]), beta_rad=float(z[1]), thrust_lbf=float(z[2]),
                     surfaces_deg=(float(z[3]), float(z[4]), float(z[5])), state=trim_state(z, V, altitude_ft),
                     params=Pt, residual=resid)


def trim_many(configs, mach: float, altitude_ft: float) -> list[TrimPoint]:
    """Trim many vehicles at one flight condition with one vectorised Newton iteration for all of them.

    Starts from the calibration trim; each iteration evaluates the 12 central-difference perturbations of
    every vehicle in one call. Raises TrimError naming the first vehicle that does not converge below 1e-8 or
    needs a surface beyond its limit. Gives the same trim as :func:`trim` to the solver tolerance.
    """
    configs = list(configs)
    if not configs:
        return []
    try:
        _, _, rho, a = atmosphere(altitude_ft)
    except ValueError as exc:
        raise TrimError(f"trim: {exc}") from None
    V = mach * a
    N = len(configs)
    P = np.stack([c.params(0.0) for c in configs], axis=1)
    cal = configs[0].calibration
    z = np.repeat(np.array([math.radians(cal.alpha_deg), 0.0, configs[0].aero().thrust_lbf, cal.elevator_deg,
                            0.0, 0.0])[:, None], N, axis=1)
    scale = np.array([1e-2, 1e-2, 1e2, 1.0, 1.0, 1.0])
    P12 = np.repeat(P, 12, axis=1)                      # vehicle-major: columns 12 k .. 12 k + 11

    def residuals(zz: np.ndarray, PP: np.ndarray) -> np.ndarray:
        x = trim_state(zz, V, altitude_ft)
        PP = PP.copy()
        PP[IP["thrust"]] = zz[2]
        d = derivative(x, x[12:15], PP)
        return np.concatenate([d[3:6], d[9:12]])

    eye = np.eye(6)
    h = 1e-6 * scale
    pert = np.concatenate([eye * h, -eye * h], axis=1)  # (6, 12)
    for _ in range(30):
        r = residuals(z, P)
        if np.max(np.abs(r)) < 1e-13:
            break
        Z = (z[:, :, None] + pert[:, None, :]).reshape(6, N * 12)
        R = residuals(Z, P12).reshape(6, N, 12)
        J = (R[:, :, :6] - R[:, :, 6:]) / (2.0 * h)     # (6 eq, N, 6 unknowns)
        step = np.linalg.solve(np.transpose(J, (1, 0, 2)), r.T[:, :, None])[:, :, 0].T
        z = z - step
    r = residuals(z, P)
    out = []
    for k, config in enumerate(configs):
        resid = float(np.max(np.abs(r[:, k])))
        if not np.all(np.isfinite(z[:, k])) or resid >= TOL:
            raise TrimError(f"trim of vehicle {k} ({config.uncertainty.describe()}) at Mach {mach:g}, "
                            f"{altitude_ft:g} ft: no convergence (largest residual {resid:.3g})")
        lim = config.actuators.pos_max_deg
        for name, value in zip(("elevator", "aileron", "rudder"), z[3:6, k]):
            if abs(value) > lim:
                raise TrimError(f"trim of vehicle {k} ({config.uncertainty.describe()}) at Mach {mach:g}, "
                                f"{altitude_ft:g} ft: {name} needs {value:.2f} deg, beyond its +-{lim:g} deg limit")
        Pt = P[:, k].copy()
        Pt[IP["thrust"]] = z[2, k]
        out.append(TrimPoint(mach=mach, altitude_ft=altitude_ft, airspeed_ft_s=V, qbar_psf=0.5 * rho * V * V,
                             alpha_rad=float(z[0, k]), beta_rad=float(z[1, k]), thrust_lbf=float(z[2, k]),
                             surfaces_deg=(float(z[3, k]), float(z[4, k]), float(z[5, k])),
                             state=trim_state(z[:, k], V, altitude_ft), params=Pt, residual=resid))
    return out
