"""Many vehicles stepped together (Monte Carlo campaigns): the numpy dynamics of sixdof.py over N columns.

Each vehicle has its own parameter column (its own knobs and trim thrust). The arithmetic is that of the
single-vehicle step (the same expressions, element by element), so a vehicle of a batch follows the same
trajectory as a Plant of the same configuration, to the rounding of libm against numpy's transcendental
functions. A vehicle that leaves the model is frozen at its last valid state and flagged (``lost``,
``t_lost_s``) while the others go on.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from . import sixdof
from .config import PlantConfig
from .trim import TrimPoint, trim_many


class PlantBatch:
    """N vehicles. ``x`` is (18, N), ``P`` is (NPARAM, N); the commands are (3, N) or (3,) for all."""

    def __init__(self, configs: Sequence[PlantConfig]):
        self.configs = list(configs)
        if not self.configs:
            raise ValueError("a batch needs at least one vehicle")
        rates = {c.rate_hz for c in self.configs}
        if len(rates) != 1:
            raise ValueError(f"all vehicles of a batch must share one integration rate, got {sorted(rates)}")
        self.dt_s = self.configs[0].dt_s
        self.n = len(self.configs)
        self.x = np.zeros((sixdof.NSTATE, self.n))
        self.P = np.stack([c.params(0.0) for c in self.configs], axis=1)
        self.u = np.zeros((3, self.n))
        self.lost = np.zeros(self.n, dtype=bool)
        self.t_lost_s = np.full(self.n, np.nan)
        self.t_s = 0.0
        self.trim_points: list[TrimPoint] = []

    def trim(self, mach: float = 6.0, altitude_ft: float = 80000.0) -> list[TrimPoint]:
        """Trim every vehicle (trim.trim_many), set states, thrusts and commands, reset time and losses."""
        tps = trim_many(self.configs, mach, altitude_ft)
        for k, tp in enumerate(tps):
            self.x[:, k] = tp.state
            self.P[:, k] = tp.params
            self.u[:, k] = tp.surfaces_deg
        self.lost[:] = False
        self.t_lost_s[:] = np.nan
        self.t_s = 0.0
        self.trim_points = tps
        return tps

    def step(self, u_cmd_deg: np.ndarray, dt_s: float | None = None) -> None:
        """Advance all vehicles by dt_s (whole integration steps; default one) holding the commands (deg)."""
        if dt_s is None:
            n = 1
        else:
            n = round(dt_s / self.dt_s)
            if n < 1 or not math.isclose(n * self.dt_s, dt_s, rel_tol=1e-9, abs_tol=0.0):
                raise ValueError(f"dt_s = {dt_s:g} s is not a whole multiple of the plant step {self.dt_s:g} s")
        u = np.asarray(u_cmd_deg, dtype=float).reshape(3, -1)
        if not np.all(np.isfinite(u)):
            raise ValueError("surface commands must be finite")
        self.u[:] = np.broadcast_to(u, self.u.shape)
        x = self.x
        with np.errstate(all="ignore"):
            for _ in range(n):
                xn = sixdof.rk4_step(x, self.u, self.P, self.dt_s)
                self.t_s += self.dt_s
                new = sixdof.lost(xn) & ~self.lost
                if new.any():
                    self.t_lost_s[new] = self.t_s
                    self.lost |= new
                if self.lost.any():
                    xn = np.where(self.lost, x, xn)
                x = xn
        self.x = x

    def sensors(self) -> dict[str, np.ndarray]:
        """True measurements of every vehicle (arrays of N), the channels of sensors.CHANNELS."""
        aux = np.empty((sixdof.NAUX, self.n))
        with np.errstate(all="ignore"):
            sixdof.derivative(self.x, self.u, self.P, aux)
        ia = {name: i for i, name in enumerate(sixdof.AUX)}
        x = self.x
        wrap = lambda a: (a + np.pi) % (2.0 * np.pi) - np.pi  # noqa: E731
        return {"p": x[9].copy(), "q": x[10].copy(), "r": x[11].copy(), "phi": wrap(x[6]),
                "theta": x[7].copy(), "psi": wrap(x[8]), "ax": aux[ia["fx"]], "ay": aux[ia["fy"]],
                "az": aux[ia["fz"]], "alpha": aux[ia["alpha"]], "beta": aux[ia["beta"]],
                "mach": aux[ia["mach"]], "qbar": aux[ia["qbar"]], "airspeed": aux[ia["airspeed"]],
                "altitude": aux[ia["altitude"]], "elevator": x[12].copy(), "aileron": x[13].copy(),
                "rudder": x[14].copy()}
