"""The fault scenario's schema (``scenarios/**/faults/*.toml``): a nominal scenario and the faults injected into
its flight, each over a time window, with the FCU counters expected to detect them.

One table per fault kind, chosen by ``kind``: each has only its own parameters. The frame, signal and counter
names are the flight computer's (sil/build.py reads the signals from its header).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from generator.schema.common import TAG, Schema, fail
from .scenario import Named

FRAMES = ("IMU_RATES", "IMU_ATT", "IMU_ACC", "ADS_AIR", "IMU_TIME")
COUNTERS = ("stale", "faults_lon", "faults_lat", "can_rejected", "can_bad_id", "can_bad_len", "can_bad_crc",
            "can_repeated", "can_skipped", "gcs_bad_setpoint", "gcs_rx", "gcs_parse_errors", "time_stale",
            "time_gap", "sample_missed", "sample_late", "sensor_lost", "surf_fault_elev", "surf_fault_ail",
            "surf_fault_rud")
SURFACES = ("elevator", "aileron", "rudder")


def _signals() -> tuple[str, ...]:
    from sil.build import SIGNALS

    return tuple(SIGNALS)


# literals made from the bus's lists at import: a type checker sees strings
if TYPE_CHECKING:
    Frame = str
    Signal = str
else:
    Frame = Literal[FRAMES]
    Signal = Literal[_signals()]
Ticks = Annotated[int, Field(ge=0, le=255)]
Count = Annotated[int, Field(ge=1)]


class _Fault(Schema):
    t_start_s: float = Field(ge=0.0)
    """Start of the window, s (within the flight)."""
    t_end_s: float | None = None
    """End of the window, s (default: the end of the flight)."""


class Drop(_Fault):
    """The frame is not sent."""
    kind: Literal["drop"]
    frame: Literal[FRAMES + ("ALL",)]  # type: ignore[valid-type]
    """The frame (ALL: every frame)."""


class Repeat(_Fault):
    """The last frame sent before the window, resent unchanged (stale data, repeated counter)."""
    kind: Literal["repeat"]
    frame: Frame
    """The frame."""


class SkipCounter(_Fault):
    """The frame's rolling counter jumps by 2."""
    kind: Literal["skip_counter"]
    frame: Frame
    """The frame."""


class BadCrc(_Fault):
    """One data bit of the frame flipped after the checksum."""
    kind: Literal["bad_crc"]
    frame: Frame
    """The frame."""


class BadLength(_Fault):
    """The frame sent with 7 bytes."""
    kind: Literal["bad_length"]
    frame: Frame
    """The frame."""


class UnknownId(_Fault):
    """Extra frames per tick with an identifier the FCU does not read."""
    kind: Literal["unknown_id"]
    id: int = Field(ge=0, le=0x7FF)
    """The CAN identifier."""
    count: Count
    """Frames per tick."""


class Value(_Fault):
    """A physical value encoded in place of the measurement (the DBC clips to its range)."""
    kind: Literal["value"]
    frame: Frame
    """The frame."""
    signal: Signal
    """The signal."""
    value: float
    """The value sent, in the signal's unit."""


class Nonfinite(_Fault):
    """The sample handed to the FCU on its sample path carries nan, inf or -inf."""
    kind: Literal["nonfinite"]
    signal: Signal
    """The signal."""
    value: Annotated[float, Field(allow_inf_nan=True)]
    """nan, inf or -inf."""

    @field_validator("value")
    @classmethod
    def _nonfinite(cls, v: float) -> float:
        if math.isfinite(v):
            raise fail("expected nan, inf or -inf")
        return v


class Flood(_Fault):
    """factor - 1 extra copies of every frame of the tick and as many frames of an unknown identifier."""
    kind: Literal["flood"]
    factor: Count
    """The bus at this many times its nominal rate."""


class Delay(_Fault):
    """Every sample is the one of ``ticks`` ticks earlier."""
    kind: Literal["delay"]
    ticks: Ticks
    """Age of the sample, ticks."""


class Jitter(_Fault):
    """Each tick's sample is 0..max_ticks ticks old (random, seeded)."""
    kind: Literal["jitter"]
    max_ticks: Ticks
    """Largest age, ticks."""
    seed: int
    """Of the random ages."""


