"""The scenario file's schema (``scenarios/*.toml``): what a SIL run flies, as data.

A scenario names the flight (duration), the plant (uncertainty knobs, initial condition), the flight computer
(adaptation on or off at start, which trim it works about), the set-points the ground station sends and when,
and what "diverged" means. The plant is the design's (sil/plantspec.py): ``model``, ``aircraft`` and
``aircraft_dir`` restate it, and a scenario naming another is refused when it is flown.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from generator.schema.common import Schema, fail

SCHEMA_VERSION = 1
#: The largest input delay a scenario may state, ms.
MAX_INPUT_DELAY_MS = 1000.0
PLANTS = ("ghv", "jsbsim")
TRIMS = ("nominal", "plant")


def file_name(v: str) -> str:
    """A name of letters, digits, '_' or '-' (an output directory)."""
    if not v or not all(c.isalnum() or c in "_-" for c in v):
        raise fail(f"expected a name of letters, digits, '_' or '-', got {v!r}")
    return v


def version(v: int) -> int:
    if v != SCHEMA_VERSION:
        raise fail(f"expected {SCHEMA_VERSION}, got {v!r}")
    return v


Version = Annotated[int, Field(alias="schema", json_schema_extra={"const": SCHEMA_VERSION})]


class Named(Schema):
    """What a scenario, fault scenario and campaign file start with: the schema version and a name."""

    schema_: Version
    """The schema version, 1."""
    name: str
    """Letters, digits, '_' or '-'."""

    @field_validator("schema_")
    @classmethod
    def _version(cls, v: int) -> int:
        return version(v)

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        return file_name(v)


class Plant(Schema):
    """The plant flown and its uncertainty knobs. A knob the plant does not implement, set away from its nominal
    value, is an error before anything is built (sil.plantspec.decide), never a silent nominal flight."""

    model: Literal["ghv", "jsbsim"] | None = None
    """"ghv" (the GHV 6-DOF of sil/plant) or "jsbsim"; without it the design's (the GHV where the design names
    none)."""
    aircraft: str | None = None
    """jsbsim: an aircraft of the jsbsim package, or of aircraft_dir."""
    aircraft_dir: str | None = None
    """jsbsim: a folder of the user's own aircraft (relative to the file)."""
    mach: float | None = Field(None, gt=0.0, le=30.0)
    """Fly off the design's condition: Mach number (default: the design's [condition])."""
    altitude_ft: float | None = Field(None, ge=-1000.0, le=300000.0)
    """Fly off the design's condition: altitude, ft (default: the design's [condition])."""
    input_delay_ms: float = Field(0.0, ge=0.0, le=MAX_INPUT_DELAY_MS)
    """Transport delay of the surface commands on their way to the plant, ms, a whole number of flight-code
    periods (checked when the flight starts: the period is the manifest's); 0: none."""
    effectiveness: float = Field(1.0, gt=0.0, le=1.0)
    """Control effectiveness factor (1: nominal)."""
    effectiveness_elevator: float = Field(1.0, gt=0.0, le=1.0)
    """Elevator effectiveness, on top of effectiveness (jsbsim)."""
    effectiveness_aileron: float = Field(1.0, gt=0.0, le=1.0)
    """Aileron effectiveness, on top of effectiveness (jsbsim)."""
    effectiveness_rudder: float = Field(1.0, gt=0.0, le=1.0)
    """Rudder effectiveness, on top of effectiveness (jsbsim)."""
    cg_shift_ft: float = Field(0.0, ge=-5.0, le=5.0)
    """CG shift aft, ft."""
    mass_scale: float = Field(1.0, ge=0.5, le=2.0)
    """Mass (and inertias) scale (jsbsim)."""
    cl_scale: float = Field(1.0, gt=0.0, le=1.0)
    """Rolling-moment coefficient scale (airframe terms, ghv)."""
    cl_scale_controls: bool = False
    """Also scale the control rolling terms (ghv)."""

    @model_validator(mode="after")
    def _aircraft(self) -> "Plant":
        if self.model == "jsbsim":
            if not self.aircraft:
                raise fail("missing (the JSBSim aircraft to fly, e.g. \"f16\")", key="aircraft")
        else:
            for k in ("aircraft", "aircraft_dir"):
                if getattr(self, k):
                    raise fail(f"only for model = \"jsbsim\" "
                               f"({'model is ' + repr(self.model) if self.model else 'no model given'})", key=k)
        return self


class Fcu(Schema):
    """The flight computer's set-up at start."""

    adapt: bool
    """Adaptive laws on (Theta evolves) or baseline only (Theta = 0)."""
    trim: Literal["nominal", "plant"] = "nominal"
    """Trim the FCU works about: the "nominal" vehicle's, or the "plant"'s (engaged at the trim of the vehicle
    actually flown)."""


class Setpoint(Schema):
    """A set-point sent over the ground link at t_s (sorted, the first at 0)."""

    t_s: float = Field(ge=0.0)
    """Time it is sent, s (within the duration)."""
    phi_deg: float = Field(ge=-180.0, le=180.0)
    """Roll-angle command, deg."""
    q_deg_s: float = Field(ge=-360.0, le=360.0)
    """Pitch-rate command, deg/s."""


class Diverged(Schema):
    """What ends the run as diverged."""

    abs_alpha_deg: float = Field(gt=0.0, le=90.0)
    """|alpha| beyond this, deg: diverged, the run stops."""
    abs_beta_deg: float = Field(gt=0.0, le=90.0)
    """|beta| beyond this, deg: diverged."""
    nonfinite: bool = Field(True, json_schema_extra={"const": True})
    """A non-finite plant state: diverged (cannot be switched off)."""

    @field_validator("nonfinite")
    @classmethod
    def _always(cls, v: bool) -> bool:
        if v is not True:
            raise fail("a non-finite state always ends the run; only true is accepted")
        return v


class Metrics(Schema):
    """How the flight is scored."""

    settle_band_pct: float = Field(5.0, gt=0.0, le=100.0)
    """Settling band around the final roll command, % of the step."""


class Scenario(Named):
    """A scenario file. Unknown keys are errors."""

    name: str
    """Output directory build/sil/<name>/: letters, digits, '_' or '-'."""
    description: str = ""
    """Free text."""
    duration_s: float = Field(gt=0.0, le=3600.0)
    """Length of the flight, s."""
    plant: Plant = Plant()
    """The plant flown and its uncertainty knobs."""
    fcu: Fcu
    """The flight computer's set-up at start."""
    setpoint: list[Setpoint] = Field(min_length=1)
    """The set-points, [[setpoint]] tables in increasing time, the first at 0 (the FCU needs one to start)."""
    diverged: Diverged
    """What ends the run as diverged."""
    metrics: Metrics = Metrics()
    """How the flight is scored."""

    @model_validator(mode="after")
    def _schedule(self) -> "Scenario":
        for i, sp in enumerate(self.setpoint):
            key = f"setpoint[{i}].t_s"
            if sp.t_s > self.duration_s:
                raise fail(f"must be <= {self.duration_s:g}, got {sp.t_s:g}", key=key)
            if i and sp.t_s <= self.setpoint[i - 1].t_s:
                raise fail(f"set-points must be in increasing time, {sp.t_s:g} after {self.setpoint[i - 1].t_s:g}",
                           key=key)
            if not i and sp.t_s != 0.0:
                raise fail("the first set-point must be at 0 (the FCU needs one to start)", key=key)
        return self
