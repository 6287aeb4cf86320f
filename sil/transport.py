"""What the flight core (sil/flight.py) asks of a transport between the plant and the flight computer: the
direct batch step (sil/direct.py), the in-process FCU on a virtual CAN bus (sil/inproc.py) and the FCU in its
own process behind the HIL link (sil/hil.py) all provide it."""

from __future__ import annotations

from typing import Any, Protocol


class Transport(Protocol):
    gcs_addr: Any                   # where the FCU's ground link listens (None: no ground link)

    def start(self, u_trim_deg, y_trim, limits_deg, phi_cmd_rad, q_cmd_rad_s, adapt,
              surface_limits_deg=None) -> None:
        """Start the flight computer about its trim, with the first set-point."""

    def set_ground(self, addr) -> None:
        """Where the SIL's own ground station listens."""

    def pump_ground(self, timeout_s: float = 0.0) -> None:
        """Let ground traffic through (the FCU's answers to the ground station)."""

    def exchange(self, k: int, t_s: float, t_us: int, sample: dict, truth) -> list[float]:
        """One flight-code period: the sensor sample in, the surface commands out (deg)."""
        ...

    def finish(self, ground) -> dict[str, int]:
        """Stop the flight computer; its counters."""
        ...

    def files(self) -> dict[str, str]:
        """The logs the transport wrote, by name."""
        ...

    def close(self) -> None:
        """Release what the transport holds."""
