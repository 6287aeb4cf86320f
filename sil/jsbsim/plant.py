"""A JSBSim aircraft as a plant of the SIL's flight core (sil.plant.interface.FlightPlant).

    from sil.jsbsim import JsbsimPlant
    plant = JsbsimPlant("f16", uncertainty={"effectiveness_elevator": 0.5, "cg_shift_ft": 0.5})
    trim = plant.trim(mach=0.6, altitude_ft=15000.0)   # sets the state; trim.commands_deg holds it
    plant.step(trim.commands_deg, 1.0 / 400.0)           # one JSBSim step at 400 Hz, commands held (deg)
    y = plant.sensors()                                  # dict of true measurements (sil.plant.CHANNELS)

The aircraft flown is a generated copy (aircraft.py) whose flight control passes the commands through
rate-limited actuators to the surfaces. JSBSim integrates at ``rate_hz`` (a whole multiple of the flight-code
rate; default 400 Hz, one step per frame) with Adams-Bashforth 2 for the rates and the positions (INTEGRATORS):
at 400 Hz its small-input responses match the linearisation (tests/test_jsbsim_linearize.py). The fuel is frozen
(mass and CG stay those of the trim for the whole run) and the engines run at the steady state of the throttle;
the gear is where JSBSim initialises it (down) unless ``retract_gear``. Two fresh plants given the same calls
give the same numbers bit for bit; a plant initialised again after flying starts from the same state to rounding
(docs/jsbsim-plant.md).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

from sil.plant.errors import VehicleLost
from sil.plant.interface import SURFACES, Truth

from . import aircraft as acft
from .quiet import quiet

#: JSBSim's integrator codes (FGPropagate): 3 = Adams-Bashforth 2, for the rates and the positions.
INTEGRATORS = {"rate/rotational": 3, "rate/translational": 3, "position/rotational": 3,
               "position/translational": 3}
INTEGRATOR_NAME = "Adams-Bashforth 2 (rates and positions)"
RATE_HZ = 400.0
#: Initial-condition offsets from trim a run may start with (the campaigns' dispersions).
INITIAL = ("phi_deg", "alpha_deg", "beta_deg", "p_deg_s", "q_deg_s", "r_deg_s")
RAD = math.pi / 180.0
#: Most evaluations of the derivatives per initialisation (the alpha-dot loop converges in a few).
ACC_ITERATIONS = 100
#: Beyond this pitch attitude the Euler angles the sensors report are singular: the vehicle is lost.
THETA_MAX_RAD = 89.0 * RAD
#: The initial condition of a run, in the order it is written to JSBSim.
IC_KEYS = ("ic/lat-geod-deg", "ic/long-gc-deg", "ic/h-sl-ft", "ic/phi-deg", "ic/theta-deg", "ic/psi-true-deg",
           "ic/u-fps", "ic/v-fps", "ic/w-fps",
           "ic/p-rad_sec", "ic/q-rad_sec", "ic/r-rad_sec")


@dataclass(frozen=True)
class JsbsimUncertainty:
    """The knobs of a JSBSim plant. Effectiveness multiplies the deflection the aerodynamics see (the overall
    one times the surface's own); the servo feedback stays the actuator's true position. The CG shift (ft,
    positive aft) moves every mass item of the aircraft together; the mass scale multiplies the empty weight
    and the empty aircraft's inertias (fuel and point masses unchanged)."""

    effectiveness: float = 1.0
    effectiveness_elevator: float = 1.0
    effectiveness_aileron: float = 1.0
    effectiveness_rudder: float = 1.0
    cg_shift_ft: float = 0.0
    mass_scale: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"uncertainty {f.name}: expected a finite number, got {v!r}")
            if f.name != "cg_shift_ft" and v <= 0.0:
                raise ValueError(f"uncertainty {f.name}: must be positive, got {v:g}")

    @classmethod
    def of(cls, value: "JsbsimUncertainty | Mapping[str, float] | None") -> "JsbsimUncertainty":
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        known = {f.name for f in fields(cls)}
        if not isinstance(value, Mapping):
            raise ValueError(f"uncertainty: a table of knobs is expected, got {type(value).__name__}")
        for k in value:
            if k not in known:
                raise ValueError(f"uncertainty: the JSBSim plant has no knob {k!r} (knobs: {', '.join(sorted(known))})")
        return cls(**{k: float(v) for k, v in value.items()})

    def surface(self, name: str) -> float:
        return self.effectiveness * getattr(self, f"effectiveness_{name}")

    def describe(self) -> str:
        parts = [f"{f.name} {getattr(self, f.name):g}" for f in fields(self) if getattr(self, f.name) != f.default]
        return ", ".join(parts) if parts else "nominal"


