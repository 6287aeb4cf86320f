"""Design files: load a TOML design file into a validated, immutable model.

A design file describes one vehicle at one flight condition, with one or more axes (decoupled linear plants
of the form of eq. (1)). The schema is generator/schema/design.py (its key table is README.md's "Design file").
Validation is strict: an unknown key is an error (a typo must not silently fall back to a default), every matrix
is checked for shape and finiteness, and every error names the file and the key path.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import tomlio
from .errors import DesignFileError
from .schema import design as schema
from .schema.common import validate
from .schema.design import SCHEMA_VERSION, Requirements

__all__ = ["Axis", "Requirements", "SCHEMA_VERSION", "Signal", "Vehicle", "load", "period_us"]


@dataclass(frozen=True)
class Signal:
    """A named signal with its unit and (for measurements and inputs) its declared range."""

    name: str
    unit: str
    min: float | None = None
    max: float | None = None
    rate_max: float | None = None  # inputs only: rate limit, unit/s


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


PERIOD_US_MAX = schema.PERIOD_US_MAX


def period_us(rate_hz: float) -> int:
    """The flight code's sample period in whole microseconds, for a rate that :func:`load` has accepted."""
    return round(1e6 / rate_hz)


def _signals(items, kind: str) -> tuple[Signal, ...]:
    out = []
    for s in items:
        lo = hi = rate = None
        if kind in ("input", "output"):
            lo, hi = s.min, s.max
        if kind == "input":
            rate = s.rate_max
        if kind == "regulated":
            lo, hi = s.cmd_min, s.cmd_max
        out.append(Signal(name=s.name, unit=s.unit, min=lo, max=hi, rate_max=rate))
    return tuple(out)


def _axis(a: schema.Axis, name: str) -> tuple[Axis, dict[str, Any]]:
    """The validated axis as the synthesis reads it (read-only float64 arrays) and its canonical form."""
    states = _signals(a.states, "state")
    inputs = _signals(a.inputs, "input")
    outputs = _signals(a.outputs, "output")
    regulated = _signals(a.regulated, "regulated")
    n_p, m, ell, n_e = len(states), len(inputs), len(outputs), len(regulated)
    n, p = n_p + n_e, ell + n_e
    Ap = schema.shaped("Ap", a.Ap, n_p, n_p)
    Bp = schema.shaped("Bp", a.Bp, n_p, m)
    Cp = schema.shaped("Cp", a.Cp, ell, n_p)
    Cpz = schema.shaped("Cpz", a.Cpz, n_e, n_p)
    Dpz = schema.shaped("Dpz", a.Dpz if a.Dpz is not None else [[0.0] * m for _ in range(n_e)], n_e, m)
    lqr_Q = schema.square("Q", a.lqr.Q, n)
    lqr_R = schema.square("R", a.lqr.R, m)
    lambda_sign = np.array(a.adaptive.lambda_sign, dtype=float)
    lambda_sign.setflags(write=False)
    gamma = schema.square("gamma", a.adaptive.gamma, n)
    X11 = schema.square("X11", a.tuning.X11, p - m)
    X22 = None if a.tuning.X22 == "eq34" else schema.square("X22", a.tuning.X22, n - p)
    ad, tu, lt = a.adaptive, a.tuning, a.tuning.L
    axis = Axis(name=name, prefix=a.prefix, states=states, inputs=inputs, outputs=outputs, regulated=regulated,
                Ap=Ap, Bp=Bp, Cp=Cp, Cpz=Cpz, Dpz=Dpz, lqr_Q=lqr_Q, lqr_R=lqr_R, omega=ad.omega,
                lambda_sign=lambda_sign, gamma=gamma, theta_max=ad.theta_max, deadzone=ad.deadzone, X11=X11,
                X22=X22, q_eps_factor=tu.q_eps_factor, L_objective=lt.objective, kalman_q=lt.kalman_q,
                kalman_w0=lt.kalman_w0, u_weight=tu.u_weight, reference=a.reference.as_dict(),
                requirements=a.requirements)
    canonical = {
        "prefix": a.prefix,
        "states": [s.__dict__ for s in states], "inputs": [s.__dict__ for s in inputs],
        "outputs": [s.__dict__ for s in outputs], "regulated": [s.__dict__ for s in regulated],
        "Ap": Ap.tolist(), "Bp": Bp.tolist(), "Cp": Cp.tolist(), "Cpz": Cpz.tolist(), "Dpz": Dpz.tolist(),
        "lqr": {"Q": lqr_Q.tolist(), "R": lqr_R.tolist()},
        "adaptive": {"omega": ad.omega, "lambda_sign": lambda_sign.tolist(), "gamma": gamma.tolist(),
                     "theta_max": ad.theta_max, "deadzone": ad.deadzone},
        "tuning": {"X11": X11.tolist(), "X22": "eq34" if X22 is None else X22.tolist(),
                   "q_eps_factor": tu.q_eps_factor, "u_weight": tu.u_weight,
                   "L": {"objective": lt.objective, "kalman_q": lt.kalman_q, "kalman_w0": lt.kalman_w0}},
        "requirements": a.requirements.as_dict(),
    }
    return axis, canonical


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
    doc = validate(schema.Design, data, src, DesignFileError)
    axes: dict[str, Axis] = {}
    canon_axes: dict[str, Any] = {}
    for name, a in doc.axes.items():
        axes[name], canon_axes[name] = _axis(a, name)
    condition = {k: doc.condition[k] for k in sorted(doc.condition)}
    plant = doc.plant.as_dict() if doc.plant is not None else {}
    description = doc.description if doc.description is not None else doc.vehicle
    rate_hz = doc.flight_code.rate_hz
    canonical = {"schema": SCHEMA_VERSION, "vehicle": doc.vehicle, "description": description,
                 "condition": condition, "flight_code": {"rate_hz": rate_hz}, "axes": canon_axes}
    if plant:
        canonical["plant"] = plant
    return Vehicle(path=src, vehicle=doc.vehicle, description=description, condition=condition, rate_hz=rate_hz,
                   axes=axes, canonical=canonical, plant=plant)
