"""The design file's schema (``vehicles/*.toml``): one vehicle at one flight condition, one or more axes.

Each axis is a decoupled linear plant of the form of eq. (1) with its signals, the LQR weights of the baseline,
the adaptive law's parameters and the tuning of the synthesis. The rules that tie keys together (matrix shapes
from the signal lists, definiteness of the weights, the flight code's whole-microsecond period, the plant's
rate a whole multiple of the flight code's) are model validators; a plant with no more outputs than inputs
violates Assumption 2f and is reported as such.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, PlainValidator, field_validator, model_validator

from .common import Schema, assumption, fail

SCHEMA_VERSION = 1
PERIOD_US_MAX = 2**32 - 1      # the flight code's period is a uint32_t count of microseconds (<prefix>_PERIOD_us)


# ---- values ------------------------------------------------------------------------------------------------

def _entries(value: Any) -> list[list[float]]:
    """A matrix as a non-empty list of equal, non-empty rows of finite numbers."""
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise fail("expected a matrix as a non-empty list of rows")
    widths = {len(r) for r in value}
    if len(widths) != 1 or 0 in widths:
        raise fail(f"rows of unequal or zero length: {sorted(widths)}")
    for i, row in enumerate(value):
        for j, x in enumerate(row):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise fail(f"entry [{i}][{j}] is not a number: {x!r}")
            if not math.isfinite(float(x)):
                raise fail(f"entry [{i}][{j}] is not finite: {x}")
    return [[float(x) for x in row] for row in value]


def _square_or_diag(value: Any) -> list[list[float]] | list[float]:
    """A matrix, or a list of finite numbers (its diagonal; empty: a 0 x 0 matrix, checked against its size)."""
    if isinstance(value, list) and not any(isinstance(v, list) for v in value):
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise fail(f"expected a number, got {type(v).__name__} {v!r}", key=f"[{i}]")
            if not math.isfinite(float(v)):
                raise fail(f"must be finite, got {v!r}", key=f"[{i}]")
        return [float(v) for v in value]
    return _entries(value)


_ROWS = list[Annotated[list[float], Field(min_length=1)]]
Matrix = Annotated[list[list[float]], PlainValidator(_entries, json_schema_input_type=
                                                      Annotated[_ROWS, Field(min_length=1)])]
"""A matrix as a list of rows."""
SquareOrDiag = Annotated[list, PlainValidator(_square_or_diag, json_schema_input_type=
                                              Annotated[_ROWS, Field(min_length=1)]
                                              | Annotated[list[float], Field(min_length=1)])]
"""A square matrix as a list of rows, or a list of its diagonal."""


def _x22(value: Any) -> Any:
    if value == "eq34":
        return value
    if isinstance(value, str):
        raise fail(f"expected \"eq34\" or a matrix (Remark 4), got {value!r}")
    return _square_or_diag(value)


X22Value = Annotated[Any, PlainValidator(_x22, json_schema_input_type=
                                         Literal["eq34"] | Annotated[_ROWS, Field(min_length=1)]
                                         | Annotated[list[float], Field(min_length=1)])]
Name = Annotated[str, Field(min_length=1)]


def is_diag(value: list) -> bool:
    return not value or not isinstance(value[0], list)


# ---- signals -----------------------------------------------------------------------------------------------

class State(Schema):
    """One plant state."""

    name: Name
    """Identifier, unique among the axis' states."""
    unit: Name
    """Unit of the state (rad, rad/s)."""

    @field_validator("name")
    @classmethod
    def _identifier(cls, v: str) -> str:
        if not v.isidentifier():
            raise fail(f"{v!r} is not a valid identifier")
        return v


def _ordered(lo: float, hi: float, lo_key: str, hi_key: str) -> None:
    if not lo < hi:
        raise fail(f"{hi_key} ({hi:g}) must exceed {lo_key} ({lo:g})", key=hi_key)


