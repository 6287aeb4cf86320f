"""Nonlinear rigid-body 6-DOF of the GHV over a flat Earth, with second-order surface actuators.

State (18, float64):
    0-2   north, east, down position, ft          (altitude = -down)
    3-5   u, v, w body velocity, ft/s
    6-8   phi, theta, psi Euler angles (3-2-1), rad
    9-11  p, q, r body rates, rad/s
    12-14 elevator, aileron, rudder deflection, deg
    15-17 elevator, aileron, rudder deflection rate, deg/s
Input (3): elevator, aileron, rudder commands, deg.

Euler angles rather than a quaternion: the design states are phi and theta, the plant's linearisation is then
directly in the design's coordinates, and the GHV's envelope (cruise, 45 deg roll manoeuvres) stays far from
the theta = +-90 deg singularity; a vehicle that gets within 1 deg of it is reported lost.

Everything is written once, vectorised over the last axis (N vehicles; arrays of shape (18, N), (3, N) and
(NPARAM, N)), and the C kernel (kernel.c) mirrors this code operation for operation. Parameters are one
float64 vector per vehicle (PARAMS names its entries), so that a batch can give every vehicle its own knobs.

Forces: aerodynamic (aero.py, lift and drag in stability axes), thrust along body x (held at its trim value),
gravity (constant apparent gravity, see docs/ghv-model.md). Moments of the aerodynamic forces are taken about
the actual CG, a distance dx_cg aft of the moment reference point: with r = (+dx, 0, 0) from the CG to the
reference point, M_cg = M_ref + r x F, i.e. L += 0, M += -dx Z, N += +dx Y. Thrust acts along the x axis,
through both points, and gravity at the CG, so neither adds a moment.
"""

from __future__ import annotations

import numpy as np

from .atmosphere import ALT_MAX_FT, ALT_MIN_FT, density_and_sound

STATES = ("north", "east", "down", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r",
          "elevator", "aileron", "rudder", "elevator_rate", "aileron_rate", "rudder_rate")
NSTATE = len(STATES)
SURFACES = ("elevator", "aileron", "rudder")
IX = {name: i for i, name in enumerate(STATES)}
I_ACT = 12      # first actuator position
I_RATE = 15     # first actuator rate

PARAMS = (
    "mass", "ixx", "iyy", "izz", "ixz", "area", "span", "chord", "gravity", "thrust",
    "CL0", "CLa", "CLq", "CLde", "CD0", "KD", "Cm0", "Cma", "Cmq", "Cmde",
    "CYb", "CYp", "CYr", "CYda", "CYdr", "Clb", "Clp", "Clr", "Clda", "Cldr",
    "Cnb", "Cnp", "Cnr", "Cnda", "Cndr",
    "effectiveness", "dx_cg", "roll_scale", "roll_control_scale", "aero_on",
    "act_wn", "act_zeta", "act_pos_max", "act_rate_max",
)
NPARAM = len(PARAMS)
IP = {name: i for i, name in enumerate(PARAMS)}

#: Auxiliary outputs of the derivative: air data and specific force at the CG (body axes).
AUX = ("alpha", "beta", "airspeed", "mach", "qbar", "fx", "fy", "fz", "altitude")
NAUX = len(AUX)

#: |theta| beyond which the Euler kinematics are too close to their singularity: the vehicle is lost.
THETA_LOST_RAD = np.radians(89.0)


