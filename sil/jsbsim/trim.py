"""Trim of a JSBSim plant at a flight condition: straight, wings level, at the flight-path angle gamma.

Three kinds, tried in this order (TrimPoint.kind says which was found):

1. ``jsbsim``: JSBSim's own full trim (``simulation/do_simple_trim = 1``), engines started, fuel frozen. It moves
   the surfaces through JSBSim's normalised command and trim properties, which the pass-through copy adds to the
   flight code's command; the result is folded into the command (deg). Accepted where its residuals are below
   ACCEPT.
2. ``newton``: where JSBSim's trim fails (it does for some bundled aircraft at high Mach), a damped Newton
   iteration on [alpha (deg), elevator (deg)] for [alpha-dot V, q-dot] = 0 at theta = alpha + gamma (each
   evaluation a JSBSim initialisation with the engines at their steady state; forward-difference Jacobian),
   nested in a bracketed root (Brent) on the throttle for dV/dt = 0: thrust rises with the throttle, and a
   Newton step on the throttle itself fails where thrust is flat in it (a turbine near idle).
3. ``frozen-point``: where thrust cannot balance drag (dV/dt has one sign over the throttle's whole range: a
   rocket at its minimum throttle, an engine off, a glider), the throttle is held at the bound nearer to a
   balance and alpha and elevator trim lift and pitch alone; the axial acceleration dV/dt is kept and stated
   (the way flight control is designed along accelerating trajectories).

No trim (alpha beyond ALPHA_MAX_DEG, an elevator beyond its travel, no convergence, or a trim that leaves more
than MAX_RESIDUAL_G of translational acceleration unbalanced: a frozen-point trim's axial acceleration too) is a
TrimError of one line naming the condition. The trim point states the thrust the engines give there (and, for a
frozen-point trim, at both ends of the throttle, or that the engines give none and why).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from sil.plant.errors import TrimError

from .quiet import quiet

#: Largest residual accepted from JSBSim's own trim: ft/s^2 for the body accelerations, rad/s^2 for the rates.
ACCEPT = (1e-2, 1e-3)
#: Newton: converged when |dV/dt| and |alpha-dot V| < 1e-6 ft/s^2 and |q-dot| < 1e-8 rad/s^2 (dV/dt: the
#: throttle's root, to its tolerance).
NEWTON_TOL = (1e-6, 1e-6, 1e-8)
ALPHA_MAX_DEG = 30.0
RAD = math.pi / 180.0
G_FT_S2 = 32.174
#: The largest translational acceleration a trim may leave unbalanced by default, g (the magnitude of the body
#: accelerations at trim: the axial one a frozen-point trim keeps, and what the others leave): beyond it the
#: condition is one the aircraft passes through within seconds, not one to design about. The X-15 at Mach 4,
#: 70,000 ft, its rocket without propellant, keeps 0.76 g; the c172p at Mach 0.9 would keep 4 g.
MAX_RESIDUAL_G = 1.0
#: A roll or yaw acceleration a trim leaves that takes more than this share of the aileron's or rudder's travel
#: to balance is said (a Newton trim keeps the wings level with both centred; a propeller's torque is left).
LATERAL_SHARE_WARN = 0.1


def level_ic(plant, mach: float, altitude_ft: float, gamma_deg: float, alpha_deg: float) -> dict[str, float]:
    """The initial condition of straight flight at Mach, altitude, gamma and alpha (wings level, beta 0)."""
    V = airspeed(plant, mach, altitude_ft)
    a = alpha_deg * RAD
    return {"ic/lat-geod-deg": 0.0, "ic/long-gc-deg": 0.0, "ic/h-sl-ft": altitude_ft, "ic/phi-deg": 0.0,
            "ic/theta-deg": alpha_deg + gamma_deg,
            "ic/psi-true-deg": 0.0, "ic/u-fps": V * math.cos(a), "ic/v-fps": 0.0, "ic/w-fps": V * math.sin(a),
            "ic/p-rad_sec": 0.0, "ic/q-rad_sec": 0.0, "ic/r-rad_sec": 0.0}


def current_ic(plant) -> dict[str, float]:
    """The initial condition of the plant's current state (JSBSim's full trim also sets beta and phi)."""
    f = plant.fdm
    return {"ic/lat-geod-deg": 0.0, "ic/long-gc-deg": 0.0, "ic/h-sl-ft": f["position/h-sl-ft"],
            "ic/phi-deg": f["attitude/phi-deg"], "ic/theta-deg": f["attitude/theta-deg"],
            "ic/psi-true-deg": f["attitude/psi-deg"], "ic/u-fps": f["velocities/u-fps"],
            "ic/v-fps": f["velocities/v-fps"], "ic/w-fps": f["velocities/w-fps"],
            "ic/p-rad_sec": f["velocities/p-rad_sec"], "ic/q-rad_sec": f["velocities/q-rad_sec"],
            "ic/r-rad_sec": f["velocities/r-rad_sec"]}


def airspeed(plant, mach: float, altitude_ft: float) -> float:
    fdm = plant.fdm
    fdm["ic/h-sl-ft"] = altitude_ft
    fdm["ic/mach"] = mach
    return float(fdm["ic/vt-fps"])


def accelerations(plant) -> dict[str, float]:
    """The body accelerations at the current (just initialised) state."""
    f = plant.fdm
    return {"udot": f["accelerations/udot-ft_sec2"], "vdot": f["accelerations/vdot-ft_sec2"],
            "wdot": f["accelerations/wdot-ft_sec2"], "pdot": f["accelerations/pdot-rad_sec2"],
            "qdot": f["accelerations/qdot-rad_sec2"], "rdot": f["accelerations/rdot-rad_sec2"]}


def _wind_residual(plant, acc: dict[str, float]) -> tuple[float, float, float]:
    """dV/dt (ft/s^2), alpha-dot V (ft/s^2) and q-dot (rad/s^2) from the body accelerations."""
    f = plant.fdm
    u, v, w = f["velocities/u-fps"], f["velocities/v-fps"], f["velocities/w-fps"]
    V = math.sqrt(u * u + v * v + w * w)
    vdot = (u * acc["udot"] + v * acc["vdot"] + w * acc["wdot"]) / V
    adot_v = (u * acc["wdot"] - w * acc["udot"]) / math.hypot(u, w) * V / math.hypot(u, w)
    return vdot, adot_v, acc["qdot"]


def trim(plant, mach: float, altitude_ft: float, gamma_deg: float = 0.0, max_residual_g: float = MAX_RESIDUAL_G):
    """The trim (module docstring), refused where it leaves more than ``max_residual_g`` of translational
    acceleration unbalanced (a TrimError naming the acceleration and the bound)."""
    if not (isinstance(max_residual_g, (int, float)) and math.isfinite(max_residual_g) and max_residual_g > 0.0):
        raise TrimError(f"trim: max_residual_g must be a positive number, got {max_residual_g!r}")
    tp = _trim(plant, mach, altitude_ft, gamma_deg)
    r = tp.residuals
    acc = math.sqrt(r["udot"] ** 2 + r["vdot"] ** 2 + r["wdot"] ** 2)
    if acc > max_residual_g * G_FT_S2:
        what = (f"keeps {tp.axial_ft_s2:+.1f} ft/s^2 along the flight path ({tp.note.split('; ', 1)[-1]})"
                if tp.kind == "frozen-point" else f"leaves udot {r['udot']:+.3g}, vdot {r['vdot']:+.3g}, wdot "
                                                 f"{r['wdot']:+.3g} ft/s^2")
        raise TrimError(f"no trim at Mach {mach:g}, {altitude_ft:g} ft, gamma {gamma_deg:g} deg: the {tp.kind} trim "
                        f"{what}: {acc / G_FT_S2:.2f} g unbalanced, beyond the {max_residual_g:g} g a trim may "
                        f"leave (--max-residual-g)")
    return tp


def thrust_lbf(plant) -> float:
    """The thrust of every engine at the current state, lbf."""
    return float(sum(plant.fdm[f"propulsion/engine[{i}]/thrust-lbs"] for i in range(plant.n_engines)))


def empty_tanks(plant) -> list[int]:
    """The tanks that hold nothing (an engine they feed gives no thrust)."""
    pm = plant.fdm.get_property_manager()
    out, i = [], 0
    while (node := pm.get_node(f"propulsion/tank[{i}]/contents-lbs", False)) is not None:
        if node.get_double_value() <= 0.0:
            out.append(i)
        i += 1
    return out


def _trim(plant, mach: float, altitude_ft: float, gamma_deg: float = 0.0):
    from .plant import TrimPoint

    for name, v in (("mach", mach), ("altitude_ft", altitude_ft), ("gamma_deg", gamma_deg)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise TrimError(f"trim: {name} must be a finite number, got {v!r}")
    if mach <= 0.0:
        raise TrimError(f"trim: mach must be positive, got {mach:g}")
    if not 0.0 < altitude_ft < 250000.0:
        raise TrimError(f"trim: altitude_ft must lie in (0, 250000) ft, got {altitude_ft:g}")
    if abs(gamma_deg) >= 60.0:
        raise TrimError(f"trim: gamma_deg must lie within +-60 deg, got {gamma_deg:g}")
    where = f"Mach {mach:g}, {altitude_ft:g} ft, gamma {gamma_deg:g} deg"
    limits = plant.surface_limits_deg      # (min, max) per surface, deg

    def point(kind, alpha_deg, surfaces, throttle, note="", ic=None):
        ic = level_ic(plant, mach, altitude_ft, gamma_deg, alpha_deg) if ic is None else ic
        plant.apply_ic(ic, surfaces, throttle)
        acc = accelerations(plant)
        vdot = _wind_residual(plant, acc)[0]
        f = plant.fdm
        return TrimPoint(kind=kind, mach=mach, altitude_ft=altitude_ft, gamma_deg=gamma_deg,
                         airspeed_ft_s=float(f["velocities/vt-fps"]), qbar_psf=float(f["aero/qbar-psf"]),
                         alpha_deg=float(f["aero/alpha-deg"]), theta_deg=float(f["attitude/theta-deg"]),
                         surfaces_deg=tuple(float(s) for s in surfaces), throttle_cmd=float(throttle),
                         residuals=acc, axial_ft_s2=float(vdot), note=note, ic=ic, thrust_lbf=thrust_lbf(plant))

    # 1. JSBSim's own trim.
    failed = _jsbsim_trim(plant, mach, altitude_ft, gamma_deg)
    jsbsim_tp = None          # JSBSim's trim where it returned with residuals above ACCEPT
    if failed is None:
        f = plant.fdm
        alpha_deg = float(f["aero/alpha-deg"])
        surfaces = tuple(float(f[f"fcs/crm/{n}-demand-deg"]) for n in ("elevator", "aileron", "rudder"))
        throttle = float(f["fcs/throttle-cmd-norm[0]"])
        tp = point("jsbsim", alpha_deg, surfaces, throttle, ic=current_ic(plant))
        if all(abs(tp.residuals[k]) < ACCEPT[0] for k in ("udot", "vdot", "wdot")) and \
                all(abs(tp.residuals[k]) < ACCEPT[1] for k in ("pdot", "qdot", "rdot")) and \
                all(_inside(s, lim) for s, lim in zip(tp.surfaces_deg, limits)):
            return tp
        failed = (f"its residuals {_worst(tp):.1e} exceed the accepted {ACCEPT[0]:g} ft/s^2, {ACCEPT[1]:g} "
                  f"rad/s^2 or a surface is at its limit")
        if all(_inside(s, lim) for s, lim in zip(tp.surfaces_deg, limits)):
            jsbsim_tp = tp

    # 2. Newton on alpha, elevator, throttle; 3. frozen-point where the throttle leaves [0, 1].
    def residual(z, throttle):
        alpha_deg, elev = float(z[0]), float(z[1])
        plant.apply_ic(level_ic(plant, mach, altitude_ft, gamma_deg, alpha_deg), (elev, 0.0, 0.0), throttle)
        return np.array(_wind_residual(plant, accelerations(plant)))

    state = {"z": np.array([2.0, 0.0])}
    thrust: dict[float, float] = {}        # lbf at the throttles tried

    def lift_pitch(throttle: float) -> float:
        """Trim alpha and elevator for alpha-dot V = q-dot = 0 at this throttle; return dV/dt there."""
        z, ok, why = _newton(lambda zz: residual(zz, throttle)[1:], state["z"], limits[0])
        if not ok:
            raise TrimError(f"no trim at {where}: {why}")
        state["z"] = z
        vdot = float(residual(z, throttle)[0])
        thrust[throttle] = thrust_lbf(plant)
        return vdot

    kind, note = "newton", f"JSBSim's own trim failed: {failed}"
    try:
        lo, hi = lift_pitch(0.0), lift_pitch(1.0)
    except TrimError as exc:
        if jsbsim_tp is None:
            raise
        return _kept(jsbsim_tp, f"the Newton trim found none ({exc})")
    if (lo > 0.0) == (hi > 0.0) and lo != 0.0 and hi != 0.0:
        # Thrust cannot balance drag: hold the throttle at the bound nearer to a balance (the smaller |dV/dt|: a
        # windmilling propeller drags more at full throttle), trim lift and pitch alone.
        throttle = 0.0 if abs(lo) < abs(hi) else 1.0
        kind = "frozen-point"
        t_lo, t_hi = thrust[0.0], thrust[1.0]
        if t_lo == t_hi == 0.0:
            empty = empty_tanks(plant)
            why = f"tanks {', '.join(map(str, empty))} empty" if empty else "not running"
            engines = f"the engines give no thrust at any throttle ({why}), the throttle command left at {throttle:g}"
        else:
            engines = (f"thrust {t_lo:.0f} lbf at the minimum throttle, {t_hi:.0f} at the maximum; throttle held at "
                       f"its {'minimum' if throttle == 0.0 else 'maximum'}")
        note += (f"; thrust cannot balance drag (dV/dt {lo:+.3g} ft/s^2 at the minimum throttle, {hi:+.3g} at "
                 f"the maximum; {engines}), lift and pitch trimmed alone")
    else:
        # dV/dt changes sign over the throttle's range: a bracketed root.
        throttle = brentq(lift_pitch, 0.0, 1.0, xtol=1e-12, rtol=4 * np.finfo(float).eps, maxiter=100)
    lift_pitch(throttle)
    z = state["z"]
    tp = point(kind, float(z[0]), (float(z[1]), 0.0, 0.0), float(throttle), note)
    if jsbsim_tp is not None and _worst(jsbsim_tp) <= _worst(tp):
        # The Newton trim is longitudinal (wings level, aileron and rudder centred): where the aircraft is not
        # symmetric (a propeller's torque and slipstream), JSBSim's full trim can be the better of the two.
        return _kept(jsbsim_tp, f"the Newton trim (longitudinal only) left {_worst(tp):.1e}")
    return tp


def _inside(s: float, limits: tuple[float, float]) -> bool:
    """A trim surface position off its stops (0, where the design's travel must include it, is always in)."""
    return limits[0] < s < limits[1] or s == 0.0


def _worst(tp) -> float:
    return max(abs(v) for v in tp.residuals.values())


def _kept(tp, why: str):
    """JSBSim's trim, kept although its residuals exceed ACCEPT, and why."""
    from dataclasses import replace

    return replace(tp, note=f"kept although its residuals {_worst(tp):.1e} exceed the accepted {ACCEPT[0]:g} "
                            f"ft/s^2, {ACCEPT[1]:g} rad/s^2: {why}")


def _jsbsim_trim(plant, mach, altitude_ft, gamma_deg) -> str | None:
    """Run JSBSim's full trim from a level start; None on success, else why it failed."""
    import jsbsim

    f = plant.fdm
    ic = level_ic(plant, mach, altitude_ft, gamma_deg, 2.0)
    plant.apply_ic(ic, (0.0, 0.0, 0.0), 0.5)
    f["ic/gamma-deg"] = gamma_deg
    try:
        with quiet():
            f["simulation/do_simple_trim"] = 1
    except jsbsim.TrimFailureError as exc:
        return f"JSBSim: {str(exc).strip() or 'Trim Failed'}"
    return None


def _newton(residual, z0, elev_limit, iterations=40):
    """Damped Newton on z = [alpha deg, elevator deg] for residual(z) = [alpha-dot V, q-dot] = 0 (forward-
    difference Jacobian), the elevator inside ``elev_limit`` (min, max deg). Returns (z, converged, why-not)."""
    z = np.array(z0, dtype=float)
    tol = np.array(NEWTON_TOL[1:])
    steps = np.array([1e-4, 1e-4])
    r = residual(z)
    for _ in range(iterations):
        if np.all(np.abs(r) < tol):
            return z, True, ""
        J = np.empty((2, 2))
        for k in range(2):
            zz = z.copy()
            zz[k] += steps[k]
            J[:, k] = (residual(zz) - r) / steps[k]
        try:
            dz = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return z, False, "the trim Jacobian is singular (a control without authority)"
        lam = 1.0
        while True:
            zn = z + lam * dz
            rn = residual(zn)
            if np.linalg.norm(rn / tol) < np.linalg.norm(r / tol) or lam < 1e-3:
                break
            lam *= 0.5
        z, r = zn, rn
        if abs(z[0]) > ALPHA_MAX_DEG:
            return z, False, f"alpha would exceed {ALPHA_MAX_DEG:g} deg"
        if not elev_limit[0] <= z[1] <= elev_limit[1]:
            return z, False, (f"beyond the pitch control's authority: the elevator would need {z[1]:.1f} deg, "
                              f"its travel is {elev_limit[0]:+.4g}/{elev_limit[1]:+.4g} deg")
    if np.all(np.abs(r) < tol):
        return z, True, ""
    return z, False, f"the Newton iteration did not converge (residual {np.abs(r).max():.2e})"
