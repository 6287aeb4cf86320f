"""Sensors: what the design measures (q; p, r, phi) and what a flight computer reads.

``truth`` gives the exact values of every channel at a state. ``SensorModel`` adds, per channel, a constant
bias, white Gaussian noise (seeded numpy Generator, so a run is repeatable) and a delay of a whole number of
samples at the rate it is read (e.g. 400 Hz). Channels (units):

    p q r              body rates, rad/s (gyros)
    phi theta psi      Euler attitude, rad (phi and psi wrapped to [-pi, pi))
    ax ay az           specific force at the CG, body axes, ft/s^2 (accelerometers: aero + thrust, no gravity)
    alpha beta         incidence angles, rad (air data)
    mach qbar airspeed altitude   air data: -, lbf/ft^2, ft/s, ft
    elevator aileron rudder       surface positions, deg
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .sixdof import AUX, NAUX, derivative

CHANNELS = ("p", "q", "r", "phi", "theta", "psi", "ax", "ay", "az", "alpha", "beta", "mach", "qbar",
            "airspeed", "altitude", "elevator", "aileron", "rudder")
_AUX = {name: i for i, name in enumerate(AUX)}
_FX, _FY, _FZ, _ALPHA, _BETA, _MACH, _QBAR, _AIRSPEED, _ALTITUDE = (
    _AUX[n] for n in ("fx", "fy", "fz", "alpha", "beta", "mach", "qbar", "airspeed", "altitude"))


def truth(x: np.ndarray, u: np.ndarray, P: np.ndarray) -> dict[str, float]:
    """Exact value of every channel at state x (18,), commands u (3,), parameters P."""
    aux = np.empty((NAUX, 1))
    derivative(x[:, None], u[:, None], P[:, None], aux)
    return channels(x, aux[:, 0])


def _wrap(angle: float) -> float:
    """Angle in [-pi, pi): the state's Euler angles are continuous, a sensor reports them wrapped."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def channels(x: np.ndarray, a: np.ndarray) -> dict[str, float]:
    """Every channel from a state x (18,) and the derivative's auxiliary outputs a (NAUX,)."""
    x, a = x.tolist(), a.tolist()   # Python floats: cheaper to index than numpy scalars
    return {"p": x[9], "q": x[10], "r": x[11],
            "phi": _wrap(x[6]), "theta": x[7], "psi": _wrap(x[8]),
            "ax": a[_FX], "ay": a[_FY], "az": a[_FZ],
            "alpha": a[_ALPHA], "beta": a[_BETA], "mach": a[_MACH],
            "qbar": a[_QBAR], "airspeed": a[_AIRSPEED], "altitude": a[_ALTITUDE],
            "elevator": x[12], "aileron": x[13], "rudder": x[14]}


@dataclass(frozen=True)
class SensorErrors:
    """Per-channel errors: noise standard deviation and bias in the channel's unit, common delay in s."""

    noise: dict[str, float] = field(default_factory=dict)
    bias: dict[str, float] = field(default_factory=dict)
    delay_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for kind in ("noise", "bias"):
            for name, value in getattr(self, kind).items():
                if name not in CHANNELS:
                    raise ValueError(f"sensor {kind}: unknown channel {name!r} (channels: {', '.join(CHANNELS)})")
                if not math.isfinite(value) or (kind == "noise" and value < 0.0):
                    what = "finite non-negative" if kind == "noise" else "finite"
                    raise ValueError(f"sensor {kind}.{name}: expected a {what} number, got {value!r}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0.0):
            raise ValueError(f"sensor delay_s: expected a non-negative number, got {self.delay_s!r}")


class SensorModel:
    """Reads of a sensor suite at a fixed rate: delayed truth + bias + noise, deterministic for a seed.

    The delay is rounded to whole samples at ``rate_hz``; until the delay line has filled, the first value
    read is repeated (the sensors power up on the trimmed vehicle).
    """

    def __init__(self, errors: SensorErrors = SensorErrors(), rate_hz: float = 400.0):
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"sensor rate_hz: expected a positive number, got {rate_hz!r}")
        self.errors = errors
        self.rate_hz = rate_hz
        self.delay_samples = int(round(errors.delay_s * rate_hz))
        self._rng = np.random.default_rng(errors.seed)
        self._line: deque[dict[str, float]] = deque(maxlen=self.delay_samples + 1)
        self._noisy = tuple(sorted(errors.noise))

    def read(self, true_values: dict[str, float]) -> dict[str, float]:
        """One sample: push the truth, return the delayed, biased, noisy measurement of every channel."""
        if not self._line:
            for _ in range(self.delay_samples):
                self._line.append(dict(true_values))
        self._line.append(dict(true_values))
        out = dict(self._line[0])
        for name, b in self.errors.bias.items():
            out[name] += b
        if self._noisy:
            draws = self._rng.standard_normal(len(self._noisy))
            for name, z in zip(self._noisy, draws):
                out[name] += self.errors.noise[name] * float(z)
        return out
