"""Aerodynamic coefficients of the GHV, calibrated to the Appendix of Wiese et al. (2014).

The coefficient tables of the GHV are not public. This model keeps the standard build-up, with coefficients
that are linear in the incidence angles, the nondimensional rates and the surface deflections (surfaces in
deg), and a parabolic drag polar:

    C_L = C_L0 + C_La alpha + C_Lq q^ + lambda C_Lde de          (stability axes)
    C_D = C_D0 + K_D (C_L0 + C_La alpha + C_Lq q^)^2              (surface drag neglected)
    C_Y = C_Yb beta + C_Yp p^ + C_Yr r^ + lambda (C_Yda da + C_Ydr dr)
    C_l = s_l (C_lb beta + C_lp p^ + C_lr r^) + lambda s_lc (C_lda da + C_ldr dr)
    C_m = C_m0 + C_ma alpha + C_mq q^ + lambda C_mde de
    C_n = C_nb beta + C_np p^ + C_nr r^ + lambda (C_nda da + C_ndr dr)

with p^ = p b / (2V), q^ = q c / (2V), r^ = r b / (2V), lambda the control-effectiveness knob and s_l, s_lc
the rolling-moment knobs (uncertainty.py). Lift and drag act in stability axes, side force along body y,
moments about the nominal CG (the moment reference point). The model's nonlinearity is that of the rigid body:
kinematics, gravity, axes, dynamic pressure and Mach varying with speed and altitude, actuator limits.

:func:`calibrate` solves, in closed form, for the coefficients that make the linearisation of the 6-DOF at the
paper's trim (Mach 6, 80,000 ft, alpha = theta = -0.59 deg, elevator 7.8 deg) equal to the Appendix A_p, B_p of
both axes (the lateral phi row excepted: rigid-body kinematics stand). The relations (derivation in
docs/ghv-model.md, "Calibration"), with m V / (qbar S) written k_F:

    A_lon[0,0] = -(qbar S C_La + T cos a0) / (m V)   A_lon[0,1] = 1 - qbar S c C_Lq / (2 m V^2)
    A_lat[0,1] = sin a0 + Y_p / (m V)              A_lat[0,2] = -cos a0 + Y_r / (m V)
    A_lat[0,3] = g cos theta0 / V                  (sets the apparent gravity g of the flat-Earth model)

and the moment rows through the inertia matrix. The Appendix values are kept here (not read from a design
file) so that the plant stays the paper's vehicle whatever design file a user flies; a test checks that they
are the values of vehicles/ghv_m6_80kft.toml.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .atmosphere import atmosphere
from .vehicle import Calibration, MassGeometry

#: Appendix of Wiese et al. (2014), as printed. States [alpha, q], input elevator (deg).
APPENDIX_LON_A = ((-0.2398, 1.0000), (4.5689, -0.1189))
APPENDIX_LON_B = ((-0.0001,), (-0.18561,))
#: States [beta, p, r, phi], inputs [aileron, rudder] (deg).
APPENDIX_LAT_A = ((-0.0699, -0.0105, -1.0000, 0.0053),
                  (-1331.0, -2.0308, -0.0076, 0.0),
                  (1.9465, -0.0016, -0.0533, 0.0),
                  (-0.0002, 0.8536, 0.0, 0.0))
APPENDIX_LAT_B = ((0.0, 0.0002), (-8.1073, 10.4560), (0.0320, -0.2884), (0.0, 0.0))


@dataclass(frozen=True)
class Coefficients:
    """Nondimensional coefficients: per rad of angle, per unit of nondimensional rate, per deg of surface."""

    CL0: float
    CLa: float
    CLq: float
    CLde: float
    CD0: float
    KD: float
    Cm0: float
    Cma: float
    Cmq: float
    Cmde: float
    CYb: float
    CYp: float
    CYr: float
    CYda: float
    CYdr: float
    Clb: float
    Clp: float
    Clr: float
    Clda: float
    Cldr: float
    Cnb: float
    Cnp: float
    Cnr: float
    Cnda: float
    Cndr: float

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class CalibratedAero:
    """The coefficients, the apparent gravity and the trim they were calibrated at."""

    coefficients: Coefficients
    gravity_ft_s2: float     # apparent gravity of the flat-Earth model, from A_lat[0,3]
    speed_ft_s: float
    qbar_psf: float
    thrust_lbf: float        # trim thrust at the calibration point


def calibrate(mg: MassGeometry | None = None, cal: Calibration | None = None) -> CalibratedAero:
    """Coefficients that reproduce the Appendix A_p, B_p at the paper's trim (closed form, see module doc);
    ``mg`` and ``cal`` default to the paper's mass and geometry and calibration point."""
    mg = MassGeometry() if mg is None else mg
    cal = Calibration() if cal is None else cal
    _, _, rho, a = atmosphere(cal.altitude_ft)
    V = cal.mach * a
    qbar = 0.5 * rho * V * V
    m, S, b, c = mg.mass_slug, mg.area_ft2, mg.span_ft, mg.chord_ft
    qS = qbar * S
    kF = m * V / qS                      # (m V) / (qbar S): force coefficient per unit of Appendix entry
    a0 = math.radians(cal.alpha_deg)
    de0 = cal.elevator_deg
    Alo, Blo, Ala, Bla = APPENDIX_LON_A, APPENDIX_LON_B, APPENDIX_LAT_A, APPENDIX_LAT_B

    # Apparent gravity from the beta row's phi entry: d(beta_dot)/d(phi) = g cos(theta0) / V.
    g = Ala[0][3] * V / math.cos(a0)

    # Longitudinal. C_Lq from A_lon[0,1] (= 1 exactly in the Appendix, so C_Lq = 0).
    CLq = (1.0 - Alo[0][1]) * kF * 2.0 * V / c
    CLde = -Blo[0][0] * kF
    # Trim forces (gamma = 0): T cos a0 = qbar S C_D and qbar S C_L + T sin a0 = m g, with C_D from the
    # airframe part of C_L; a fixed point that converges at once because sin a0 is small.
    T = 0.0
    for _ in range(100):
        CL = (m * g - T * math.sin(a0)) / qS
        CL_af = CL - CLde * de0
        T_new = qS * (cal.cd0 + cal.kd * CL_af * CL_af) / math.cos(a0)
        if T_new == T:
            break
        T = T_new
    CLa = (-Alo[0][0] * m * V - T * math.cos(a0)) / qS
    CL0 = CL_af - CLa * a0

    Iyy = mg.iyy_slug_ft2
    kM = Iyy / (qS * c)
    Cma = Alo[1][0] * kM
    Cmq = Alo[1][1] * kM * 2.0 * V / c
    Cmde = Blo[1][0] * kM
    Cm0 = -(Cma * a0 + Cmde * de0)

    # Lateral: beta row (side force), then the rolling and yawing moments through the inertia matrix:
    # [p_dot; r_dot] = J^-1 [L; N] with J = [[Ixx, -Ixz], [-Ixz, Izz]], so [L; N] = J [p_dot row; r_dot row].
    CYb = Ala[0][0] * kF
    CYp = (Ala[0][1] - math.sin(a0)) * kF * 2.0 * V / b
    CYr = (Ala[0][2] + math.cos(a0)) * kF * 2.0 * V / b
    CYda = Bla[0][0] * kF
    CYdr = Bla[0][1] * kF
    Ixx, Izz, Ixz = mg.ixx_slug_ft2, mg.izz_slug_ft2, mg.ixz_slug_ft2
    L_row = ([Ixx * Ala[1][j] - Ixz * Ala[2][j] for j in range(3)]
             + [Ixx * Bla[1][j] - Ixz * Bla[2][j] for j in range(2)])
    N_row = ([Izz * Ala[2][j] - Ixz * Ala[1][j] for j in range(3)]
             + [Izz * Bla[2][j] - Ixz * Bla[1][j] for j in range(2)])
    qSb = qS * b
    rate = 2.0 * V / b
    Clb, Clp, Clr = L_row[0] / qSb, L_row[1] / qSb * rate, L_row[2] / qSb * rate
    Clda, Cldr = L_row[3] / qSb, L_row[4] / qSb
    Cnb, Cnp, Cnr = N_row[0] / qSb, N_row[1] / qSb * rate, N_row[2] / qSb * rate
    Cnda, Cndr = N_row[3] / qSb, N_row[4] / qSb

    coeffs = Coefficients(CL0=CL0, CLa=CLa, CLq=CLq, CLde=CLde, CD0=cal.cd0, KD=cal.kd,
                          Cm0=Cm0, Cma=Cma, Cmq=Cmq, Cmde=Cmde,
                          CYb=CYb, CYp=CYp, CYr=CYr, CYda=CYda, CYdr=CYdr,
                          Clb=Clb, Clp=Clp, Clr=Clr, Clda=Clda, Cldr=Cldr,
                          Cnb=Cnb, Cnp=Cnp, Cnr=Cnr, Cnda=Cnda, Cndr=Cndr)
    return CalibratedAero(coefficients=coeffs, gravity_ft_s2=g, speed_ft_s=V, qbar_psf=qbar, thrust_lbf=T)
