"""Design files: load a TOML design file into a validated, immutable model.

A design file describes one vehicle at one flight condition, with one or more axes (decoupled linear plants
of the form of eq. (1)). The schema is documented in README.md ("Design file"). Validation is strict: an
unknown key is an error (a typo must not silently fall back to a default), every matrix is checked for shape
and finiteness, and every error names the file and the key path.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import tomlio
from .errors import AssumptionError, DesignFileError

SCHEMA_VERSION = 1
L_OBJECTIVES = ("kalman", "feasibility")


@dataclass(frozen=True)
class Signal:
    """A named signal with its unit and (for measurements and inputs) its declared range."""

    name: str
    unit: str
    min: float | None = None
    max: float | None = None
    rate_max: float | None = None  # inputs only: rate limit, unit/s


ON_FAIL = ("fail", "warn")


@dataclass(frozen=True)
class Requirements:
    """What ``crmgen design`` holds an axis to besides the paper's certificate ([axes.NAME.requirements]).

    The margins are the output-feedback loop's, loop at a time at each surface, continuous and sampled;
    MIL-F-9490D's 6 dB and 45 deg are the default level, below which the design warns (``margins = "fail"``:
    the certificate fails). The design-time flight check (generator/flightcheck.py) flies the nominal plant and
    the plant with ``effectiveness``; a failed flight fails the certificate (``flight_check = "warn"``: it warns).
    ``overshoot_pct`` and ``settling_s`` (none by default) apply to its nominal flights; ``duration_s`` (None:
    six times the nominal loop's settling, 8 to 30 s) is the length of each flight. A trim (``<surface>_trim_deg``
    in [condition]) using more than ``trim_headroom`` of a surface's travel on one side is a warning.
    """

    gain_margin_db: float = 6.0
    phase_margin_deg: float = 45.0
    margins: str = "warn"
    effectiveness: float = 0.5
    flight_check: str = "fail"
    overshoot_pct: float | None = None
    settling_s: float | None = None
    duration_s: float | None = None
    trim_headroom: float = 0.8

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class Axis:
    """One axis of a design file, validated. Matrices are float64 numpy arrays (read-only)."""

    name: str
    prefix: str
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    regulated: tuple[Signal, ...]
    Ap: np.ndarray
    Bp: np.ndarray
    Cp: np.ndarray
    Cpz: np.ndarray
    Dpz: np.ndarray
    lqr_Q: np.ndarray          # n x n, augmented state x = [x_p; x_e]
    lqr_R: np.ndarray          # m x m
    omega: float               # Assumption 1E-b bound on ||Psi||_2
    lambda_sign: np.ndarray    # m, entries +-1
    gamma: np.ndarray          # n x n adaptation gain
    theta_max: float           # projection bound on ||Theta||_F
    deadzone: float            # dead-zone on ||S1 e_y||
    X11: np.ndarray
    X22: np.ndarray | None     # None: from the Lyapunov equation (34); else Remark 4
    q_eps_factor: float
    L_objective: str
    kalman_q: float
    kalman_w0: float
    u_weight: float            # weight of the reduced state-feedback problem of step 3
    reference: dict            # published margins to report beside ours: {loop: {gain_margin_db, phase_margin_deg}}
    requirements: Requirements = field(default_factory=Requirements)

    @property
    def n_p(self) -> int:
        return self.Ap.shape[0]

    @property
    def m(self) -> int:
        return self.Bp.shape[1]

    @property
    def n_e(self) -> int:
        return self.Cpz.shape[0]

    @property
    def ell(self) -> int:
        return self.Cp.shape[0]

    @property
    def n(self) -> int:
        return self.n_p + self.n_e

    @property
    def p(self) -> int:
        return self.ell + self.n_e


@dataclass(frozen=True)
class Vehicle:
    """A validated design file."""

    path: str
    vehicle: str
    description: str
    condition: dict[str, float]
    rate_hz: float
    axes: dict[str, Axis] = field(default_factory=dict)
    canonical: dict[str, Any] = field(default_factory=dict)
    plant: dict[str, Any] = field(default_factory=dict)   # [plant]: the nonlinear plant the SIL rebuilds

    @property
    def sha256(self) -> str:
        """SHA-256 of the canonical design (sorted-key JSON of the validated model), not of the file bytes."""
        text = json.dumps(self.canonical, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


PERIOD_US_MAX = 2**32 - 1      # the flight code's period is a uint32_t count of microseconds (<prefix>_PERIOD_us)


def period_us(rate_hz: float) -> int:
    """The flight code's sample period in whole microseconds, for a rate that :func:`load` has accepted."""
    return round(1e6 / rate_hz)


