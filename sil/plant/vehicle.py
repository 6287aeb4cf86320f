"""Mass, geometry and inertia of the GHV, and the flight condition the aerodynamics are calibrated at.

Every value here is either sourced or assumed; the reasoning for each assumed value is in ONE place,
docs/ghv-model.md ("Mass, geometry, inertia"). Units: slug, ft, slug ft^2, lbf, deg where named.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Standard gravity, ft/s^2 (used only to turn lbm into slug).
G0_FT_S2 = 32.174


@dataclass(frozen=True)
class MassGeometry:
    """Rigid-body data of the vehicle. See docs/ghv-model.md for the source or reasoning of each value."""

    mass_slug: float = 1220.3 / G0_FT_S2  # sourced: gross mass 1220.3 lbm (Wiese's thesis) = 37.93 slug
    length_ft: float = 14.66              # sourced
    span_ft: float = 4.883                # sourced
    area_ft2: float = 41.97               # derived: 3x-scale variant's 11.70 m^2 scaled to this vehicle
    chord_ft: float = 41.97 / 4.883       # assumed: S / b = 8.595 ft (the moment reference length of pitch)
    ixx_slug_ft2: float = 6.0             # assumed (docs/ghv-model.md)
    iyy_slug_ft2: float = 1200.0          # assumed (docs/ghv-model.md): decides whether the CG shift trims
    izz_slug_ft2: float = 1200.0          # assumed: slender body, Izz = Iyy
    ixz_slug_ft2: float = 0.0             # assumed: body axes are principal


@dataclass(frozen=True)
class Calibration:
    """Where the aerodynamics are calibrated: the paper's trim (Section V; docs/paper.md, Units)."""

    mach: float = 6.0
    altitude_ft: float = 80000.0
    alpha_deg: float = -0.59              # trim alpha = theta (level flight)
    elevator_deg: float = 7.8             # trim elevator
    cd0: float = 0.008                    # assumed zero-lift drag (docs/ghv-model.md); only the speed mode sees it
    kd: float = 1.0                       # assumed drag due to lift, C_D = cd0 + kd * C_L_airframe^2
