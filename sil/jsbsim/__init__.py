"""A JSBSim aircraft as a plant of the SIL (beside the GHV of sil.plant): a generated pass-through copy of the
aircraft (aircraft.py), the plant (plant.py), its trim (trim.py) and its linearisation (linearize.py). The plant
in the project's words: docs/jsbsim-plant.md."""

from .aircraft import AircraftError
from .plant import INITIAL, INTEGRATOR_NAME, JsbsimPlant, JsbsimUncertainty, TrimPoint

__all__ = ["AircraftError", "INITIAL", "INTEGRATOR_NAME", "JsbsimPlant", "JsbsimUncertainty", "TrimPoint"]
