"""The GHV 6-DOF plant of the SIL: atmosphere, airframe, actuators, the paper's uncertainties, trim,
linearisation, sensors and a vectorised batch. The model and every assumed value: docs/ghv-model.md."""

from .config import RATE_HZ, PlantConfig
from .errors import TrimError, VehicleLost
from .plant import Plant
from .sensors import CHANNELS, SensorErrors, SensorModel
from .trim import TrimPoint, trim
from .uncertainty import Uncertainty

__all__ = ["RATE_HZ", "CHANNELS", "Plant", "PlantConfig", "SensorErrors", "SensorModel", "TrimError",
           "TrimPoint", "Uncertainty", "VehicleLost", "trim"]
