"""Linearisation of a trimmed JSBSim plant by two methods, cross-checked, in the design file's coordinates.

Coordinates (those of sil.plant.linearize): w = [V, alpha, beta, p, q, r, phi, theta, psi, h] (ft/s, rad,
rad/s, ft), inputs the surface deflections (deg, the actuators at rest: the design plant has no actuator).

- ``central``: central differences of the state derivative, each evaluation a JSBSim initialisation at the
  perturbed state (engines at their steady state, integration suspended), the body accelerations converted to
  wind-variable rates (dV/dt, alpha-dot, beta-dot) and the Euler angles' rates from their kinematics. Steps
  per state h_j = eps^(1/3) max(|w_j|, typ_j) (typ: the airspeed, 1 rad, 1 rad/s, 1e4 ft, 1 deg), which
  balances the O(h^2) truncation against the O(eps/h) rounding; the inputs go through the flight code's own
  command properties (fcs/crm/<surface>-cmd-deg).
- ``fglinearization``: JSBSim's FGLinearization (FGStateSpace: fourth-order differences with h = 1e-4 in its own
  state and input units; its inputs are JSBSim's normalised commands, which the pass-through copy maps onto
  the surface's travel, one slope per side, so its B is divided by the mean of the two to give per degree).

``linearize`` returns both, their largest disagreement on the design axes, and the cross-coupling between the
axes that the design files drop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sil.plant.interface import SURFACES
from sil.plant.linearize import AXES, IS, IW, WIND

from .plant import IC_KEYS
from .quiet import quiet
from .trim import accelerations

DEG = 180.0 / math.pi
#: Beyond this disagreement (of a row's largest entry) the command warns: on the bundled aircraft without
#: alpha-dot aerodynamics the methods agree to 1e-9; with them (the F-15) FGLinearization's alpha row is a few
#: per cent off, and a doublet on the nonlinear plant sides with the central differences.
AGREE = 1e-6
#: FGLinearization's state and input names in WIND / SURFACES terms.
FGL_STATES = {"Vt": "V", "Alpha": "alpha", "Beta": "beta", "P": "p", "Q": "q", "R": "r", "Phi": "phi",
              "Theta": "theta", "Psi": "psi", "Alt": "h"}
FGL_INPUTS = {"DeCmd": "elevator", "DaCmd": "aileron", "DrCmd": "rudder"}


def _ic(w: np.ndarray) -> dict[str, float]:
    V, alpha, beta, p, q, r, phi, theta, psi, h = (float(x) for x in w)
    ic = {"ic/lat-geod-deg": 0.0, "ic/long-gc-deg": 0.0, "ic/h-sl-ft": h, "ic/phi-deg": phi * DEG,
          "ic/theta-deg": theta * DEG, "ic/psi-true-deg": psi * DEG,
          "ic/u-fps": V * math.cos(alpha) * math.cos(beta), "ic/v-fps": V * math.sin(beta),
          "ic/w-fps": V * math.sin(alpha) * math.cos(beta), "ic/p-rad_sec": p, "ic/q-rad_sec": q,
          "ic/r-rad_sec": r}
    assert tuple(ic) == IC_KEYS
    return ic


def wind_derivative(plant, w: np.ndarray, d: np.ndarray, throttle: float) -> np.ndarray:
    """dw/dt at the wind state w (WIND) with the surfaces at d (deg, SURFACES order), the engines steady."""
    plant.apply_ic(_ic(w), tuple(float(x) for x in d), throttle)
    a = accelerations(plant)
    V, alpha, beta, p, q, r, phi, theta = (float(x) for x in w[:8])
    u, v, ww = V * math.cos(alpha) * math.cos(beta), V * math.sin(beta), V * math.sin(alpha) * math.cos(beta)
    uw2 = u * u + ww * ww
    Vd = (u * a["udot"] + v * a["vdot"] + ww * a["wdot"]) / V
    sphi, cphi, cth, tth = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
    return np.array([
        Vd,
        (u * a["wdot"] - ww * a["udot"]) / uw2,
        (V * a["vdot"] - v * Vd) / (V * math.sqrt(uw2)),
        a["pdot"], a["qdot"], a["rdot"],
        p + tth * (q * sphi + r * cphi),
        q * cphi - r * sphi,
        (q * sphi + r * cphi) / cth,
        u * math.sin(theta) - v * sphi * cth - ww * cphi * cth,
    ])


def trim_wind_state(plant) -> np.ndarray:
    tp = plant.trim_point
    ic = tp.ic
    u, v, w = ic["ic/u-fps"], ic["ic/v-fps"], ic["ic/w-fps"]
    V = math.sqrt(u * u + v * v + w * w)
    return np.array([V, math.atan2(w, u), math.asin(v / V), 0.0, 0.0, 0.0, ic["ic/phi-deg"] / DEG,
                     ic["ic/theta-deg"] / DEG, ic["ic/psi-true-deg"] / DEG, ic["ic/h-sl-ft"]])


def central(plant) -> tuple[np.ndarray, np.ndarray]:
    """A (10 x 10) and B (10 x 3, per deg) by central differences about the plant's trim."""
    tp = plant.trim_point
    w0 = trim_wind_state(plant)
    d0 = np.array(tp.surfaces_deg)
    z0 = np.concatenate([w0, d0])
    typ = np.array([w0[0], 1, 1, 1, 1, 1, 1, 1, 1, 1e4, 1, 1, 1], dtype=float)
    h = np.cbrt(np.finfo(float).eps) * np.maximum(np.abs(z0), typ)
    n = z0.size
    J = np.empty((10, n))
    for j in range(n):
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h[j]
        zm[j] -= h[j]
        fp = wind_derivative(plant, zp[:10], zp[10:], tp.throttle_cmd)
        fm = wind_derivative(plant, zm[:10], zm[10:], tp.throttle_cmd)
        J[:, j] = (fp - fm) / (zp[j] - zm[j])
    plant.set_initial({})
    return J[:, :10], J[:, 10:]


