"""The campaign file's schema (``campaigns/*.toml``): which scenario, which flight code, how many cases, what is
dispersed.

A dispersion is a number (a constant) or a distribution table chosen by ``dist``: ``constant`` (value),
``uniform`` (low, high), ``normal`` (mean, std, and low/high where the quantity is bounded: the draw is
clipped), ``choice`` (values, equally likely). Every dispersed quantity has a valid range; a distribution whose
support leaves it is an error. Relative paths are relative to the campaign file.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import Discriminator, Field, Tag, create_model, field_validator, model_validator

from generator.codegen import backends
from generator.schema.common import TAG, Schema, fail
from .scenario import Named

CONTROLLERS = ("baseline", "adaptive")

#: Scalar dispersions and the range a value must lie in (None: unbounded on that side), with units.
SCALARS = {
    "cg_shift_ft": (-5.0, 5.0, "ft, positive aft"),
    "effectiveness": (0.05, 1.5, "fraction of nominal, every surface"),
    "effectiveness_elevator": (0.05, 1.5, "fraction, elevator (multiplies effectiveness)"),
    "effectiveness_aileron": (0.05, 1.5, "fraction, aileron"),
    "effectiveness_rudder": (0.05, 1.5, "fraction, rudder"),
    "cl_scale": (0.01, 2.0, "scale of C_lb, C_lp, C_lr (GHV)"),
    "mass_scale": (0.5, 2.0, "mass and inertia scale (JSBSim: empty weight and inertias)"),
    "delay_s": (0.0, 0.1, "s, sensor delay (whole 400 Hz samples)"),
}
#: Initial-condition offsets from trim, and their ranges.
INITIAL = {
    "phi_deg": (-60.0, 60.0), "alpha_deg": (-5.0, 5.0), "beta_deg": (-5.0, 5.0),
    "p_deg_s": (-30.0, 30.0), "q_deg_s": (-10.0, 10.0), "r_deg_s": (-10.0, 10.0),
}
#: The sensor groups: noise standard deviations are >= 0, biases of either sign.
GROUPS = {"noise": (0.0, None), "bias": (None, None)}


class Constant(Schema):
    """A constant, as a table."""
    dist: Literal["constant"]
    value: float
    """The value."""

    def params(self, lo: float | None, hi: float | None) -> tuple[float, ...]:
        return (self.value,)


class Uniform(Schema):
    """Uniform on [low, high]."""
    dist: Literal["uniform"]
    low: float
    """Lower end."""
    high: float
    """Upper end."""

    def params(self, lo: float | None, hi: float | None) -> tuple[float, ...]:
        if self.low > self.high:
            raise fail(f"low {self.low:g} is above high {self.high:g}")
        return (self.low, self.high)


class Normal(Schema):
    """Normal N(mean, std^2), clipped to [low, high] (required where the quantity is bounded)."""
    dist: Literal["normal"]
    mean: float
    """Mean."""
    std: float = Field(ge=0.0)
    """Standard deviation."""
    low: float | None = None
    """Lower clip."""
    high: float | None = None
    """Upper clip."""

    def params(self, lo: float | None, hi: float | None) -> tuple[float, ...]:
        clip = []
        for k, bound, inf in (("low", lo, -math.inf), ("high", hi, math.inf)):
            v = getattr(self, k)
            if v is None:
                if bound is not None:
                    raise fail("missing: a normal dispersion of a bounded quantity needs low and high (the draw is "
                               "clipped to them)", key=k)
                v = inf
            clip.append(v)
        if clip[0] > clip[1]:
            raise fail(f"low {clip[0]:g} is above high {clip[1]:g}")
        return (self.mean, self.std, clip[0], clip[1])


class Choice(Schema):
    """One of the values, equally likely."""
    dist: Literal["choice"]
    values: list[float] = Field(min_length=1)
    """The values."""

    def params(self, lo: float | None, hi: float | None) -> tuple[float, ...]:
        return tuple(self.values)


DISTS = {"constant": Constant, "uniform": Uniform, "normal": Normal, "choice": Choice}


def _dist(v: Any) -> str | None:
    if not isinstance(v, dict):
        return TAG + "number"
    kind = v.get("dist")
    return TAG + kind if isinstance(kind, str) and kind in DISTS else None


# the union is made from DISTS at import: a type checker sees any value
if TYPE_CHECKING:
    Dispersion = Any
else:
    Dispersion = Annotated[Union[(Annotated[float, Tag(TAG + "number")],
                                  *(Annotated[m, Tag(TAG + k)] for k, m in DISTS.items()))],
                           Discriminator(_dist, custom_error_type="crmgen", custom_error_message="unknown dist",
                                         custom_error_context={"msg": f"expected one of {', '.join(DISTS)}",
                                                               "key": "dist"})]
"""A number (a constant) or a distribution table."""


def params_of(d: Any, lo: float | None, hi: float | None) -> tuple[str, tuple[float, ...]]:
    """(kind, parameters) of a validated dispersion, its support checked against [lo, hi]."""
    kind, params = ("constant", (d,)) if isinstance(d, float) else (d.dist, d.params(lo, hi))
    a, b = support(kind, params)
    if (lo is not None and a < lo) or (hi is not None and b > hi):
        raise fail(f"values {a:g} .. {b:g} leave the valid range {_range_text(lo, hi)}")
    return kind, params


def support(kind: str, p: tuple[float, ...]) -> tuple[float, float]:
    if kind == "constant":
        return p[0], p[0]
    if kind == "uniform":
        return p[0], p[1]
    if kind == "normal":
        return p[2], p[3]
    return min(p), max(p)


def _range_text(lo: float | None, hi: float | None) -> str:
    return f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"


def _group(name: str, doc: str, keys, ranges, unit) -> type[Schema]:
    """A table of dispersions, one optional key per quantity (``unit(key)`` its unit), each checked against its
    range (``ranges(key)``: (lo, hi), None where unbounded)."""
    fields = {k: (Dispersion, Field(None, description=f"{unit(k)}; valid range {_range_text(*ranges(k))}"))
              for k in keys}

    def _ranges(self):
        for k in keys:
            v = getattr(self, k)
            if v is not None:
                try:
                    params_of(v, *ranges(k))
                except Exception as exc:  # a PydanticCustomError of its own: placed at the key
                    ctx = getattr(exc, "context", None) or {}
                    raise fail(ctx.get("msg", str(exc)), key=f"{k}.{ctx['key']}" if "key" in ctx else k) from None
        return self

    return create_model(name, __base__=Schema, __doc__=doc,  # type: ignore[call-overload]
                        __validators__={"_ranges": model_validator(mode="after")(_ranges)}, **fields)


def _channels() -> tuple[str, ...]:
    from sil.plant.sensors import CHANNELS

    return tuple(CHANNELS)


Noise = _group("Noise", "Sensor noise standard deviation per channel (channel units)", _channels(),
               lambda k: GROUPS["noise"], lambda k: f"noise standard deviation of {k}, channel units")
Bias = _group("Bias", "Sensor bias per channel (channel units)", _channels(), lambda k: GROUPS["bias"],
              lambda k: f"bias of {k}, channel units")
Initial = _group("Initial", "Initial-condition offset from the trim of the vehicle flown", tuple(INITIAL),
                 lambda k: INITIAL[k], lambda k: f"offset of {k.rsplit('_', 1)[0] if k.endswith('deg') else k[0]} "
                                                 f"from trim, {'deg' if k.endswith('_deg') else 'deg/s'}")
_Scalars = _group("Scalars", "Plant dispersion", tuple(SCALARS), lambda k: SCALARS[k][:2], lambda k: SCALARS[k][2])


class Dispersions(_Scalars):  # type: ignore[misc, valid-type]
    """What is dispersed, each a number (constant) or a distribution table; the centre of every dispersion not
    given is the scenario's plant."""

    noise: Noise | None = None  # type: ignore[valid-type]
    """Sensor noise standard deviation per channel (channel units)."""
    bias: Bias | None = None  # type: ignore[valid-type]
    """Sensor bias per channel (channel units)."""
    initial: Initial | None = None  # type: ignore[valid-type]
    """Offsets from the trim of the vehicle flown."""


