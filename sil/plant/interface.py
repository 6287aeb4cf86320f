"""What the SIL's flight core asks of a plant. The GHV (``sil.plant.Plant``) and a JSBSim aircraft
(``sil.jsbsim.JsbsimPlant``) both implement it, so one lockstep loop (``sil.flight``) flies either.

A plant is one vehicle with its state. The flight core

- trims it at the flight condition of the design the flight code was generated from (``trim``), which sets
  the state and returns the trim's surface commands;
- reads ``sensors()`` (true values of ``sensors.CHANNELS``; sensor errors are the core's ``SensorModel``),
  and ``truth()`` (attitude, rates, incidence and the surfaces, for metrics, the envelope and servo feedback);
- steps it with the flight code's surface commands (deg, order ``SURFACES``) held over a whole number of the
  plant's own integration steps (``step``), which raises ``VehicleLost`` when the state leaves the model;
- and, for the design side, linearises it about the trim into the design file's axes (``linearize``).

The uncertainty knobs a plant supports are named in ``knobs``; a scenario or campaign that sets another one is
refused with the knob's name rather than silently flown nominal.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

#: The surfaces the flight computer commands, in the order of every command vector (deg).
SURFACES = ("elevator", "aileron", "rudder")

#: Every uncertainty knob a plant may support (sil.plant.uncertainty; the JSBSim plant documents its own).
KNOBS = ("effectiveness", "effectiveness_elevator", "effectiveness_aileron", "effectiveness_rudder",
         "cg_shift_ft", "mass_scale", "cl_scale", "cl_scale_controls")


class Truth(NamedTuple):
    """The true state the core reads each tick (rad, rad/s, deg, deg/s). A NamedTuple: one is made every tick,
    three times cheaper than a frozen dataclass."""

    phi: float
    theta: float
    psi: float
    p: float
    q: float
    r: float
    alpha: float
    beta: float
    surface_deg: tuple[float, float, float]          # positions, order SURFACES
    surface_rate_deg_s: tuple[float, float, float]
    velocity_body_ft_s: tuple[float, float, float]   # u, v, w (body axes)
    finite: bool                                     # every state variable finite


@dataclass(frozen=True)
class Trim:
    """What the core needs of a trim: the surface commands that hold it (deg, order SURFACES), the angle of
    attack (rad: campaigns measure alpha's excursion from it), a one-line description for the logs (with the
    residual, and whether it is a frozen-point trim)."""

    commands_deg: tuple[float, float, float]
    alpha_rad: float
    summary: str


@runtime_checkable
class FlightPlant(Protocol):
    #: "ghv" or "jsbsim:<aircraft>"
    model: str
    #: surface travel per side, deg: (min, max) each, order SURFACES (a surface may move further one way)
    surface_limits_deg: tuple[tuple[float, float], ...]
    #: the larger side of each surface's travel, deg, order SURFACES: the scale of the FCU's normalised servo
    #: commands (HIL) and of its SURF_LIM parameters
    limits_deg: tuple[float, float, float]
    #: the plant's integration step, s: ``step(u, dt_s)`` needs dt_s a whole multiple of it
    dt_s: float
    #: the uncertainty knobs this plant implements (a subset of KNOBS)
    knobs: frozenset[str]

    def trim(self, mach: float, altitude_ft: float) -> Trim: ...

    def step(self, u_cmd_deg, dt_s: float) -> None: ...

    def sensors(self) -> dict[str, float]: ...

    def truth(self) -> Truth: ...

    def linearize(self) -> dict:
        """The design axes' (A_p, B_p) about the last trim: {"longitudinal": ((alpha, q) x (elevator)),
        "lateral": ((beta, p, r, phi) x (aileron, rudder))}, rad, rad/s, B per deg of surface."""
