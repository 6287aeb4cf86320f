"""Scenario files: what a SIL run flies, as data (``scenarios/*.toml``).

A scenario names the flight (duration), the plant (uncertainty knobs, initial condition), the flight computer
(adaptation on or off at start, which trim it works about), the set-points the ground station sends and when,
and what "diverged" means. Nothing of it is code: the harness loop only executes what the file says.

The schema is sil/schema/scenario.py (every key is checked; an unknown key is an error, a typo must not
fall back to a default); docs/schema/scenario.schema.json is its JSON Schema, for editors. An example::

    schema = 1
    name = "c_uncertain_adaptive"        # output directory build/sil/<name>/
    description = "..."
    duration_s = 10.0
    [plant]
    effectiveness = 0.6                  # control effectiveness factor (1: nominal), (0, 1]
    cg_shift_ft = 1.6                    # CG shift aft, ft
    cl_scale = 0.1                       # rolling-moment coefficient scale (airframe terms, ghv), (0, 1]
    [fcu]
    adapt = true                         # adaptive laws on (Theta evolves) or baseline only (Theta = 0)
    trim = "nominal"                     # "nominal" vehicle or "plant" (engaged at the trim actually flown)
    [[setpoint]]                         # sent over the ground link at t_s (sorted, first at 0)
    t_s = 0.0
    phi_deg = 45.0
    q_deg_s = 0.0
    [diverged]
    abs_alpha_deg = 20.0                 # |alpha| beyond: diverged, the run stops
    abs_beta_deg = 10.0
    [metrics]
    settle_band_pct = 5.0                # settling band around the final roll command, % of the step

A knob the plant does not implement, set away from its nominal value, is an error before anything is built
(sil.plantspec.decide), never a silent nominal flight.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from generator import tomlio
from generator.errors import CrmgenError
from generator.schema.common import validate

from .schema import scenario as schema
from .schema.scenario import MAX_INPUT_DELAY_MS, PLANTS, TRIMS

__all__ = ["MAX_INPUT_DELAY_MS", "PLANTS", "TRIMS", "Scenario", "ScenarioError", "Setpoint", "load"]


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


_KNOBS = {"effectiveness": 1.0, "effectiveness_elevator": 1.0, "effectiveness_aileron": 1.0,
          "effectiveness_rudder": 1.0, "cg_shift_ft": 0.0, "mass_scale": 1.0, "cl_scale": 1.0,
          "cl_scale_controls": False}


def _fail(path: str, key: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{path}: {key}: {msg}")


def load(path: str | Path) -> Scenario:
    """Load and validate one scenario file.

    Raises
    ------
    ScenarioError
        Unreadable file, TOML syntax, unknown or missing key, wrong type or out-of-range value, naming the key.
    """
    p = str(path)
    doc = validate(schema.Scenario, tomlio.read(p, ScenarioError, "scenario file"), p, ScenarioError)
    plant = doc.plant
    aircraft = aircraft_dir = None
    if plant.model == "jsbsim":
        aircraft = plant.aircraft
        if plant.aircraft_dir:
            aircraft_dir = str((Path(p).parent / plant.aircraft_dir).resolve())
            if not Path(aircraft_dir).is_dir():
                raise _fail(p, "plant.aircraft_dir", f"no folder {aircraft_dir}")
    return Scenario(path=p, name=doc.name, description=doc.description, duration_s=doc.duration_s,
                    effectiveness=plant.effectiveness, cg_shift_ft=plant.cg_shift_ft, cl_scale=plant.cl_scale,
                    cl_scale_controls=plant.cl_scale_controls, adapt=doc.fcu.adapt, trim=doc.fcu.trim,
                    setpoints=tuple(Setpoint(sp.t_s, sp.phi_deg, sp.q_deg_s) for sp in doc.setpoint),
                    abs_alpha_deg=doc.diverged.abs_alpha_deg, abs_beta_deg=doc.diverged.abs_beta_deg,
                    settle_band_pct=doc.metrics.settle_band_pct, plant_model=plant.model, aircraft=aircraft,
                    aircraft_dir=aircraft_dir, effectiveness_elevator=plant.effectiveness_elevator,
                    effectiveness_aileron=plant.effectiveness_aileron, effectiveness_rudder=plant.effectiveness_rudder,
                    mass_scale=plant.mass_scale, mach=plant.mach, altitude_ft=plant.altitude_ft,
                    input_delay_ms=plant.input_delay_ms)
