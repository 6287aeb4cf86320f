"""Errors of the plant. User-facing ones derive from CrmgenError (one line, exit 2 at the CLI)."""

from generator.errors import CrmgenError


class TrimError(CrmgenError, RuntimeError):
    """No trim: the solver did not converge, or the trim needs a surface beyond its limit."""


class PlantBuildError(CrmgenError, RuntimeError):
    """The compiled kernel could not be built (no C compiler, or cffi failed)."""


class VehicleLost(RuntimeError):
    """The state left the model (non-finite, |theta| > 89 deg, or outside the atmosphere): the vehicle is lost.

    A simulation outcome, not a user error: a scenario catches it and reports the loss and its time.
    """

    def __init__(self, message: str, t_s: float):
        super().__init__(message)
        self.t_s = t_s