def default_cache_dir() -> Path:
    """Where generated aircraft copies go: ``jsbsim/`` of the per-user cache (generator/resources.py)."""
    from generator import resources

    return resources.cache_dir("jsbsim")


@dataclass
class TrimPoint:
    """A trimmed flight condition of a JSBSim plant (what trim() found, for the design file and the logs)."""

    kind: str                          # "jsbsim", "newton" or "frozen-point"
    mach: float
    altitude_ft: float
    gamma_deg: float
    airspeed_ft_s: float
    qbar_psf: float
    alpha_deg: float
    theta_deg: float
    surfaces_deg: tuple[float, float, float]
    throttle_cmd: float               # fcs/throttle-cmd-norm (every engine)
    residuals: dict[str, float]       # body accelerations left: udot vdot wdot (ft/s^2), pdot qdot rdot (rad/s^2)
    axial_ft_s2: float                # dV/dt left at trim (a frozen-point trim keeps it)
    note: str = ""
    ic: dict[str, float] = field(default_factory=dict)   # the JSBSim initial condition that reproduces it
    thrust_lbf: float = 0.0            # every engine's thrust at the trim, lbf

    def summary(self) -> str:
        worst = max(abs(v) for v in self.residuals.values())
        s = (f"{self.kind} trim at Mach {self.mach:g}, {self.altitude_ft:g} ft, gamma {self.gamma_deg:g} deg: "
             f"alpha {self.alpha_deg:.4f} deg, elevator {self.surfaces_deg[0]:.4f} deg, throttle "
             f"{self.throttle_cmd:.4f} (thrust {self.thrust_lbf:.0f} lbf), largest residual {worst:.1e}")
        if self.kind == "frozen-point":
            s += f", axial acceleration kept {self.axial_ft_s2:.3f} ft/s^2"
        return s + (f" ({self.note})" if self.note else "")


