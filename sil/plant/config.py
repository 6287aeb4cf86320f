"""Plant configuration and the parameter vector the dynamics read."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .actuators import Actuators
from .aero import CalibratedAero, calibrate
from .sixdof import IP, NPARAM
from .uncertainty import Uncertainty
from .vehicle import Calibration, MassGeometry

#: Plant integration rate, Hz: 5 RK4 steps per 400 Hz flight-code frame. The actuator poles
#: (|s| = 150 rad/s) then sit at |s dt| = 0.075, where RK4's local error is about 2e-8 of the state, and the
#: rate limiter and stops switch on a 0.5 ms grid; 1,000 Hz would not divide the 400 Hz frame.
RATE_HZ = 2000.0


@dataclass(frozen=True)
class PlantConfig:
    """Everything that defines one simulated vehicle, except its state.

    ``gravity_ft_s2`` None uses the apparent gravity the calibration derives (docs/ghv-model.md);
    ``aero_on`` False removes all aerodynamic forces and moments (invariant checks).
    """

    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    mass_geometry: MassGeometry = field(default_factory=MassGeometry)
    calibration: Calibration = field(default_factory=Calibration)
    actuators: Actuators = field(default_factory=Actuators)
    rate_hz: float = RATE_HZ
    gravity_ft_s2: float | None = None
    aero_on: bool = True

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    def aero(self) -> CalibratedAero:
        return _calibrated(self.mass_geometry, self.calibration)

    def params(self, thrust_lbf: float) -> np.ndarray:
        """The parameter vector (NPARAM,) of this vehicle with the given thrust."""
        cal = self.aero()
        mg, act, unc = self.mass_geometry, self.actuators, self.uncertainty
        P = np.zeros(NPARAM)
        values = dict(mass=mg.mass_slug, ixx=mg.ixx_slug_ft2, iyy=mg.iyy_slug_ft2, izz=mg.izz_slug_ft2,
                      ixz=mg.ixz_slug_ft2, area=mg.area_ft2, span=mg.span_ft, chord=mg.chord_ft,
                      gravity=cal.gravity_ft_s2 if self.gravity_ft_s2 is None else self.gravity_ft_s2,
                      thrust=thrust_lbf, effectiveness=unc.effectiveness, dx_cg=unc.cg_shift_ft,
                      roll_scale=unc.roll_scale, roll_control_scale=unc.roll_control_scale,
                      aero_on=1.0 if self.aero_on else 0.0, act_wn=act.wn_rad_s, act_zeta=act.zeta,
                      act_pos_max=act.pos_max_deg, act_rate_max=act.rate_max_deg_s,
                      **cal.coefficients.as_dict())
        for name, value in values.items():
            P[IP[name]] = value
        return P


_CACHE: dict[tuple[MassGeometry, Calibration], CalibratedAero] = {}


def _calibrated(mg: MassGeometry, cal: Calibration) -> CalibratedAero:
    key = (mg, cal)
    if key not in _CACHE:
        _CACHE[key] = calibrate(mg, cal)
    return _CACHE[key]