def _check_period_us(r: "_Reader", rate_hz: float) -> None:
    """The generated code counts time in whole microseconds: 1e6 / rate_hz must be an integer (to rounding)."""
    period = 1e6 / rate_hz
    whole = round(period)
    if not 1 <= whole <= PERIOD_US_MAX:
        raise r.error("rate_hz", f"{rate_hz:g} Hz is a period of {period:.6g} us, outside 1 us to {PERIOD_US_MAX} us")
    if abs(period - whole) > 1e-9 * period:
        lo, hi = math.floor(period), math.ceil(period)
        raise r.error("rate_hz", f"{rate_hz:.10g} Hz is a period of {period:.10g} us, not a whole number of "
                                 f"microseconds (nearest: {1e6 / hi:.10g} Hz = {hi} us, {1e6 / lo:.10g} Hz = {lo} us)")


class _Reader:
    """Walks a parsed TOML table, tracking the key path for error messages and unknown keys."""

    def __init__(self, src: str, table: dict[str, Any], path: str):
        self.src = src
        self.table = table
        self.path = path
        self.used: set[str] = set()

    def error(self, key: str | None, msg: str) -> DesignFileError:
        where = self.path if key is None else (f"{self.path}.{key}" if self.path else key)
        return DesignFileError(f"{self.src}: {where}: {msg}")

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                raise self.error(key, "missing key")
            return default
        return self.table[key]

    def sub(self, key: str, optional: bool = False) -> "_Reader":
        value = self.raw(key, {} if optional else ...)
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {type(value).__name__}")
        return _Reader(self.src, value, f"{self.path}.{key}" if self.path else key)

    def string(self, key: str, default: Any = ...) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"expected a non-empty string, got {value!r}")
        return value

    def number(self, key: str, default: Any = ..., positive: bool = False, nonneg: bool = False) -> float:
        value = self.raw(key, default)
        return self._check_number(key, value, positive, nonneg)

    def _check_number(self, key: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value}")
        if positive and value <= 0.0:
            raise self.error(key, f"expected a positive number, got {value:g}")
        if nonneg and value < 0.0:
            raise self.error(key, f"expected a non-negative number, got {value:g}")
        return value

    def matrix(self, key: str, rows: int | None, cols: int | None, default: Any = ...) -> np.ndarray:
        value = self.raw(key, default)
        return self._to_matrix(key, value, rows, cols)

    def _to_matrix(self, key: str, value: Any, rows: int | None, cols: int | None) -> np.ndarray:
        if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
            raise self.error(key, "expected a matrix as a non-empty list of rows")
        widths = {len(r) for r in value}
        if len(widths) != 1 or 0 in widths:
            raise self.error(key, f"rows of unequal or zero length: {sorted(widths)}")
        for i, row in enumerate(value):
            for j, x in enumerate(row):
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    raise self.error(key, f"entry [{i}][{j}] is not a number: {x!r}")
                if not math.isfinite(float(x)):
                    raise self.error(key, f"entry [{i}][{j}] is not finite: {x}")
        arr = np.array(value, dtype=float)
        if (rows is not None and arr.shape[0] != rows) or (cols is not None and arr.shape[1] != cols):
            want = f"{rows if rows is not None else '?'} x {cols if cols is not None else '?'}"
            raise self.error(key, f"expected {want} matrix, got {arr.shape[0]} x {arr.shape[1]}")
        arr.setflags(write=False)
        return arr

    def square_or_diag(self, key: str, size: int, default: Any = ...) -> np.ndarray:
        """A size x size matrix given as a matrix or as a list of its diagonal."""
        value = self.raw(key, default)
        if isinstance(value, list) and value and not any(isinstance(v, list) for v in value):
            if len(value) != size:
                raise self.error(key, f"expected a diagonal of length {size}, got {len(value)}")
            diag = [self._check_number(f"{key}[{i}]", v) for i, v in enumerate(value)]
            arr = np.diag(diag)
            arr.setflags(write=False)
            return arr
        return self._to_matrix(key, value, size, size)

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.error(unknown[0], "unknown key")