class GcsGarbage(_Fault):
    """Random bytes on the ground link every tick."""
    kind: Literal["gcs_garbage"]
    bytes: Count
    """Bytes per tick."""
    seed: int
    """Of the bytes."""


class GcsMalformed(_Fault):
    """At t_start: a CRM_SETPOINT with a bad CRC, a truncated one, one with NaN, one with an unknown message id."""
    kind: Literal["gcs_malformed"]


class SurfaceStuck(_Fault):
    """From t_start the surface stays where it was (or at at_deg)."""
    kind: Literal["surface_stuck"]
    surface: Literal[SURFACES]  # type: ignore[valid-type]
    """The surface."""
    at_deg: float | None = None
    """Where it sticks, deg (default: where it is at t_start)."""


class SetpointFault(_Fault):
    """A set-point beyond the design's command envelope, sent by the ground at t_start."""
    kind: Literal["setpoint"]
    phi_deg: float
    """Roll-angle command, deg."""
    q_deg_s: float
    """Pitch-rate command, deg/s."""


FAULTS = (Drop, Repeat, SkipCounter, BadCrc, BadLength, UnknownId, Value, Nonfinite, Flood, Delay, Jitter,
          GcsGarbage, GcsMalformed, SurfaceStuck, SetpointFault)
KINDS = tuple(m.model_fields["kind"].annotation.__args__[0] for m in FAULTS)  # type: ignore[union-attr]


def _kind(v: Any) -> str | None:
    kind = v.get("kind") if isinstance(v, dict) else getattr(v, "kind", None)
    return TAG + kind if isinstance(kind, str) and kind in KINDS else None


# the union is made from FAULTS at import: a type checker sees any table
if TYPE_CHECKING:
    Fault = Any
else:
    Fault = Annotated[Union[tuple(Annotated[m, Tag(TAG + k)] for m, k in zip(FAULTS, KINDS))],
                      Discriminator(_kind, custom_error_type="crmgen",
                                    custom_error_message=f"expected one of {', '.join(KINDS)}",
                                    custom_error_context={"msg": f"expected one of {', '.join(KINDS)}", "key": "kind"})]


class Expect(Schema):
    """How the fault is detected and what becomes of the flight."""

    counters: list[Literal[COUNTERS]] = []  # type: ignore[valid-type]
    """FCU counters that must rise (the detection)."""
    undetectable: str = ""
    """Or: why the FCU cannot see this fault (reported as such, never as detected)."""
    outcome: Literal["flies", "lost"] = "flies"
    """"flies", or "lost" (the vehicle leaves the envelope, declared)."""


class Drift(Schema):
    """A long run with no fault: measurement errors and a bounded disturbance."""

    noise: dict[str, float] = {}
    """Standard deviation per sensor channel, channel units."""
    disturbance_deg: float = Field(0.0, ge=0.0)
    """Amplitude of three sines added to the surface positions the plant gets, deg."""
    disturbance_period_s: float = Field(7.0, gt=0.0)
    """Base period of the sines, s (periods 7, 5.4, 10 s by default)."""
    seed: int = 0
    """Of the noise generator."""
    max_growth_per_s: float | None = Field(None, ge=0.0)
    """Largest growth of ||Theta|| per second over the run's second half."""


class FaultScenario(Named):
    """A fault scenario file. Unknown keys are errors."""

    name: str
    """Name of the run (letters, digits, '_' or '-')."""
    description: str = ""
    """Free text."""
    base: str = Field(min_length=1)
    """The nominal scenario flown (plant, FCU set-up, set-points), relative to this file."""
    design: str | None = Field(None, min_length=1)
    """The design file to fly, relative to this file (default: the fault table's design)."""
    duration_s: float | None = Field(None, ge=0.01, le=3600.0)
    """Length of the flight, s (default: the base scenario's)."""
    fault: list[Fault] = []
    """The faults, [[fault]] tables, each with its kind's parameters."""
    expect: Expect = Expect()
    """How the fault is detected."""
    drift: Drift | None = None
    """Optional: a long run's measurement errors and disturbance."""

    @model_validator(mode="after")
    def _detected(self) -> "FaultScenario":
        if self.fault and not self.expect.counters and not self.expect.undetectable:
            raise fail("name the counters that detect the fault, or say why it is undetectable", key="expect")
        return self