class Engine(Schema):
    """How the cases are flown."""

    batch_size: int = Field(32, ge=1, le=100_000)
    """Cases per task: 2 x batch_size vehicles stepped per call."""
    full_stack_sample: int = Field(0, ge=0, le=10_000)
    """The first K cases are also flown through the CAN/MAVLink SIL."""


class Campaign(Named):
    """A campaign file. Unknown keys are errors."""

    name: str
    """Output directory build/campaign/<name>/ unless --out: letters, digits, '_' or '-'."""
    description: str = ""
    """Free text."""
    scenario: str = Field(min_length=1)
    """The scenario (set-points, envelope, FCU trim, plant knobs: the centre of every dispersion not given)."""
    design: str = Field(min_length=1)
    """The design file the flight code is generated from."""
    numeric: str = Field(default_factory=lambda: backends.default().name,
                         json_schema_extra={"enum": list(backends.names()), "default": backends.default().name})
    """The flight code's arithmetic: one of the registered back-ends."""
    cases: int = Field(ge=1, le=10_000_000)
    """Number of cases (--cases overrides)."""
    seed: int = Field(ge=0, le=2**63 - 1)
    """Campaign seed: case i has seed SeedSequence([seed, i])."""
    duration_s: float | None = Field(None, gt=0.0, le=3600.0)
    """Optional: overrides the scenario's duration, s."""
    controllers: list[str] = Field(["baseline", "adaptive"], min_length=1, json_schema_extra={
        "items": {"enum": list(CONTROLLERS), "type": "string"}, "uniqueItems": True})
    """Flown for every case (same vehicle, same sensor noise), distinct."""
    engine: Engine = Engine()
    """How the cases are flown."""
    dispersions: Dispersions = Dispersions()
    """What is dispersed."""

    @field_validator("numeric")
    @classmethod
    def _backend(cls, v: str) -> str:
        if v not in backends.names():
            raise fail(f"expected one of {', '.join(backends.names())}, got {v!r}")
        return v

    @field_validator("controllers")
    @classmethod
    def _distinct(cls, v: list[str]) -> list[str]:
        if any(c not in CONTROLLERS for c in v) or len(set(v)) != len(v):
            raise fail(f"expected a non-empty list of distinct names from {', '.join(CONTROLLERS)}, got {v!r}")
        return v