def _signals(r: _Reader, key: str, kind: str) -> tuple[Signal, ...]:
    value = r.raw(key)
    if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
        raise r.error(key, "expected a non-empty array of tables {name, unit, ...}")
    out = []
    names = set()
    for i, item in enumerate(value):
        s = _Reader(r.src, item, f"{r.path}.{key}[{i}]")
        name = s.string("name")
        if not name.isidentifier():
            raise s.error("name", f"{name!r} is not a valid identifier")
        if name in names:
            raise s.error("name", f"duplicate signal name {name!r}")
        names.add(name)
        unit = s.string("unit")
        lo = hi = rate = None
        if kind in ("input", "output"):
            lo = s.number("min")
            hi = s.number("max")
            if not lo < hi:
                raise s.error("max", f"max ({hi:g}) must exceed min ({lo:g})")
        if kind == "input":
            rate = s.number("rate_max", positive=True)
            if not lo < 0.0 < hi:
                raise s.error("min", "a surface's position range must contain 0 (the trim offset)")
        if kind == "regulated":
            lo = s.number("cmd_min")
            hi = s.number("cmd_max")
            if not lo < hi:
                raise s.error("cmd_max", f"cmd_max ({hi:g}) must exceed cmd_min ({lo:g})")
        s.finish()
        out.append(Signal(name=name, unit=unit, min=lo, max=hi, rate_max=rate))
    return tuple(out)


def _check_psd(r: _Reader, key: str, M: np.ndarray, strict: bool) -> None:
    if not np.allclose(M, M.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(M).max()))):
        raise r.error(key, "matrix is not symmetric")
    eig = np.linalg.eigvalsh(0.5 * (M + M.T))
    scale = max(1.0, float(np.abs(eig).max()))
    if strict and eig.min() <= 1e-12 * scale:
        raise r.error(key, f"matrix is not positive definite (smallest eigenvalue {eig.min():.3g})")
    if not strict and eig.min() < -1e-12 * scale:
        raise r.error(key, f"matrix is not positive semidefinite (smallest eigenvalue {eig.min():.3g})")


