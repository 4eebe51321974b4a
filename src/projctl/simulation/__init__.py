"""Constrained dynamics, plants and the sampled-data loop."""

from .dynamics import constrained_acceleration
from .loop import Encoder, simulate
from .plant import InternalPlant, PlantSettings
from .results import Results

__all__ = ["Encoder", "InternalPlant", "PlantSettings", "Results", "constrained_acceleration", "simulate"]