class Input(State):
    """One surface: position and rate limits."""

    min: float
    """Lower position limit, deg (negative: the range contains the trim offset 0)."""
    max: float
    """Upper position limit, deg (above min, positive)."""
    rate_max: float = Field(gt=0.0)
    """Rate limit, deg/s."""

    @model_validator(mode="after")
    def _range(self) -> "Input":
        _ordered(self.min, self.max, "min", "max")
        if not self.min < 0.0 < self.max:
            raise fail("a surface's position range must contain 0 (the trim offset)", key="min")
        return self


class Output(State):
    """One measured output with its declared range (values outside are rejected by the flight code)."""

    min: float
    """Lowest valid measurement."""
    max: float
    """Highest valid measurement (above min)."""

    @model_validator(mode="after")
    def _range(self) -> "Output":
        _ordered(self.min, self.max, "min", "max")
        return self


class Regulated(State):
    """One regulated output z and its command range."""

    cmd_min: float
    """Lowest command accepted."""
    cmd_max: float
    """Highest command accepted (above cmd_min)."""

    @model_validator(mode="after")
    def _range(self) -> "Regulated":
        _ordered(self.cmd_min, self.cmd_max, "cmd_min", "cmd_max")
        return self


# ---- the axis' tables --------------------------------------------------------------------------------------

class Lqr(Schema):
    """LQR weights of the baseline on the augmented state [x_p; x_e] and on u."""

    Q: SquareOrDiag
    """Weight on [x_p; x_e], n x n or its diagonal, Q >= 0."""
    R: SquareOrDiag
    """Weight on u, m x m or its diagonal, R > 0."""


class Adaptive(Schema):
    """The adaptive law."""

    omega: float = Field(gt=0.0)
    """The bound Omega of Assumption 1E-b on ||Psi||_2 (Q = 2 Omega ||S1 C|| I, eq. (43))."""
    lambda_sign: list[int] = Field(json_schema_extra={"items": {"enum": [1, -1], "type": "integer"}})
    """sgn(Lambda), one +1 or -1 per input."""
    gamma: SquareOrDiag
    """Adaptation gain Gamma > 0, n x n or its diagonal."""
    theta_max: float = Field(gt=0.0)
    """Projection bound on ||Theta||_F."""
    deadzone: float = Field(0.0, ge=0.0)
    """Dead-zone on ||S1 e_y||."""


class LTarget(Schema):
    """How the observer gain L is chosen."""

    objective: Literal["kalman", "feasibility"] = "kalman"
    """"kalman": closest to the Kalman target; "feasibility": any feasible L."""
    kalman_q: float = Field(1000.0, ge=0.0)
    """Kalman target: process noise w0 I + q^2 B B^T, measurement noise I; this is q."""
    kalman_w0: float = Field(1e-3, gt=0.0)
    """Kalman target's w0."""


class Tuning(Schema):
    """The synthesis' free choices."""

    X11: SquareOrDiag
    """X11 > 0, (p-m) x (p-m) or its diagonal."""
    X22: X22Value = "eq34"
    """"eq34" (from the Lyapunov equation (34)) or a matrix (Remark 4), (n-p) x (n-p) or its diagonal."""
    q_eps_factor: float = Field(1.05, gt=1.0)
    """Q_eps = factor Q, > 1 (eq. (34))."""
    u_weight: float = Field(1.0, gt=0.0)
    """Weight of the reduced state-feedback problem of step 3."""
    L: LTarget = LTarget()
    """The observer gain's target."""


def _gm_entry(v: float) -> float:
    if math.isnan(v):
        raise fail("expected [lo, hi] in dB (inf allowed)")
    return v


class PublishedMargins(Schema):
    """Margins published for a loop."""

    gain_margin_db: list[Annotated[float, Field(allow_inf_nan=True)]] = Field(min_length=2, max_length=2)
    """[lo, hi], dB (inf allowed)."""
    phase_margin_deg: float
    """deg."""

    @field_validator("gain_margin_db")
    @classmethod
    def _no_nan(cls, v: list[float]) -> list[float]:
        for x in v:
            _gm_entry(x)
        return v