def _axis(r: _Reader, name: str) -> tuple[Axis, dict[str, Any]]:
    prefix = r.string("prefix")
    if not prefix.isidentifier() or prefix.lower() != prefix:
        raise r.error("prefix", f"{prefix!r} must be a lower-case C identifier")
    states = _signals(r, "states", "state")
    inputs = _signals(r, "inputs", "input")
    outputs = _signals(r, "outputs", "output")
    regulated = _signals(r, "regulated", "regulated")
    n_p, m, ell, n_e = len(states), len(inputs), len(outputs), len(regulated)
    Ap = r.matrix("Ap", n_p, n_p)
    Bp = r.matrix("Bp", n_p, m)
    Cp = r.matrix("Cp", ell, n_p)
    Cpz = r.matrix("Cpz", n_e, n_p)
    Dpz = r.matrix("Dpz", n_e, m, default=[[0.0] * m for _ in range(n_e)])
    n = n_p + n_e
    p = ell + n_e

    if p <= m:
        kind = "square" if p == m else "wide"
        raise AssumptionError(f"{r.src}: {r.path}: Assumption 2f: the augmented system is {kind} (p = {p} outputs "
                              f"incl. {n_e} integral states, m = {m} inputs); this procedure needs p > m")

    lqr = r.sub("lqr")
    lqr_Q = lqr.square_or_diag("Q", n)
    _check_psd(lqr, "Q", lqr_Q, strict=False)
    lqr_R = lqr.square_or_diag("R", m)
    _check_psd(lqr, "R", lqr_R, strict=True)
    lqr.finish()

    ad = r.sub("adaptive")
    omega = ad.number("omega", positive=True)
    sign_raw = ad.raw("lambda_sign")
    if not isinstance(sign_raw, list) or len(sign_raw) != m or any(v not in (1, -1) or isinstance(v, bool)
                                                                    for v in sign_raw):
        raise ad.error("lambda_sign", f"expected a list of {m} entries, each +1 or -1, got {sign_raw!r}")
    lambda_sign = np.array(sign_raw, dtype=float)
    lambda_sign.setflags(write=False)
    gamma = ad.square_or_diag("gamma", n)
    _check_psd(ad, "gamma", gamma, strict=True)
    theta_max = ad.number("theta_max", positive=True)
    deadzone = ad.number("deadzone", default=0.0, nonneg=True)
    ad.finish()

    tu = r.sub("tuning")
    X11 = tu.square_or_diag("X11", p - m)         # p > m: Assumption 2f, checked above
    _check_psd(tu, "X11", X11, strict=True)
    x22_raw = tu.raw("X22", "eq34")
    if x22_raw == "eq34":
        X22 = None
    elif isinstance(x22_raw, str):
        raise tu.error("X22", f"expected \"eq34\" or a matrix (Remark 4), got {x22_raw!r}")
    else:
        X22 = tu.square_or_diag("X22", n - p)
        _check_psd(tu, "X22", X22, strict=True)
    q_eps_factor = tu.number("q_eps_factor", default=1.05)
    if q_eps_factor <= 1.0:
        raise tu.error("q_eps_factor", f"must exceed 1 (Q_eps > Q, eq. (34)), got {q_eps_factor:g}")
    u_weight = tu.number("u_weight", default=1.0, positive=True)
    lt = tu.sub("L", optional=True)
    objective = lt.string("objective", default="kalman")
    if objective not in L_OBJECTIVES:
        raise lt.error("objective", f"expected one of {', '.join(L_OBJECTIVES)}, got {objective!r}")
    kalman_q = lt.number("kalman_q", default=1000.0, nonneg=True)
    kalman_w0 = lt.number("kalman_w0", default=1e-3, positive=True)
    lt.finish()
    tu.finish()
    reference = _reference(r.sub("reference", optional=True))
    requirements = _requirements(r.sub("requirements", optional=True))
    r.finish()

    axis = Axis(name=name, prefix=prefix, states=states, inputs=inputs, outputs=outputs, regulated=regulated,
                Ap=Ap, Bp=Bp, Cp=Cp, Cpz=Cpz, Dpz=Dpz, lqr_Q=lqr_Q, lqr_R=lqr_R, omega=omega,
                lambda_sign=lambda_sign, gamma=gamma, theta_max=theta_max, deadzone=deadzone, X11=X11,
                X22=X22, q_eps_factor=q_eps_factor, L_objective=objective, kalman_q=kalman_q,
                kalman_w0=kalman_w0, u_weight=u_weight, reference=reference, requirements=requirements)
    canonical = {
        "prefix": prefix,
        "states": [s.__dict__ for s in states], "inputs": [s.__dict__ for s in inputs],
        "outputs": [s.__dict__ for s in outputs], "regulated": [s.__dict__ for s in regulated],
        "Ap": Ap.tolist(), "Bp": Bp.tolist(), "Cp": Cp.tolist(), "Cpz": Cpz.tolist(), "Dpz": Dpz.tolist(),
        "lqr": {"Q": lqr_Q.tolist(), "R": lqr_R.tolist()},
        "adaptive": {"omega": omega, "lambda_sign": lambda_sign.tolist(), "gamma": gamma.tolist(),
                     "theta_max": theta_max, "deadzone": deadzone},
        "tuning": {"X11": X11.tolist(), "X22": "eq34" if X22 is None else X22.tolist(),
                   "q_eps_factor": q_eps_factor, "u_weight": u_weight,
                   "L": {"objective": objective, "kalman_q": kalman_q, "kalman_w0": kalman_w0}},
        "requirements": requirements.as_dict(),
    }
    return axis, canonical


def _requirements(r: _Reader) -> Requirements:
    d = Requirements()
    out = {}
    for key in ("gain_margin_db", "phase_margin_deg"):
        out[key] = r.number(key, default=getattr(d, key), nonneg=True)
    for key in ("margins", "flight_check"):
        out[key] = r.string(key, default=getattr(d, key))
        if out[key] not in ON_FAIL:
            raise r.error(key, f"expected one of {', '.join(ON_FAIL)}, got {out[key]!r}")
    out["effectiveness"] = r.number("effectiveness", default=d.effectiveness, positive=True)
    if out["effectiveness"] > 1.0:
        raise r.error("effectiveness", f"the uncertain control effectiveness is a fraction of the nominal one, at most "
                                       f"1, got {out['effectiveness']:g}")
    for key in ("overshoot_pct", "settling_s", "duration_s"):
        if key in r.table:
            out[key] = r.number(key, positive=True)
    out["trim_headroom"] = r.number("trim_headroom", default=d.trim_headroom, positive=True)
    if out["trim_headroom"] > 1.0:
        raise r.error("trim_headroom", f"a share of the travel, at most 1, got {out['trim_headroom']:g}")
    r.finish()
    return Requirements(**out)


def _reference(r: _Reader) -> dict:
    """Optional published margins: {loop: {"gain_margin_db": [lo, hi], "phase_margin_deg": x}} (inf allowed)."""
    out: dict = {}
    for loop in sorted(r.table):
        if loop == "source":
            out["source"] = r.string("source")
            continue
        if loop not in ("state_feedback", "output_feedback", "classical"):
            raise r.error(loop, "unknown key (expected state_feedback, output_feedback, classical, source)")
        t = r.sub(loop)
        gm = t.raw("gain_margin_db")
        if not (isinstance(gm, list) and len(gm) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                              and not math.isnan(v) for v in gm)):
            raise t.error("gain_margin_db", "expected [lo, hi] in dB (inf allowed)")
        out[loop] = {"gain_margin_db": [float(v) for v in gm], "phase_margin_deg": t.number("phase_margin_deg")}
        t.finish()
    return out