def fglinearization(plant) -> tuple[np.ndarray, np.ndarray]:
    """A (10 x 10) and B (10 x 3, per deg) from JSBSim's FGLinearization about the plant's trim."""
    import jsbsim

    plant.set_initial({})
    with quiet():
        lin = jsbsim.FGLinearization(plant.fdm)
    xs, us = list(lin.x_names), list(lin.u_names)
    Af, Bf = np.asarray(lin.system_matrix), np.asarray(lin.input_matrix)
    A = np.zeros((10, 10))
    B = np.zeros((10, 3))
    for i_name, wi in FGL_STATES.items():
        for j_name, wj in FGL_STATES.items():
            A[IW[wi], IW[wj]] = Af[xs.index(i_name), xs.index(j_name)]
        for u_name, s in FGL_INPUTS.items():
            B[IW[wi], IS[s]] = Bf[xs.index(i_name), us.index(u_name)] / _deg_per_norm(plant.surfaces[s])
    plant.set_initial({})
    return A, B


def _deg_per_norm(surface) -> float:
    """Degrees per unit of JSBSim's normalised command about 0 as FGLinearization sees it: the copy maps +1 to
    the upper limit and -1 to the lower one, and its central differences about 0 average the two slopes."""
    return 0.5 * (surface.position_max_deg - surface.position_min_deg)


@dataclass(frozen=True)
class Linearization:
    """Both linearisations (WIND x WIND, WIND x SURFACES per deg) and how they compare."""

    A: np.ndarray                  # central differences: the one written to design files
    B: np.ndarray
    A_fgl: np.ndarray              # JSBSim's FGLinearization
    B_fgl: np.ndarray
    disagreement: dict[str, float]   # per axis: max |difference| / max |entry| over the axis' Ap and Bp
    worst: dict[str, tuple[str, str, float, float]]   # per axis, where: (row, column, central, FGLinearization)
    coupling: dict[str, float]       # dropped cross-axis terms, relative (see ``cross_coupling``)

    def axis(self, name: str, fgl: bool = False) -> tuple[np.ndarray, np.ndarray]:
        return axis_matrices(self.A_fgl if fgl else self.A, self.B_fgl if fgl else self.B, name)


