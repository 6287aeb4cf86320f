"""Surface actuators (Table 1 of the paper): second order, zeta 0.7, wn 150 rad/s, +-30 deg, +-100 deg/s.

The dynamics (sixdof.derivative, mirrored in kernel.c) are a rate-limited second-order model with the limits
inside the dynamics:

    rate_demand = clip(wn / (2 zeta) * (clip(cmd, +-pos_max) - pos), +-rate_max)
    pos'  = rate
    rate' = 2 zeta wn (rate_demand - rate)

Unlimited this is exactly pos'' = wn^2 (cmd - pos) - 2 zeta wn pos'. When the demand saturates, the rate
follows +-rate_max with the actuator's own lag (1 / (2 zeta wn) = 4.8 ms) and never exceeds it. The position
command is limited, and after every integration step a surface at a stop stays there (its rate is zeroed if it
pushes outward; sixdof.limit_actuators), so the 4.6 % overshoot of a zeta = 0.7 second-order response cannot
carry a surface past its stop.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Actuators:
    """Parameters shared by the three surfaces (elevator, aileron, rudder)."""

    wn_rad_s: float = 150.0
    zeta: float = 0.7
    pos_max_deg: float = 30.0
    rate_max_deg_s: float = 100.0
