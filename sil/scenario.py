"""Scenario files: what a SIL run flies, as data (``scenarios/*.toml``).

A scenario names the flight (duration), the plant (uncertainty knobs, initial condition), the flight computer
(adaptation on or off at start, which trim it works about), the set-points the ground station sends and when,
and what "diverged" means. Nothing of it is code: the harness loop only executes what the file says.

Schema (every key is checked; an unknown key is an error, a typo must not fall back to a default)::

    schema = 1
    name = "c_uncertain_adaptive"        # output directory build/sil/<name>/
    description = "..."
    duration_s = 10.0                    # > 0
    [plant]                              # the plant is the design's (sil/plantspec.py): model, aircraft and
                                         #   aircraft_dir restate it, and a scenario naming another is refused
    model = "ghv"                        # "ghv" (the GHV 6-DOF of sil/plant) or "jsbsim"; without it the design's
                                         #   (the GHV where the design names none)
    aircraft = "f16"                     # jsbsim: an aircraft of the jsbsim package, or of aircraft_dir
    aircraft_dir = "../aircraft"         # jsbsim: a folder of the user's own aircraft (relative to the file)
    mach = 0.65                          # optional: fly off the design's condition (default: the design's
    altitude_ft = 12000.0                #   [condition], from the manifest)
    effectiveness = 0.6                  # control effectiveness factor (1: nominal), (0, 1]
    effectiveness_elevator = 1.0         # per surface, on top of effectiveness (jsbsim), (0, 1]
    effectiveness_aileron = 1.0
    effectiveness_rudder = 1.0
    cg_shift_ft = 1.6                    # CG shift aft, ft
    mass_scale = 1.0                     # mass (and inertias) scale (jsbsim), [0.5, 2]
    cl_scale = 0.1                       # rolling-moment coefficient scale (airframe terms, ghv), (0, 1]
    cl_scale_controls = false            # also scale the control rolling terms (ghv)
    input_delay_ms = 7.5                 # transport delay of the surface commands on their way to the plant, ms,
                                         #   [0, 1000], a whole number of flight-code periods (checked when the
                                         #   flight starts: the period is the manifest's); 0: none

A knob the plant does not implement, set away from its nominal value, is an error before anything is built
(sil.plantspec.decide), never a silent nominal flight.
    [fcu]
    adapt = true                         # adaptive laws on (Theta evolves) or baseline only (Theta = 0)
    trim = "nominal"                     # trim the FCU works about: "nominal" vehicle or "plant" (engaged at
                                         # the trim of the vehicle actually flown)
    [[setpoint]]                         # sent over the ground link at t_s (sorted, first at 0)
    t_s = 0.0
    phi_deg = 45.0
    q_deg_s = 0.0
    [diverged]
    abs_alpha_deg = 20.0                 # |alpha| beyond: diverged, the run stops
    abs_beta_deg = 10.0
    nonfinite = true                     # a non-finite plant state: diverged (cannot be switched off)
    [metrics]
    settle_band_pct = 5.0                # settling band around the final roll command, % of the step
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from generator import tomlio
from generator.errors import CrmgenError


class ScenarioError(CrmgenError, ValueError):
    """A scenario file is malformed; the message starts with the file and the key."""


@dataclass(frozen=True)
class Setpoint:
    t_s: float
    phi_deg: float
    q_deg_s: float


@dataclass(frozen=True)
class Scenario:
    path: str
    name: str
    description: str
    duration_s: float
    effectiveness: float
    cg_shift_ft: float
    cl_scale: float
    cl_scale_controls: bool
    adapt: bool
    trim: str
    setpoints: tuple[Setpoint, ...]
    abs_alpha_deg: float
    abs_beta_deg: float
    settle_band_pct: float
    plant_model: str | None = None       # None: the design's plant (the GHV where the design names none)
    aircraft: str | None = None
    aircraft_dir: str | None = None
    effectiveness_elevator: float = 1.0
    effectiveness_aileron: float = 1.0
    effectiveness_rudder: float = 1.0
    mass_scale: float = 1.0
    mach: float | None = None            # None: the design's flight condition
    altitude_ft: float | None = None
    input_delay_ms: float = 0.0          # transport delay of the surface commands reaching the plant

    def input_delay_samples(self, period_us: int) -> int:
        """The input delay in whole flight-code periods of ``period_us``.

        Raises ScenarioError when the delay is not a whole number of periods."""
        n = int(round(self.input_delay_ms * 1e3 / period_us))
        if abs(n * period_us - self.input_delay_ms * 1e3) > 1e-6:
            raise _fail(self.path, "plant.input_delay_ms", f"{self.input_delay_ms:g} ms is not a whole number of "
                        f"the flight code's {period_us * 1e-3:g} ms periods")
        return n

    @property
    def uncertain(self) -> bool:
        return bool(self.knobs())

    def knobs(self) -> dict[str, float | bool]:
        """The uncertainty knobs set away from the nominal vehicle (names of sil.plant.interface.KNOBS)."""
        return {k: getattr(self, k) for k, nominal in _KNOBS.items() if getattr(self, k) != nominal}


_TOP = {"schema", "name", "description", "duration_s", "plant", "fcu", "setpoint", "diverged", "metrics"}
_KNOBS = {"effectiveness": 1.0, "effectiveness_elevator": 1.0, "effectiveness_aileron": 1.0,
          "effectiveness_rudder": 1.0, "cg_shift_ft": 0.0, "mass_scale": 1.0, "cl_scale": 1.0,
          "cl_scale_controls": False}
_ABSENT = object()   # default of an optional key without a value of its own
_PLANT = {"model": _ABSENT, "aircraft": "", "aircraft_dir": "", "mach": _ABSENT, "altitude_ft": _ABSENT,
          "input_delay_ms": 0.0, **_KNOBS}
#: The largest input delay a scenario may state, ms.
MAX_INPUT_DELAY_MS = 1000.0
PLANTS = ("ghv", "jsbsim")
_FCU = {"adapt": None, "trim": "nominal"}
_DIVERGED = {"abs_alpha_deg": None, "abs_beta_deg": None, "nonfinite": True}
_METRICS = {"settle_band_pct": 5.0}
_SETPOINT = {"t_s", "phi_deg", "q_deg_s"}
TRIMS = ("nominal", "plant")


def _fail(path: str, key: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{path}: {key}: {msg}")


def _table(doc: dict, key: str, spec: dict, path: str) -> dict:
    t = doc.get(key, {})
    if not isinstance(t, dict):
        raise _fail(path, key, "expected a table")
    for k in sorted(t):
        if k not in spec:
            raise _fail(path, f"{key}.{k}", f"unknown key (known: {', '.join(sorted(spec))})")
    out = {}
    for k, default in spec.items():
        if k not in t:
            if default is None:
                raise _fail(path, f"{key}.{k}", "missing")
            out[k] = default
        else:
            out[k] = t[k]
    return out


def _num(v: Any, path: str, key: str, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _fail(path, key, f"expected a number, got {type(v).__name__} {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise _fail(path, key, f"must be finite, got {v!r}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise _fail(path, key, f"must be {'>' if lo_open else '>='} {lo:g}, got {x:g}")
    if hi is not None and x > hi:
        raise _fail(path, key, f"must be <= {hi:g}, got {x:g}")
    return x


def _bool(v: Any, path: str, key: str) -> bool:
    if not isinstance(v, bool):
        raise _fail(path, key, f"expected true or false, got {v!r}")
    return v


def load(path: str | Path) -> Scenario:
    """Load and validate one scenario file.

    Raises
    ------
    ScenarioError
        Unreadable file, TOML syntax, unknown or missing key, wrong type or out-of-range value, naming the key.
    """
    p = str(path)
    doc = tomlio.read(p, ScenarioError, "scenario file")
    tomlio.check_top(p, doc, _TOP, ScenarioError)
    for k in ("name", "duration_s"):
        if k not in doc:
            raise _fail(p, k, "missing")
    name = doc["name"]
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise _fail(p, "name", f"expected a name of letters, digits, '_' or '-', got {name!r}")
    desc = doc.get("description", "")
    if not isinstance(desc, str):
        raise _fail(p, "description", "expected a string")
    duration = _num(doc["duration_s"], p, "duration_s", lo=0.0, lo_open=True, hi=3600.0)

    plant = _table(doc, "plant", _PLANT, p)
    model = None if plant["model"] is _ABSENT else plant["model"]
    if model is not None and model not in PLANTS:
        raise _fail(p, "plant.model", f"expected one of {', '.join(PLANTS)}, got {model!r}")
    aircraft = aircraft_dir = None
    for k in ("aircraft", "aircraft_dir"):
        if not isinstance(plant[k], str):
            raise _fail(p, f"plant.{k}", f"expected a string, got {plant[k]!r}")
    if model == "jsbsim":
        aircraft = plant["aircraft"]
        if not aircraft:
            raise _fail(p, "plant.aircraft", "missing (the JSBSim aircraft to fly, e.g. \"f16\")")
        if plant["aircraft_dir"]:
            aircraft_dir = str((Path(p).parent / plant["aircraft_dir"]).resolve())
            if not Path(aircraft_dir).is_dir():
                raise _fail(p, "plant.aircraft_dir", f"no folder {aircraft_dir}")
    else:
        for k in ("aircraft", "aircraft_dir"):
            if plant[k]:
                raise _fail(p, f"plant.{k}", f"only for model = \"jsbsim\" "
                                             f"({'model is ' + repr(model) if model else 'no model given'})")
    eff = _num(plant["effectiveness"], p, "plant.effectiveness", lo=0.0, lo_open=True, hi=1.0)
    eff_s = {s: _num(plant[f"effectiveness_{s}"], p, f"plant.effectiveness_{s}", lo=0.0, lo_open=True, hi=1.0)
             for s in ("elevator", "aileron", "rudder")}
    cg = _num(plant["cg_shift_ft"], p, "plant.cg_shift_ft", lo=-5.0, hi=5.0)
    mass = _num(plant["mass_scale"], p, "plant.mass_scale", lo=0.5, hi=2.0)
    cl = _num(plant["cl_scale"], p, "plant.cl_scale", lo=0.0, lo_open=True, hi=1.0)
    mach = None if plant["mach"] is _ABSENT else _num(plant["mach"], p, "plant.mach", lo=0.0, lo_open=True, hi=30.0)
    alt = (None if plant["altitude_ft"] is _ABSENT else
           _num(plant["altitude_ft"], p, "plant.altitude_ft", lo=-1000.0, hi=300000.0))
    clc = _bool(plant["cl_scale_controls"], p, "plant.cl_scale_controls")
    delay = _num(plant["input_delay_ms"], p, "plant.input_delay_ms", lo=0.0, hi=MAX_INPUT_DELAY_MS)

    fcu = _table(doc, "fcu", _FCU, p)
    adapt = _bool(fcu["adapt"], p, "fcu.adapt")
    if fcu["trim"] not in TRIMS:
        raise _fail(p, "fcu.trim", f"expected one of {', '.join(TRIMS)}, got {fcu['trim']!r}")

    sps = doc.get("setpoint")
    if not isinstance(sps, list) or not sps:
        raise _fail(p, "setpoint", "expected at least one [[setpoint]] table")
    setpoints = []
    for i, sp in enumerate(sps):
        key = f"setpoint[{i}]"
        if not isinstance(sp, dict):
            raise _fail(p, key, "expected a table")
        for k in sorted(sp):
            if k not in _SETPOINT:
                raise _fail(p, f"{key}.{k}", f"unknown key (known: {', '.join(sorted(_SETPOINT))})")
        for k in sorted(_SETPOINT):
            if k not in sp:
                raise _fail(p, f"{key}.{k}", "missing")
        t = _num(sp["t_s"], p, f"{key}.t_s", lo=0.0, hi=duration)
        if setpoints and t <= setpoints[-1].t_s:
            raise _fail(p, f"{key}.t_s", f"set-points must be in increasing time, {t:g} after "
                        f"{setpoints[-1].t_s:g}")
        if not setpoints and t != 0.0:
            raise _fail(p, f"{key}.t_s", "the first set-point must be at 0 (the FCU needs one to start)")
        setpoints.append(Setpoint(t, _num(sp["phi_deg"], p, f"{key}.phi_deg", lo=-180.0, hi=180.0),
                                  _num(sp["q_deg_s"], p, f"{key}.q_deg_s", lo=-360.0, hi=360.0)))

    div = _table(doc, "diverged", _DIVERGED, p)
    a = _num(div["abs_alpha_deg"], p, "diverged.abs_alpha_deg", lo=0.0, lo_open=True, hi=90.0)
    b = _num(div["abs_beta_deg"], p, "diverged.abs_beta_deg", lo=0.0, lo_open=True, hi=90.0)
    if div["nonfinite"] is not True:
        raise _fail(p, "diverged.nonfinite", "a non-finite state always ends the run; only true is accepted")
    met = _table(doc, "metrics", _METRICS, p)
    band = _num(met["settle_band_pct"], p, "metrics.settle_band_pct", lo=0.0, lo_open=True, hi=100.0)
    return Scenario(path=p, name=name, description=desc, duration_s=duration, effectiveness=eff,
                    cg_shift_ft=cg, cl_scale=cl, cl_scale_controls=clc, adapt=adapt, trim=fcu["trim"],
                    setpoints=tuple(setpoints), abs_alpha_deg=a, abs_beta_deg=b, settle_band_pct=band,
                    plant_model=model, aircraft=aircraft, aircraft_dir=aircraft_dir,
                    effectiveness_elevator=eff_s["elevator"], effectiveness_aileron=eff_s["aileron"],
                    effectiveness_rudder=eff_s["rudder"], mass_scale=mass, mach=mach, altitude_ft=alt,
                    input_delay_ms=delay)