def axis_matrices(A: np.ndarray, B: np.ndarray, axis: str) -> tuple[np.ndarray, np.ndarray]:
    states, inputs = AXES[axis]
    i = [IW[s] for s in states]
    j = [IS[s] for s in inputs]
    return A[np.ix_(i, i)], B[np.ix_(i, j)]


def disagreement(A1, B1, A2, B2, axis: str) -> float:
    """Largest entry-wise difference of the axis' [Ap Bp] between two linearisations, relative to the largest
    entry of each row (a row's rates have one unit, so a row is the natural scale)."""
    return disagreement_at(A1, B1, A2, B2, axis)[0]


def disagreement_at(A1, B1, A2, B2, axis: str) -> tuple[float, str, str, float, float]:
    """``disagreement`` and where it is: (relative difference, row state, column (state or surface), entry of the
    first linearisation, of the second)."""
    a1, b1 = axis_matrices(A1, B1, axis)
    a2, b2 = axis_matrices(A2, B2, axis)
    M1, M2 = np.hstack([a1, b1]), np.hstack([a2, b2])
    scale = np.maximum(np.abs(M1).max(axis=1, keepdims=True), 1e-12)
    rel = np.abs(M1 - M2) / scale
    i, j = np.unravel_index(int(np.argmax(rel)), rel.shape)
    states, inputs = AXES[axis]
    return float(rel[i, j]), states[i], (*states, *inputs)[j], float(M1[i, j]), float(M2[i, j])


def known_cause(plant, axis: str, row: str) -> str:
    """What is known of why the two linearisations differ in ``row`` of ``axis``: the one cause measured (angle
    rates the aerodynamics read, on the longitudinal axis), or that none is known."""
    alphadot = [p for p in plant.copy.angle_rates if "alphadot" in p]
    if axis == "longitudinal" and row in ("alpha", "q") and alphadot:
        return (f"the aerodynamics read {alphadot[0]}, and with alpha-dot terms FGLinearization's alpha row is "
                f"known to be off (the F-15: docs/jsbsim-plant.md)")
    return ("no cause is known here: the methods differ in their steps and in the inputs' path (FGLinearization "
            "moves the normalised commands through the surfaces' travel); compare the entry with a small doublet "
            "on the nonlinear plant before trusting either")


def cross_coupling(A: np.ndarray, B: np.ndarray) -> dict[str, float]:
    """What the axis split drops, as ratios of 2-norms: the other axis' states and inputs acting on an axis'
    rates, relative to the axis' own [Ap Bp]. (V, theta, psi and h are not states of either design axis: the
    short-period and lateral designs leave the phugoid and the heading to outer loops.)"""
    out = {}
    for name, other in (("longitudinal", "lateral"), ("lateral", "longitudinal")):
        rows = [IW[s] for s in AXES[name][0]]
        own = np.hstack([A[np.ix_(rows, rows)], B[np.ix_(rows, [IS[s] for s in AXES[name][1]])]])
        xs, us = AXES[other]
        cross = np.hstack([A[np.ix_(rows, [IW[s] for s in xs])], B[np.ix_(rows, [IS[s] for s in us])]])
        out[f"{name} from {other}"] = float(np.linalg.norm(cross, 2) / np.linalg.norm(own, 2))
    return out


def linearize(plant) -> Linearization:
    """Both linearisations about the plant's trim (plant.trim must have run), compared."""
    if plant.trim_point is None:
        raise RuntimeError("linearize needs a trimmed plant")
    A, B = central(plant)
    Af, Bf = fglinearization(plant)
    at = {name: disagreement_at(A, B, Af, Bf, name) for name in AXES}
    return Linearization(A=A, B=B, A_fgl=Af, B_fgl=Bf, disagreement={k: v[0] for k, v in at.items()},
                         worst={k: v[1:] for k, v in at.items()}, coupling=cross_coupling(A, B))


__all__ = ["Linearization", "axis_matrices", "central", "cross_coupling", "fglinearization", "known_cause", "linearize",
           "SURFACES", "WIND"]
