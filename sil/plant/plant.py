"""The plant the SIL flies: one GHV, trimmed, stepped at its integration rate.

    from sil.plant import Plant, PlantConfig, Uncertainty
    plant = Plant(PlantConfig(uncertainty=Uncertainty.paper()))
    tp = plant.trim(mach=6.0, altitude_ft=80000.0)     # sets the state; tp.commands_deg holds the trim
    plant.step(tp.commands_deg, 1.0 / 400.0)           # 5 RK4 steps of 0.5 ms, commands held (deg)
    y = plant.sensors()                                # dict of true measurements (sensors.CHANNELS)

``step`` runs in the compiled kernel (kernel.c through cffi) by default; ``backend="numpy"`` runs the
vectorised numpy dynamics of sixdof.py, which the batch uses too. Both give the same numbers to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from . import sixdof
from .config import PlantConfig
from .errors import VehicleLost
from .interface import Truth
from .sensors import channels, truth
from .trim import TrimPoint, trim


class Plant:
    """One vehicle. State in the layout of sixdof.STATES (ft, ft/s, rad, rad/s, deg, deg/s).

    It implements sil.plant.interface.FlightPlant, the flight core's view of a plant."""

    model = "ghv"
    #: the uncertainty knobs of sil.plant.uncertainty (scenario and campaign names)
    knobs = frozenset({"effectiveness", "cg_shift_ft", "cl_scale", "cl_scale_controls"})

    def __init__(self, config: PlantConfig | None = None, backend: str = "c"):
        self.config = config if config is not None else PlantConfig()
        if backend not in ("c", "numpy"):
            raise ValueError(f"backend must be 'c' or 'numpy', got {backend!r}")
        self.backend = backend
        self._kernel = None
        if backend == "c":
            from .kernel import load
            self._kernel = load()
        self.dt_s = self.config.dt_s
        self.limits_deg = (float(self.config.actuators.pos_max_deg),) * 3
        self.surface_limits_deg = tuple((-lim, lim) for lim in self.limits_deg)
        self.t_s = 0.0
        self.trim_point: TrimPoint | None = None
        self._sensed: dict[str, float] | None = None   # sensors() at the current state, until it changes
        # Fixed buffers: the kernel keeps pointers to them, so they are only ever written in place.
        self._x = np.zeros(sixdof.NSTATE)
        self._P = self.config.params(0.0)
        self._u = np.zeros(3)
        self._aux = np.zeros(sixdof.NAUX)
        if self._kernel is not None:
            k = self._kernel
            self._c = (k.lib.ghv_step, k.ptr(self._x), k.ptr(self._u), k.ptr(self._P))
            self._d = np.zeros(sixdof.NSTATE)   # sensors() needs only the auxiliary outputs
            self._c_aux = (k.lib.ghv_derivative, k.ptr(self._d), k.ptr(self._aux))

    # -- set-up ---------------------------------------------------------------------------------------------
    def trim(self, mach: float = 6.0, altitude_ft: float = 80000.0) -> TrimPoint:
        """Trim (trim.trim), set the state and thrust to it, and reset the time to 0."""
        tp = trim(self.config, mach, altitude_ft)
        self.trim_point = tp
        self._x[:] = tp.state
        self._P[:] = tp.params
        self._u[:] = tp.commands_deg
        self.t_s = 0.0
        self._sensed = None
        return tp

    @property
    def state(self) -> np.ndarray:
        """A copy of the state (18,)."""
        return self._x.copy()

    @state.setter
    def state(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != (sixdof.NSTATE,):
            raise ValueError(f"state must have shape ({sixdof.NSTATE},), got {x.shape}")
        self._x[:] = x
        self._sensed = None

    @property
    def params(self) -> np.ndarray:
        return self._P.copy()

    @property
    def thrust_lbf(self) -> float:
        return float(self._P[sixdof.IP["thrust"]])

    def set_thrust(self, thrust_lbf: float) -> None:
        self._P[sixdof.IP["thrust"]] = float(thrust_lbf)
        self._sensed = None

    # -- simulation -----------------------------------------------------------------------------------------
    def step(self, u_cmd_deg, dt_s: float | None = None) -> None:
        """Advance by ``dt_s`` (a whole number of integration steps; default one) holding the surface
        commands ``u_cmd_deg`` = (elevator, aileron, rudder), deg.

        Raises
        ------
        ValueError
            If dt_s is not a positive whole multiple of the integration step, or a command is not finite
            (the flight computer's glue must not pass one on).
        VehicleLost
            If the state leaves the model (the state is left at the last valid step).
        """
        n = 1 if dt_s is None else self._substeps(dt_s)
        e, a, r = u_cmd_deg
        if not (math.isfinite(e) and math.isfinite(a) and math.isfinite(r)):
            raise ValueError(f"surface commands must be finite, got {tuple(u_cmd_deg)!r}")
        u = self._u
        u[0], u[1], u[2] = e, a, r
        self._sensed = None
        if self._kernel is not None:
            fn, px, pu, pp = self._c
            ok = fn(px, pu, pp, self.dt_s, n)
            done = n if ok < 0 else ok
        else:
            x = self._x[:, None]
            P = self._P[:, None]
            uu = u[:, None]
            done = n
            for k in range(n):
                xn = sixdof.rk4_step(x, uu, P, self.dt_s)
                if sixdof.lost(xn)[0]:
                    done = k
                    break
                x = xn
            self._x[:] = x[:, 0]
        self.t_s += done * self.dt_s
        if done < n:
            raise VehicleLost(f"vehicle lost at t = {self.t_s + self.dt_s:.4f} s: state left the model "
                              f"(|theta| > 89 deg, outside the atmosphere, or non-finite)", self.t_s + self.dt_s)

    def _substeps(self, dt_s: float) -> int:
        n = round(dt_s / self.dt_s)
        if n < 1 or not math.isclose(n * self.dt_s, dt_s, rel_tol=1e-9, abs_tol=0.0):
            raise ValueError(f"dt_s = {dt_s:g} s is not a whole multiple of the plant step {self.dt_s:g} s")
        return n

    def derivative(self) -> np.ndarray:
        """State derivative at the current state and the last commands."""
        if self._kernel is not None:
            return self._kernel.derivative(self._x, self._u, self._P)
        return sixdof.derivative(self._x[:, None], self._u[:, None], self._P[:, None])[:, 0]

    def truth(self) -> Truth:
        """The true state the flight core reads (attitude, rates, incidence, surfaces)."""
        x = self._x.tolist()
        s = self._sensed if self._sensed is not None else self.sensors()
        return Truth(phi=s["phi"], theta=s["theta"], psi=s["psi"], p=s["p"], q=s["q"], r=s["r"],
                     alpha=s["alpha"], beta=s["beta"], surface_deg=(x[12], x[13], x[14]),
                     surface_rate_deg_s=(x[15], x[16], x[17]), velocity_body_ft_s=(x[3], x[4], x[5]),
                     finite=all(map(math.isfinite, x)))

    def linearize(self) -> dict:
        """The design axes' (A_p, B_p) about the last trim (linearize.jacobian: central differences of the
        dynamics in wind variables, B per deg); see sil.plant.interface."""
        from .linearize import AXES, axis_matrices, jacobian

        if self.trim_point is None:
            raise RuntimeError("linearize needs a trim first")
        A, B = jacobian(self.trim_point, self._P)
        return {axis: axis_matrices(A, B, axis) for axis in AXES}

    def sensors(self) -> dict[str, float]:
        """True (noise-free) measurements at the current state; sensors.SensorModel adds errors."""
        if self._kernel is not None:
            _, px, pu, pp = self._c
            fn, pd, pa = self._c_aux
            fn(px, pu, pp, pd, pa)
            s = channels(self._x, self._aux)
        else:
            s = truth(self._x, self._u, self._P)
        self._sensed = s   # truth() at the same state reads it (the core asks for both every tick)
        return dict(s)