class Reference(Schema):
    """Published margins printed beside ours."""

    source: Name | None = None
    """Where they are published."""
    state_feedback: PublishedMargins | None = None
    """Of the state-feedback loop."""
    output_feedback: PublishedMargins | None = None
    """Of the output-feedback loop."""
    classical: PublishedMargins | None = None
    """Loop at a time."""

    def as_dict(self) -> dict:
        out: dict = {}
        for k in sorted(self.model_fields_set):
            v = getattr(self, k)
            out[k] = v if k == "source" else {"gain_margin_db": list(v.gain_margin_db),
                                              "phase_margin_deg": v.phase_margin_deg}
        return out


class Requirements(Schema):
    """What ``crmgen design`` holds an axis to besides the paper's certificate.

    The margins are the output-feedback loop's, loop at a time at each surface, continuous and sampled;
    MIL-F-9490D's 6 dB and 45 deg are the default level, below which the design warns (``margins = "fail"``:
    the certificate fails). The design-time flight check (generator/flightcheck.py) flies the nominal plant and
    the plant with ``effectiveness``; a failed flight fails the certificate (``flight_check = "warn"``: it warns).
    """

    gain_margin_db: float = Field(6.0, ge=0.0)
    """Gain-margin level, dB, loop at a time at each surface, continuous and sampled (MIL-F-9490D: 6)."""
    phase_margin_deg: float = Field(45.0, ge=0.0)
    """Phase-margin level, deg (MIL-F-9490D: 45)."""
    margins: Literal["warn", "fail"] = "warn"
    """What a margin below the level does."""
    effectiveness: float = Field(0.5, gt=0.0, le=1.0)
    """The control-effectiveness uncertainty the flight check flies besides the nominal, a fraction."""
    flight_check: Literal["fail", "warn"] = "fail"
    """What a failed flight of the flight check does."""
    overshoot_pct: float | None = Field(None, gt=0.0)
    """Optional: the nominal flights' largest overshoot, %."""
    settling_s: float | None = Field(None, gt=0.0)
    """Optional: the nominal flights' largest settling time, s (5 % band)."""
    duration_s: float | None = Field(None, gt=0.0)
    """Optional: each flight's length, s (default six times the nominal loop's settling, 8 to 30 s)."""
    trim_headroom: float = Field(0.8, gt=0.0, le=1.0)
    """Warn when a trim (``<surface>_trim_deg`` in [condition]) uses more than this share of its side's travel."""

    def as_dict(self) -> dict[str, Any]:
        return self.model_dump()


def _check_psd(key: str, M: np.ndarray, strict: bool) -> None:
    if not np.allclose(M, M.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(M).max()))):
        raise fail("matrix is not symmetric", key=key)
    eig = np.linalg.eigvalsh(0.5 * (M + M.T))
    scale = max(1.0, float(np.abs(eig).max()))
    if strict and eig.min() <= 1e-12 * scale:
        raise fail(f"matrix is not positive definite (smallest eigenvalue {eig.min():.3g})", key=key)
    if not strict and eig.min() < -1e-12 * scale:
        raise fail(f"matrix is not positive semidefinite (smallest eigenvalue {eig.min():.3g})", key=key)


def square(key: str, value: list, size: int) -> np.ndarray:
    """A SquareOrDiag value as a read-only size x size array; its shape checked against ``size``."""
    if is_diag(value):
        if len(value) != size:
            raise fail(f"expected a diagonal of length {size}, got {len(value)}", key=key)
        arr = np.diag(value)
    else:
        arr = shaped(key, value, size, size)
    arr.setflags(write=False)
    return arr


def shaped(key: str, value: list[list[float]], rows: int, cols: int) -> np.ndarray:
    """A Matrix value as a read-only array of shape rows x cols."""
    arr = np.array(value, dtype=float)
    if arr.shape != (rows, cols):
        raise fail(f"expected {rows} x {cols} matrix, got {arr.shape[0]} x {arr.shape[1]}", key=key)
    arr.setflags(write=False)
    return arr