class JsbsimPlant:
    """One JSBSim aircraft, flown through the pass-through copy (see the module docstring)."""

    knobs = frozenset(("effectiveness", "effectiveness_elevator", "effectiveness_aileron", "effectiveness_rudder",
                       "cg_shift_ft", "mass_scale"))

    def __init__(self, aircraft: str = "f16", aircraft_dir: str | os.PathLike | None = None,
                 uncertainty: "JsbsimUncertainty | Mapping[str, float] | None" = None, rate_hz: float = RATE_HZ,
                 cache_dir: str | os.PathLike | None = None, fallback_limit_deg: float = 25.0,
                 fallback_rate_deg_s: float = 60.0, gamma_deg: float = 0.0, retract_gear: bool = False,
                 max_residual_g: float | None = None):
        import jsbsim

        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0.0):
            raise acft.AircraftError(f"rate_hz: expected a positive number, got {rate_hz!r}")
        try:
            self.uncertainty = JsbsimUncertainty.of(uncertainty)
        except ValueError as exc:
            raise acft.AircraftError(str(exc)) from None
        from .trim import MAX_RESIDUAL_G

        self.aircraft = aircraft
        self.gamma_deg = float(gamma_deg)
        self.max_residual_g = MAX_RESIDUAL_G if max_residual_g is None else max_residual_g
        if not (isinstance(self.max_residual_g, (int, float)) and math.isfinite(self.max_residual_g)
                and self.max_residual_g > 0.0):
            raise acft.AircraftError(f"max_residual_g: expected a positive number, got {max_residual_g!r}")
        if not isinstance(retract_gear, bool):
            raise acft.AircraftError(f"retract_gear: expected true or false, got {retract_gear!r}")
        self.aircraft_dir = None if aircraft_dir is None else str(aircraft_dir)
        self.copy = acft.build(aircraft, default_cache_dir() if cache_dir is None else cache_dir, aircraft_dir,
                               acft.Knobs(cg_shift_ft=self.uncertainty.cg_shift_ft,
                                          mass_scale=self.uncertainty.mass_scale),
                               fallback_limit_deg, fallback_rate_deg_s)
        if retract_gear and not self.copy.gear_retractable:
            raise acft.AircraftError(f"aircraft {aircraft!r}: retract_gear, but its gear is not retractable")
        # JSBSim initialises every gear down, and so does the plant unless told (docs/jsbsim-plant.md: on the
        # F-16 at Mach 0.6, 15,000 ft the gear's drag is almost half the drag; the design axes barely move).
        self.retract_gear = retract_gear
        self.model = f"jsbsim:{aircraft}"
        self.surfaces = {s.name: s for s in self.copy.surfaces}
        # the travel per side (the design file's min and max) and, for the FCU, its larger side
        self.surface_limits_deg = tuple((self.surfaces[n].position_min_deg, self.surfaces[n].position_max_deg)
                                        for n in SURFACES)
        self.limits_deg = tuple(self.surfaces[n].position_limit_deg for n in SURFACES)
        self.rate_limits_deg_s = tuple(self.surfaces[n].rate_limit_deg_s for n in SURFACES)
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        with quiet():
            jsbsim.FGJSBBase().debug_lvl = 0
            fdm = jsbsim.FGFDMExec(self.copy.root_dir)
            fdm.set_debug_level(0)
            fdm.set_aircraft_path(self.copy.aircraft_path)
            fdm.set_dt(self.dt_s)      # before loading: the flight-control components keep the step they load with
            try:
                loaded = fdm.load_model(aircraft)
            except jsbsim.BaseError as exc:
                raise acft.AircraftError(f"aircraft {aircraft!r}: JSBSim cannot load it: "
                                         f"{' '.join(str(exc).split())}") from None
            if not loaded:
                raise acft.AircraftError(f"aircraft {aircraft!r}: JSBSim could not load the generated copy in "
                                         f"{self.copy.aircraft_path}")
        self.fdm = fdm
        for k, v in INTEGRATORS.items():
            fdm[f"simulation/integrator/{k}"] = v
        fdm.set_dt(self.dt_s)
        self.n_engines = fdm.get_propulsion().get_num_engines()
        pm = fdm.get_property_manager()

        def node(path: str):
            got = pm.get_node(path, False)
            if got is None:
                raise acft.AircraftError(f"aircraft {aircraft!r}: the property {path} the plant reads is missing "
                                         "in the copy")
            return got

        for n in SURFACES:
            fdm[f"fcs/crm/{n}-effectiveness"] = self.uncertainty.surface(n)
        self._cmd = [node(f"fcs/crm/{n}-cmd-deg") for n in SURFACES]
        self._pos = [node(f"fcs/crm/{n}-pos-deg") for n in SURFACES]
        names = ("velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec", "attitude/phi-rad",
                 "attitude/theta-rad", "attitude/psi-rad", "forces/fbx-total-lbs", "forces/fby-total-lbs",
                 "forces/fbz-total-lbs", "inertia/mass-slugs", "aero/alpha-rad", "aero/beta-rad", "velocities/mach",
                 "aero/qbar-psf", "velocities/vt-fps", "position/h-sl-ft", "velocities/u-fps", "velocities/v-fps",
                 "velocities/w-fps")
        self._nodes = [node(p) for p in names]
        self._acc = [node(f"accelerations/{a}") for a in ("udot-ft_sec2", "vdot-ft_sec2", "wdot-ft_sec2",
                                                          "pdot-rad_sec2", "qdot-rad_sec2", "rdot-rad_sec2")]
        self._prev_pos = [0.0, 0.0, 0.0]
        self._rate = (0.0, 0.0, 0.0)
        self.t_s = 0.0
        self.trim_point: TrimPoint | None = None

    # -- set-up ---------------------------------------------------------------------------------------------
    def trim(self, mach: float, altitude_ft: float, gamma_deg: float | None = None):
        """Trim at the flight condition (trim.trim: JSBSim's own, else Newton, else frozen-point), set the state
        to it and reset the time to 0. Raises sil.plant.TrimError (one line) where no trim exists, or where it
        leaves more than the plant's ``max_residual_g`` unbalanced. ``gamma_deg``: the flight-path angle
        (default: the plant's own, given when it was built; level unless said)."""
        from sil.plant.interface import Trim

        from .trim import trim

        tp = trim(self, mach, altitude_ft, self.gamma_deg if gamma_deg is None else gamma_deg,
                  self.max_residual_g)
        self.trim_point = tp
        self.set_initial({})
        return Trim(commands_deg=tp.surfaces_deg, alpha_rad=tp.alpha_deg * RAD, summary=tp.summary())

    def set_initial(self, offsets: Mapping[str, float]) -> None:
        """Start from the trim with offsets (INITIAL: phi, alpha, beta in deg, p, q, r in deg/s; alpha and beta
        keep the airspeed and theta), the surfaces at their trim positions, time 0."""
        if self.trim_point is None:
            raise RuntimeError("set_initial needs a trim first")
        for k in offsets:
            if k not in INITIAL:
                raise ValueError(f"initial condition: unknown offset {k!r} (offsets: {', '.join(INITIAL)})")
        ic = dict(self.trim_point.ic)
        u, v, w = ic["ic/u-fps"], ic["ic/v-fps"], ic["ic/w-fps"]
        V = math.sqrt(u * u + v * v + w * w)
        alpha = math.atan2(w, u) + offsets.get("alpha_deg", 0.0) * RAD
        beta = math.asin(v / V) + offsets.get("beta_deg", 0.0) * RAD
        ic["ic/u-fps"] = V * math.cos(alpha) * math.cos(beta)
        ic["ic/v-fps"] = V * math.sin(beta)
        ic["ic/w-fps"] = V * math.sin(alpha) * math.cos(beta)
        ic["ic/phi-deg"] += offsets.get("phi_deg", 0.0)
        for axis in "pqr":
            ic[f"ic/{axis}-rad_sec"] = offsets.get(f"{axis}_deg_s", 0.0) * RAD
        self.apply_ic(ic, self.trim_point.surfaces_deg, self.trim_point.throttle_cmd)
        self.t_s = 0.0

    def apply_ic(self, ic: Mapping[str, float], surfaces_deg, throttle_cmd: float) -> None:
        """Initialise JSBSim at the condition ``ic`` (every ic/ property of IC_KEYS, in that order: the attitude
        before the body velocities, which then keep alpha and beta), the actuators at ``surfaces_deg`` and the
        engines running steadily at ``throttle_cmd``."""
        import jsbsim

        fdm = self.fdm
        for n, (name, pos) in enumerate(zip(SURFACES, surfaces_deg)):
            self._cmd[n].set_double_value(float(pos))
            for p in acft.NORM_COMMANDS[name]:
                fdm[p] = 0.0
        for i in range(self.n_engines):
            fdm[f"fcs/throttle-cmd-norm[{i}]"] = throttle_cmd
        if self.retract_gear:                  # JSBSim initialises the gear down (gear/gear-pos-norm = 1)
            fdm["gear/gear-cmd-norm"] = 0.0
            fdm["gear/gear-pos-norm"] = 0.0
        for k in IC_KEYS:                      # attitude before the body velocities, which keep alpha, beta
            fdm[k] = ic[k]
        with quiet():
            try:
                fdm.run_ic()
            except jsbsim.BaseError as exc:
                raise acft.AircraftError(f"aircraft {self.aircraft!r}: JSBSim cannot initialise it: "
                                         f"{' '.join(str(exc).split())}") from None
            # Start the engines, then bring them to the steady state of the throttle (starting sets a turbine's
            # spool to 100 %): one run in trim mode and JSBSim's steady-state search, without integrating.
            fdm["propulsion/set-running"] = -1
            fdm.suspend_integration()
            fdm.set_trim_status(True)
            fdm.run()
            fdm.get_propulsion().get_steady_state()
            fdm.set_trim_status(False)
            # The derivatives at the state, with the engines as they now are. JSBSim's aerodynamics read the
            # alpha-dot and beta-dot of the previous evaluation (C_L_alpha-dot, C_m_alpha-dot terms): repeat
            # until the accelerations no longer change, which solves that implicit loop (FGLinearization does
            # the same); without such terms one repeat suffices.
            last = None
            for _ in range(ACC_ITERATIONS):
                fdm.run()
                acc = [n.get_double_value() for n in self._acc]
                if last is not None and all(abs(a - b) <= 1e-13 * (1.0 + abs(b)) for a, b in zip(acc, last)):
                    break
                last = acc
            fdm.resume_integration()
        fdm.set_dt(self.dt_s)                  # FGLinearization leaves the step at 0: always restore it
        fdm["propulsion/fuel_freeze"] = 1
        self._prev_pos = [p.get_double_value() for p in self._pos]
        self._rate = (0.0, 0.0, 0.0)

    # -- simulation -----------------------------------------------------------------------------------------
    def step(self, u_cmd_deg, dt_s: float | None = None) -> None:
        """Advance by ``dt_s`` (a whole number of JSBSim steps; default one) holding the surface commands
        ``u_cmd_deg`` = (elevator, aileron, rudder), deg. Raises VehicleLost when the state leaves the model
        (non-finite, below sea level, |theta| > 89 deg)."""
        n = 1 if dt_s is None else self._substeps(dt_s)
        e, a, r = u_cmd_deg
        if not (math.isfinite(e) and math.isfinite(a) and math.isfinite(r)):
            raise ValueError(f"surface commands must be finite, got {tuple(u_cmd_deg)!r}")
        c = self._cmd
        c[0].set_double_value(e)
        c[1].set_double_value(a)
        c[2].set_double_value(r)
        run = self.fdm.run
        pos = self._pos
        prev = self._prev_pos
        h_node, th_node = self._nodes[15], self._nodes[4]
        for k in range(n):
            if k == n - 1 and n > 1:       # the surface rate is that of the last step
                prev = [pos[0].get_double_value(), pos[1].get_double_value(), pos[2].get_double_value()]
            run()
            self.t_s += self.dt_s
            h = h_node.get_double_value()
            th = th_node.get_double_value()
            if not (h > 0.0 and abs(th) <= THETA_MAX_RAD):     # also false for a NaN
                raise VehicleLost(f"vehicle lost at t = {self.t_s:.4f} s: state left the model (altitude "
                                  f"{h:.0f} ft, theta {th / RAD:.1f} deg, or non-finite)", self.t_s)
        now = [pos[0].get_double_value(), pos[1].get_double_value(), pos[2].get_double_value()]
        rate = self.rate_hz
        self._rate = ((now[0] - prev[0]) * rate, (now[1] - prev[1]) * rate, (now[2] - prev[2]) * rate)
        self._prev_pos = now

    def _substeps(self, dt_s: float) -> int:
        k = round(dt_s / self.dt_s)
        if k < 1 or not math.isclose(k * self.dt_s, dt_s, rel_tol=1e-9, abs_tol=0.0):
            raise ValueError(f"dt_s = {dt_s:g} s is not a whole multiple of the plant step {self.dt_s:g} s")
        return k

    def sensors(self) -> dict[str, float]:
        """True (noise-free) measurements of every channel of sil.plant.sensors.CHANNELS (rad, rad/s,
        ft/s^2 specific force at the CG without gravity, ft, surfaces deg)."""
        (p, q, r, phi, theta, psi, fx, fy, fz, m, alpha, beta, mach, qbar, vt, h) = [
            n.get_double_value() for n in self._nodes[:16]]
        e, a, rd = [n.get_double_value() for n in self._pos]
        return {"p": p, "q": q, "r": r, "phi": _wrap(phi), "theta": theta, "psi": _wrap(psi),
                "ax": fx / m, "ay": fy / m, "az": fz / m, "alpha": alpha, "beta": beta, "mach": mach,
                "qbar": qbar, "airspeed": vt, "altitude": h, "elevator": e, "aileron": a, "rudder": rd}

    def truth(self) -> Truth:
        n = self._nodes
        phi, theta, psi = n[3].get_double_value(), n[4].get_double_value(), n[5].get_double_value()
        p, q, r = n[0].get_double_value(), n[1].get_double_value(), n[2].get_double_value()
        alpha, beta = n[10].get_double_value(), n[11].get_double_value()
        uvw = (n[16].get_double_value(), n[17].get_double_value(), n[18].get_double_value())
        pos = self._pos
        s = (pos[0].get_double_value(), pos[1].get_double_value(), pos[2].get_double_value())
        # A sum of finite values of these sizes is finite; a NaN or an infinity anywhere makes it non-finite.
        finite = math.isfinite(phi + theta + psi + p + q + r + alpha + beta + s[0] + s[1] + s[2])
        return Truth(phi=phi, theta=theta, psi=psi, p=p, q=q, r=r, alpha=alpha, beta=beta, surface_deg=s,
                     surface_rate_deg_s=self._rate, velocity_body_ft_s=uvw, finite=finite)

    def linearize(self) -> dict:
        """The design axes' (A_p, B_p) about the last trim (sil.jsbsim.linearize: central differences, checked
        against FGLinearization there); see sil.plant.interface."""
        from sil.plant.linearize import AXES

        from .linearize import axis_matrices, linearize

        lin = linearize(self)
        return {axis: axis_matrices(lin.A, lin.B, axis) for axis in AXES}

    def describe(self) -> list[str]:
        """How the plant is built, one line each (for the design file and the docs)."""
        lines = [f"JSBSim {_version()} aircraft {self.aircraft!r}"
                 + (f" from {self.aircraft_dir}" if self.aircraft_dir else " (installed with jsbsim)")
                 + f", pass-through copy in {self.copy.aircraft_path}",
                 f"integration: {self.rate_hz:g} Hz, {INTEGRATOR_NAME}; fuel frozen; knobs: "
                 f"{self.uncertainty.describe()}"]
        for s in self.copy.surfaces:
            driven = ", ".join(p for p, _ in (*s.aero_properties, *s.norm_properties))
            lines.append(f"{s.name}: drives {driven}; travel {s.travel} from {s.position_source}; rate "
                         f"{s.rate_limit_deg_s:.4g} deg/s from {s.rate_source}")
        if self.copy.held_at_zero:
            lines.append(f"held at 0 (clean configuration): {', '.join(self.copy.held_at_zero)}")
        if self.copy.removed:
            lines.append(f"bypassed: {', '.join(self.copy.removed)}")
        return lines


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _version() -> str:
    import jsbsim

    return jsbsim.__version__