def derivative(x: np.ndarray, u: np.ndarray, P: np.ndarray, aux: np.ndarray | None = None) -> np.ndarray:
    """State derivative of N vehicles.

    Parameters
    ----------
    x : (18, N) state, u : (3, N) surface commands (deg), P : (NPARAM, N) parameters.
    aux : optional (NAUX, N) array, filled with air data and specific force.

    Returns
    -------
    (18, N) derivative, in state units per second.
    """
    (m, ixx, iyy, izz, ixz, S, b, c, g, T,
     CL0, CLa, CLq, CLde, CD0, KD, Cm0, Cma, Cmq, Cmde,
     CYb, CYp, CYr, CYda, CYdr, Clb, Clp, Clr, Clda, Cldr,
     Cnb, Cnp, Cnr, Cnda, Cndr,
     lam, dx, sl, slc, aero_on, wn, zeta, pos_max, rate_max) = P
    vu, vv, vw = x[3], x[4], x[5]
    phi, theta, psi = x[6], x[7], x[8]
    p, q, r = x[9], x[10], x[11]
    de, da, dr = x[12], x[13], x[14]

    V2 = vu * vu + vv * vv + vw * vw
    V = np.sqrt(V2)
    alpha = np.arctan2(vw, vu)
    beta = np.arcsin(vv / V)
    altitude = -x[2]
    rho, a = density_and_sound(altitude)
    qbar = 0.5 * rho * V2 * aero_on
    qS = qbar * S
    half_v = 0.5 / V
    ph = p * b * half_v
    qh = q * c * half_v
    rh = r * b * half_v

    CL_af = CL0 + CLa * alpha + CLq * qh
    CL = CL_af + lam * (CLde * de)
    CD = CD0 + KD * (CL_af * CL_af)
    CY = CYb * beta + CYp * ph + CYr * rh + lam * (CYda * da + CYdr * dr)
    Cl = sl * (Clb * beta + Clp * ph + Clr * rh) + lam * (slc * (Clda * da + Cldr * dr))
    Cm = Cm0 + Cma * alpha + Cmq * qh + lam * (Cmde * de)
    Cn = Cnb * beta + Cnp * ph + Cnr * rh + lam * (Cnda * da + Cndr * dr)

    ca, sa = np.cos(alpha), np.sin(alpha)
    X = qS * (CL * sa - CD * ca)
    Y = qS * CY
    Z = -qS * (CL * ca + CD * sa)
    Lm = qS * b * Cl
    Mm = qS * c * Cm - dx * Z
    Nm = qS * b * Cn + dx * Y

    cph, sph = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cps, sps = np.cos(psi), np.sin(psi)
    fx = (X + T) / m
    fy = Y / m
    fz = Z / m

    dx_ = np.empty_like(x)
    # Navigation: NED velocity = R^T(phi, theta, psi) [u v w].
    dx_[0] = vu * (cth * cps) + vv * (sph * sth * cps - cph * sps) + vw * (cph * sth * cps + sph * sps)
    dx_[1] = vu * (cth * sps) + vv * (sph * sth * sps + cph * cps) + vw * (cph * sth * sps - sph * cps)
    dx_[2] = -vu * sth + vv * (sph * cth) + vw * (cph * cth)
    # Translation in body axes.
    dx_[3] = fx - g * sth + r * vv - q * vw
    dx_[4] = fy + g * (cth * sph) + p * vw - r * vu
    dx_[5] = fz + g * (cth * cph) + q * vu - p * vv
    # Euler kinematics (3-2-1).
    qs_rc = q * sph + r * cph
    dx_[6] = p + (sth / cth) * qs_rc
    dx_[7] = q * cph - r * sph
    dx_[8] = qs_rc / cth
    # Rotation: J w_dot = M - w x J w, J = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]].
    gam = ixx * izz - ixz * ixz
    dx_[9] = (izz * Lm + ixz * Nm + ixz * (ixx - iyy + izz) * (p * q) - (izz * (izz - iyy) + ixz * ixz) * (q * r)) / gam
    dx_[10] = (Mm + (izz - ixx) * (p * r) - ixz * (p * p - r * r)) / iyy
    dx_[11] = (ixz * Lm + ixx * Nm + (ixx * (ixx - iyy) + ixz * ixz) * (p * q)
               - ixz * (ixx - iyy + izz) * (q * r)) / gam
    # Actuators: rate-limited second order. The rate demand wn/(2 zeta) (cmd - pos) is limited, and the rate
    # follows it with time constant 1/(2 zeta wn): unlimited, this is pos'' = wn^2 (cmd - pos) - 2 zeta wn pos'.
    cmd = np.clip(u, -pos_max, pos_max)
    rate_dem = np.clip((wn / (2.0 * zeta)) * (cmd - x[12:15]), -rate_max, rate_max)
    dx_[12:15] = x[15:18]
    dx_[15:18] = (2.0 * zeta * wn) * (rate_dem - x[15:18])

    if aux is not None:
        aux[0] = alpha
        aux[1] = beta
        aux[2] = V
        aux[3] = V / a
        aux[4] = qbar
        aux[5] = fx
        aux[6] = fy
        aux[7] = fz
        aux[8] = altitude
    return dx_


def limit_actuators(x: np.ndarray, P: np.ndarray) -> None:
    """Hard stops, in place: a surface at a position limit stops there (its rate cannot push it further),
    and no rate exceeds the rate limit. Applied after every integration step."""
    pos_max, rate_max = P[IP["act_pos_max"]], P[IP["act_rate_max"]]
    pos = x[12:15]
    rate = x[15:18]
    hi = pos >= pos_max
    lo = pos <= -pos_max
    np.copyto(pos, np.broadcast_to(pos_max, pos.shape), where=hi)
    np.copyto(pos, np.broadcast_to(-pos_max, pos.shape), where=lo)
    np.copyto(rate, 0.0, where=(hi & (rate > 0.0)) | (lo & (rate < 0.0)))
    np.clip(rate, -rate_max, rate_max, out=rate)


def rk4_step(x: np.ndarray, u: np.ndarray, P: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step of length dt (s) with the command held; returns the new state."""
    k1 = derivative(x, u, P)
    k2 = derivative(x + (0.5 * dt) * k1, u, P)
    k3 = derivative(x + (0.5 * dt) * k2, u, P)
    k4 = derivative(x + dt * k3, u, P)
    xn = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    limit_actuators(xn, P)
    return xn


def lost(x: np.ndarray) -> np.ndarray:
    """Vehicles (bool, N) whose state left the model: non-finite, Euler singularity, or out of the atmosphere."""
    finite = np.all(np.isfinite(x), axis=0)
    alt = -x[2]
    with np.errstate(invalid="ignore"):
        return ~finite | (np.abs(x[7]) > THETA_LOST_RAD) | (alt < ALT_MIN_FT) | (alt > ALT_MAX_FT)