class Axis(Schema):
    """One decoupled plant of eq. (1) with its baseline, adaptive law and tuning."""

    prefix: Name
    """C prefix of the generated module (lower-case identifier, unique among the axes)."""
    states: list[State] = Field(min_length=1)
    """The states x_p."""
    inputs: list[Input] = Field(min_length=1)
    """The surfaces u: position limits (deg, the range contains 0) and rate limit (deg/s)."""
    outputs: list[Output] = Field(min_length=1)
    """The measured outputs y_p with their declared ranges (values outside are rejected by the flight code)."""
    regulated: list[Regulated] = Field(min_length=1)
    """The regulated outputs z and their command ranges."""
    Ap: Matrix
    """State matrix, n_p x n_p, a list of rows."""
    Bp: Matrix
    """Input matrix, n_p x m (B per degree of surface)."""
    Cp: Matrix
    """Measurement matrix, l x n_p."""
    Cpz: Matrix
    """Regulated-output matrix, n_e x n_p."""
    Dpz: Matrix | None = None
    """Regulated-output feedthrough, n_e x m (zeros when absent)."""
    lqr: Lqr
    """The baseline's LQR weights."""
    adaptive: Adaptive
    """The adaptive law."""
    tuning: Tuning
    """The synthesis' free choices."""
    reference: Reference = Reference()
    """Optional published margins printed beside ours."""
    requirements: Requirements = Requirements()
    """What the design is held to besides the certificate."""

    @field_validator("prefix")
    @classmethod
    def _c_name(cls, v: str) -> str:
        if not v.isidentifier() or v.lower() != v:
            raise fail(f"{v!r} must be a lower-case C identifier")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "Axis":
        for key in ("states", "inputs", "outputs", "regulated"):
            seen: set[str] = set()
            for i, s in enumerate(getattr(self, key)):
                if s.name in seen:
                    raise fail(f"duplicate signal name {s.name!r}", key=f"{key}[{i}].name")
                seen.add(s.name)
        n_p, m, ell, n_e = len(self.states), len(self.inputs), len(self.outputs), len(self.regulated)
        shaped("Ap", self.Ap, n_p, n_p)
        shaped("Bp", self.Bp, n_p, m)
        shaped("Cp", self.Cp, ell, n_p)
        shaped("Cpz", self.Cpz, n_e, n_p)
        if self.Dpz is not None:
            shaped("Dpz", self.Dpz, n_e, m)
        n, p = n_p + n_e, ell + n_e
        if p <= m:
            kind = "square" if p == m else "wide"
            raise assumption(f"Assumption 2f: the augmented system is {kind} (p = {p} outputs incl. {n_e} integral "
                             f"states, m = {m} inputs); this procedure needs p > m")
        _check_psd("lqr.Q", square("lqr.Q", self.lqr.Q, n), strict=False)
        _check_psd("lqr.R", square("lqr.R", self.lqr.R, m), strict=True)
        sign = self.adaptive.lambda_sign
        if len(sign) != m or any(v not in (1, -1) for v in sign):
            raise fail(f"expected a list of {m} entries, each +1 or -1, got {sign!r}", key="adaptive.lambda_sign")
        _check_psd("adaptive.gamma", square("adaptive.gamma", self.adaptive.gamma, n), strict=True)
        _check_psd("tuning.X11", square("tuning.X11", self.tuning.X11, p - m), strict=True)
        if self.tuning.X22 != "eq34":
            _check_psd("tuning.X22", square("tuning.X22", self.tuning.X22, n - p), strict=True)
        return self


class FlightCode(Schema):
    """The generated flight code."""

    rate_hz: float = Field(gt=0.0)
    """Step rate, Hz; 1e6 / rate_hz must be a whole number of microseconds (the period the generated code counts)."""

    @field_validator("rate_hz")
    @classmethod
    def _whole_period(cls, rate_hz: float) -> float:
        period = 1e6 / rate_hz
        whole = round(period)
        if not 1 <= whole <= PERIOD_US_MAX:
            raise fail(f"{rate_hz:g} Hz is a period of {period:.6g} us, outside 1 us to {PERIOD_US_MAX} us")
        if abs(period - whole) > 1e-9 * period:
            lo, hi = math.floor(period), math.ceil(period)
            raise fail(f"{rate_hz:.10g} Hz is a period of {period:.10g} us, not a whole number of microseconds "
                       f"(nearest: {1e6 / hi:.10g} Hz = {hi} us, {1e6 / lo:.10g} Hz = {lo} us)")
        return rate_hz