#: The optional [plant] table: which nonlinear plant the file was linearised from, so that the SIL can rebuild it.
PLANT_FDMS = ("ghv", "jsbsim")
PLANT_STRINGS = ("fdm", "aircraft", "aircraft_dir")
PLANT_NUMBERS = ("gamma_deg", "fallback_limit_deg", "fallback_rate_deg_s", "rate_hz", "max_residual_g")


def _plant(r: _Reader) -> dict[str, Any]:
    if not r.table:
        return {}
    out: dict[str, Any] = {"fdm": r.string("fdm")}
    if out["fdm"] not in PLANT_FDMS:
        raise r.error("fdm", f"expected one of {', '.join(PLANT_FDMS)}, got {out['fdm']!r}")
    for key in PLANT_STRINGS[1:]:
        if key in r.table:
            out[key] = r.string(key)
    if out["fdm"] == "jsbsim" and "aircraft" not in out:
        raise r.error("aircraft", "required with fdm = \"jsbsim\"")
    for key in PLANT_NUMBERS:
        if key in r.table:
            out[key] = r.number(key)
    r.finish()
    return out


def load(path: str | Path) -> Vehicle:
    """Load and validate a design file.

    Parameters
    ----------
    path : str or Path
        TOML design file. A file may start from another with ``extends = "other.toml"`` (a path relative to
        it) and override tables or keys; the result is validated as a whole.

    Returns
    -------
    Vehicle

    Raises
    ------
    DesignFileError
        With the file and key path of the first problem found.
    """
    path = Path(path)
    src = str(path)
    data = tomlio.read_extending(path, DesignFileError, "file")
    r = _Reader(src, data, "")
    schema = r.raw("schema", SCHEMA_VERSION)
    if schema != SCHEMA_VERSION:
        raise r.error("schema", f"unsupported schema {schema!r}, this crmgen reads {SCHEMA_VERSION}")
    vehicle = r.string("vehicle")
    if not vehicle.isidentifier():
        raise r.error("vehicle", f"{vehicle!r} must be an identifier")
    description = r.string("description", default=vehicle)
    cond_r = r.sub("condition", optional=True)
    condition = {k: cond_r.number(k) for k in sorted(cond_r.table)}
    plant = _plant(r.sub("plant", optional=True))
    fc = r.sub("flight_code")
    rate_hz = fc.number("rate_hz", positive=True)
    _check_period_us(fc, rate_hz)
    fc.finish()
    if "rate_hz" in plant:
        # the SIL's lockstep steps the plant a whole number of its own steps per flight-code period
        ratio = plant["rate_hz"] / rate_hz
        if not (plant["rate_hz"] > 0 and ratio >= 1 and abs(ratio - round(ratio)) <= 1e-9 * ratio):
            raise DesignFileError(f"{r.src}: plant.rate_hz: {plant['rate_hz']:g} Hz is not a whole multiple of "
                                  f"flight_code.rate_hz {rate_hz:g} Hz")
    axes_r = r.sub("axes")
    if not axes_r.table:
        raise axes_r.error(None, "no axes defined")
    axes: dict[str, Axis] = {}
    canon_axes: dict[str, Any] = {}
    prefixes: set[str] = set()
    for name in axes_r.table:
        if not name.isidentifier():
            raise axes_r.error(name, "axis name must be an identifier")
        axis, canon = _axis(axes_r.sub(name), name)
        if axis.prefix in prefixes:
            raise axes_r.error(f"{name}.prefix", f"prefix {axis.prefix!r} used by two axes")
        prefixes.add(axis.prefix)
        axes[name] = axis
        canon_axes[name] = canon
    axes_r.finish()
    r.finish()
    canonical = {"schema": SCHEMA_VERSION, "vehicle": vehicle, "description": description,
                 "condition": condition, "flight_code": {"rate_hz": rate_hz}, "axes": canon_axes}
    if plant:
        canonical["plant"] = plant
    return Vehicle(path=src, vehicle=vehicle, description=description, condition=condition, rate_hz=rate_hz,
                   axes=axes, canonical=canonical, plant=plant)
