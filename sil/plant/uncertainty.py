"""The paper's uncertainties (Section V) as physical knobs of the 6-DOF, settable per run and combinable.

Each knob changes the physics, not the matrices; what it does to the linear plant of eq. (1),
x_p' = A_p x_p + B_p (Lambda u + Psi_p^T x_p), is measured by linearising (linearize.lambda_psi) and
documented in docs/ghv-model.md ("Uncertainties"), with the numbers at the chosen inertias:

- ``effectiveness`` (paper: 0.6): every control force and moment increment (the C_*de, C_*da, C_*dr terms)
  is scaled. The trim moves (the surfaces deflect 1/0.6 times as far for the same increments), alpha and the
  airframe terms do not, so Lambda = 0.6 I and Psi = 0 exactly.
- ``cg_shift_ft`` (paper: 1.6 aft, positive aft): moments taken about the new CG, M += -dx Z, N += +dx Y
  (body axes, x forward, z down). Linearised: M_alpha += -dx Z_alpha / Iyy, M_de += -dx Z_de / Iyy,
  N_beta += dx Y_beta / Izz, N_p += dx Y_p / Izz, N_r += dx Y_r / Izz, N_dr += dx Y_dr / Izz: a Psi in the
  pitch and yaw rows, and a Lambda that is no longer a multiple of I (the rudder's yaw moment changes).
  The elevator re-trims by about dx W / (Iyy |M_de|) (W the weight).
- ``roll_scale`` (paper: 0.1): the airframe rolling-moment terms C_lb, C_lp, C_lr are scaled: the p row of
  A_p is scaled, a Psi that is matched up to the small side-force and yaw entries of B_p. With
  ``roll_scale_controls`` the control rolling terms C_lda, C_ldr are scaled too, which moves the p row of B_p
  (Lambda then differs from I).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Uncertainty:
    """Physical uncertainty knobs. The defaults are the nominal vehicle."""

    effectiveness: float = 1.0        # control effectiveness, fraction of nominal (paper 0.6)
    cg_shift_ft: float = 0.0          # CG shift, ft, positive aft (paper 1.6)
    roll_scale: float = 1.0           # scale of C_lb, C_lp, C_lr (paper 0.1)
    roll_scale_controls: bool = False  # also scale C_lda, C_ldr by roll_scale

    def __post_init__(self) -> None:
        for name in ("effectiveness", "cg_shift_ft", "roll_scale"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"uncertainty {name}: expected a finite number, got {value!r}")
        if self.effectiveness <= 0.0:
            raise ValueError(f"uncertainty effectiveness: must be positive, got {self.effectiveness:g}")
        if self.roll_scale <= 0.0:
            raise ValueError(f"uncertainty roll_scale: must be positive, got {self.roll_scale:g}")

    @property
    def roll_control_scale(self) -> float:
        return self.roll_scale if self.roll_scale_controls else 1.0

    @classmethod
    def paper(cls, roll_scale_controls: bool = False) -> "Uncertainty":
        """All three of the paper's uncertainties together."""
        return cls(effectiveness=0.6, cg_shift_ft=1.6, roll_scale=0.1, roll_scale_controls=roll_scale_controls)

    def describe(self) -> str:
        parts = []
        if self.effectiveness != 1.0:
            parts.append(f"effectiveness {self.effectiveness:g}")
        if self.cg_shift_ft != 0.0:
            parts.append(f"CG {self.cg_shift_ft:g} ft aft")
        if self.roll_scale != 1.0:
            parts.append(f"C_l x {self.roll_scale:g}" + (" (airframe and controls)" if self.roll_scale_controls
                                                         else " (airframe)"))
        return ", ".join(parts) if parts else "nominal"
