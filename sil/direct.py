"""Direct mode: the flight code without the bus stack, for campaigns.

No CAN, no MAVLink, no ground station: each tick the sample (float32) goes straight to the flight code's
batch step with one vehicle (sil/campaign/batch.c.j2's ``cb_step``, whose conversions, trim and step are the
FCU adapter's own macros, sil/fcu/fcu_axes_common.j2), and the set-points are handed to it directly. This is
what a campaign flies on a plant that has no batch kernel of its own (a JSBSim aircraft), and what
``sim.fly_single`` checks the GHV batch against.
"""

from __future__ import annotations

import numpy as np

from generator.errors import CrmgenError

from .build import COMMANDS, SIGNALS, SURFACES


class TrimRefused(CrmgenError, RuntimeError):
    """The flight code refused the trim it was given (outside the design's declared ranges): not flown."""

    def __init__(self, message: str, n_axes: int):
        super().__init__(message)
        self.n_axes = n_axes


class Direct:
    def __init__(self, lib):
        self.lib = lib   # sil.campaign.cbatch.BatchLib
        self._veh_mem, self._veh = lib.vehicles(1)
        n_axes = len(lib.axes)
        self.sig = np.zeros((1, len(SIGNALS)), dtype=np.float32)
        self.cmd = np.zeros((1, len(COMMANDS)), dtype=np.float32)
        self.adapt = np.zeros(1, dtype=np.uint8)
        self.u = np.zeros((1, len(SURFACES)), dtype=np.float32)
        self.theta = np.zeros((1, n_axes), dtype=np.float32)     # ||Theta||_F per axis (manifest order)
        self.faults = np.zeros((1, n_axes), dtype=np.uint32)     # refused inputs per axis
        p = lib.ptr
        self._args = (self._veh, 1, p(self.sig, "float"), p(self.cmd, "float"), p(self.adapt, "uint8_t"),
                      p(self.u, "float"), p(self.theta, "float"), p(self.faults, "uint32_t"))
        self.steps = 0
        self.gcs_addr = None

    def start(self, u_trim_deg, y_trim, limits_deg, phi_cmd_rad, q_cmd_rad_s, adapt,
              surface_limits_deg=None) -> None:
        lib = self.lib
        y32 = np.array([[y_trim.get(s, 0.0) for s in SIGNALS]], dtype=np.float32)
        u32 = np.asarray(u_trim_deg, dtype=np.float32).reshape(1, -1).copy()
        refused = np.zeros(1, dtype=np.uint8)
        lib.lib.cb_init(self._veh, 1, lib.ptr(y32, "float"), lib.ptr(u32, "float"), lib.ptr(refused, "uint8_t"))
        if refused[0]:
            raise TrimRefused(f"{int(refused[0])} axis/axes refused the trim (u_trim {list(u_trim_deg)} deg): "
                              f"outside the design's declared ranges", int(refused[0]))
        self.setpoint(phi_cmd_rad, q_cmd_rad_s, adapt)

    def setpoint(self, phi_cmd_rad: float, q_cmd_rad_s: float, adapt: bool) -> int:
        self.cmd[0] = (phi_cmd_rad, q_cmd_rad_s)
        self.adapt[0] = 1 if adapt else 0
        return 0

    def set_ground(self, addr) -> None:
        """No ground link."""

    def pump_ground(self, timeout_s: float = 0.0) -> None:
        """No ground link."""

    def exchange(self, k: int, t_s: float, t_us: int, sample: dict, truth) -> list[float]:
        self.sig[0] = [sample[n] for n in SIGNALS]
        self.lib.lib.cb_step(*self._args)
        self.steps += 1
        return [float(v) for v in self.u[0]]

    def finish(self, ground) -> dict[str, int]:
        out = {"fcu_steps": self.steps}
        for i, name in enumerate(self.lib.axes):
            out[f"fcu_faults_{name}"] = int(self.faults[0, i])
        return out

    def files(self) -> dict[str, str]:
        return {}

    def close(self) -> None:
        """Nothing to close: the vehicle's memory goes with the object."""