class Plant(Schema):
    """The nonlinear plant the file was linearised from, which the SIL rebuilds."""

    fdm: Literal["ghv", "jsbsim"]
    """"ghv" (the GHV 6-DOF of sil/plant) or "jsbsim"."""
    aircraft: Name | None = None
    """JSBSim: the aircraft (required with fdm = "jsbsim")."""
    aircraft_dir: Name | None = None
    """JSBSim: the folder the aircraft is read from."""
    gamma_deg: float | None = None
    """Flight-path angle of the trim, deg."""
    fallback_limit_deg: float | None = None
    """Surface position limit where the aircraft declares none, deg."""
    fallback_rate_deg_s: float | None = None
    """Surface rate limit where the aircraft declares none, deg/s."""
    rate_hz: float | None = None
    """The plant's integration rate, Hz (a whole multiple of flight_code.rate_hz)."""
    max_residual_g: float | None = None
    """The trim's bound on unbalanced acceleration, g (default 1)."""

    @model_validator(mode="after")
    def _aircraft(self) -> "Plant":
        if self.fdm == "jsbsim" and self.aircraft is None:
            raise fail("required with fdm = \"jsbsim\"", key="aircraft")
        return self

    def as_dict(self) -> dict[str, Any]:
        """The keys given, in the order of the schema."""
        return {k: getattr(self, k) for k in type(self).model_fields if k == "fdm" or getattr(self, k) is not None}


class Design(Schema):
    """A design file: one vehicle at one flight condition, one or more axes. Unknown keys are errors."""

    extends: str | None = None
    """Another design file this one starts from (a path relative to it); its tables and keys are overridden here."""
    schema_: int = Field(SCHEMA_VERSION, alias="schema", json_schema_extra={"const": SCHEMA_VERSION})
    """The schema version, 1."""
    vehicle: Name
    """Identifier of the vehicle."""
    description: Name | None = None
    """Free text (default: the vehicle)."""
    condition: dict[str, float] = {}
    """Numbers describing the flight condition (mach, altitude_ft, dynamic_pressure_psf; from ``crmgen linearize
    --fdm jsbsim`` also the trim: airspeed_ft_s, alpha_trim_deg, elevator_trim_deg, throttle_trim,
    axial_acceleration_ft_s2); the SIL flies at mach and altitude_ft."""
    plant: Plant | None = None
    """Optional: the nonlinear plant the file was linearised from, which the SIL rebuilds."""
    flight_code: FlightCode
    """The generated flight code."""
    axes: dict[str, Axis]
    """One decoupled plant of eq. (1) per axis; the axis name is an identifier (longitudinal, lateral)."""

    @field_validator("schema_")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != SCHEMA_VERSION:
            raise fail(f"unsupported schema {v!r}, this crmgen reads {SCHEMA_VERSION}")
        return v

    @field_validator("vehicle")
    @classmethod
    def _identifier(cls, v: str) -> str:
        if not v.isidentifier():
            raise fail(f"{v!r} must be an identifier")
        return v

    @field_validator("plant", mode="before")
    @classmethod
    def _empty_plant(cls, v: Any) -> Any:
        return None if v == {} else v

    @model_validator(mode="after")
    def _consistent(self) -> "Design":
        if not self.axes:
            raise fail("no axes defined", key="axes")
        prefixes: set[str] = set()
        for name, axis in self.axes.items():
            if not name.isidentifier():
                raise fail("axis name must be an identifier", key=f"axes.{name}")
            if axis.prefix in prefixes:
                raise fail(f"prefix {axis.prefix!r} used by two axes", key=f"axes.{name}.prefix")
            prefixes.add(axis.prefix)
        if self.plant is not None and self.plant.rate_hz is not None:
            # the SIL's lockstep steps the plant a whole number of its own steps per flight-code period
            plant_hz, rate_hz = self.plant.rate_hz, self.flight_code.rate_hz
            ratio = plant_hz / rate_hz
            if not (plant_hz > 0 and ratio >= 1 and abs(ratio - round(ratio)) <= 1e-9 * ratio):
                raise fail(f"{plant_hz:g} Hz is not a whole multiple of flight_code.rate_hz {rate_hz:g} Hz",
                           key="plant.rate_hz")
        return self
