"""US Standard Atmosphere 1976, 0 to 86 km geometric (0 to 84.852 km geopotential), in US units.

The seven layers of the 1976 standard are defined in SI by their geopotential base heights and lapse rates;
base temperatures and pressures follow from continuity, so this module computes them rather than copying
rounded tables. Inputs and outputs are US units: geometric altitude in ft, density in slug/ft^3, pressure in
lbf/ft^2, temperature in K, speed of sound in ft/s.

At 80,000 ft geometric: T 220.94 K, p 2801.5 Pa (58.51 psf), rho 8.571e-5 slug/ft^3, a 977.6 ft/s.
"""

from __future__ import annotations

import math

import numpy as np

FT = 0.3048                      # m per ft
SLUG_FT3 = 515.378818            # kg/m^3 per slug/ft^3
PSF = 47.880259                  # Pa per lbf/ft^2
G0_SI = 9.80665                  # m/s^2
R_EARTH_SI = 6356766.0           # m, the 1976 standard's effective Earth radius for geopotential height
R_STAR = 8.31432                 # J/(mol K), the 1976 standard's gas constant
M0 = 28.9644e-3                  # kg/mol, sea-level molar mass
GAMMA = 1.4
R_AIR = R_STAR / M0              # J/(kg K)
G_M_R = G0_SI * M0 / R_STAR      # K/m

#: Layer base geopotential heights (m) and lapse rates (K/m); the last entry is the top of the model.
H_BASE = (0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0)
H_TOP = 84852.0
LAPSE = (-0.0065, 0.0, 0.001, 0.0028, 0.0, -0.0028, -0.002)


def _bases() -> tuple[tuple[float, ...], tuple[float, ...]]:
    temps, press = [288.15], [101325.0]
    for i in range(len(H_BASE) - 1):
        dh = H_BASE[i + 1] - H_BASE[i]
        t0, p0, lapse = temps[-1], press[-1], LAPSE[i]
        t1 = t0 + lapse * dh
        p1 = p0 * math.exp(-G_M_R * dh / t0) if lapse == 0.0 else p0 * (t0 / t1) ** (G_M_R / lapse)
        temps.append(t1)
        press.append(p1)
    return tuple(temps), tuple(press)


T_BASE, P_BASE = _bases()
#: Geometric altitude range of the model, ft.
ALT_MIN_FT = 0.0
ALT_MAX_FT = H_TOP * R_EARTH_SI / (R_EARTH_SI - H_TOP) / FT


def atmosphere(altitude_ft: float) -> tuple[float, float, float, float]:
    """Standard atmosphere at a geometric altitude.

    Parameters
    ----------
    altitude_ft : float
        Geometric altitude, ft, within [0, ALT_MAX_FT] (about 282,000 ft).

    Returns
    -------
    (temperature K, pressure lbf/ft^2, density slug/ft^3, speed of sound ft/s)

    Raises
    ------
    ValueError
        If the altitude is outside the model.
    """
    if not ALT_MIN_FT <= altitude_ft <= ALT_MAX_FT:
        raise ValueError(f"altitude {altitude_ft:g} ft is outside the US 1976 atmosphere (0 to {ALT_MAX_FT:.0f} ft)")
    z = altitude_ft * FT
    h = R_EARTH_SI * z / (R_EARTH_SI + z)
    i = max(k for k in range(len(H_BASE)) if H_BASE[k] <= h)
    lapse, dh = LAPSE[i], h - H_BASE[i]
    t = T_BASE[i] + lapse * dh
    if lapse == 0.0:
        p = P_BASE[i] * math.exp(-G_M_R * dh / T_BASE[i])
    else:
        p = P_BASE[i] * (T_BASE[i] / t) ** (G_M_R / lapse)
    rho = p / (R_AIR * t)
    a = math.sqrt(GAMMA * R_AIR * t)
    return t, p / PSF, rho / SLUG_FT3, a / FT


def density_and_sound(altitude_ft: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised density (slug/ft^3) and speed of sound (ft/s) at geometric altitudes (ft).

    Altitudes outside the model are clipped to its range (the 6-DOF flags such a vehicle as lost); the
    arithmetic is the same, operation for operation, as the C kernel's ``ghv_atmosphere``.
    """
    z = np.clip(altitude_ft, ALT_MIN_FT, ALT_MAX_FT) * FT
    h = R_EARTH_SI * z / (R_EARTH_SI + z)
    i = np.searchsorted(np.asarray(H_BASE), h, side="right") - 1
    tb = np.asarray(T_BASE)[i]
    pb = np.asarray(P_BASE)[i]
    lapse = np.asarray(LAPSE)[i]
    dh = h - np.asarray(H_BASE)[i]
    t = tb + lapse * dh
    iso = lapse == 0.0
    safe = np.where(iso, 1.0, lapse)
    p = np.where(iso, pb * np.exp(-G_M_R * dh / tb), pb * (tb / t) ** (G_M_R / safe))
    rho = p / (R_AIR * t) / SLUG_FT3
    a = np.sqrt(GAMMA * R_AIR * t) / FT
    return rho, a
