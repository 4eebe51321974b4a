"""Constrained dynamics, plants and the sampled-data loop."""

from .backlash import DeadZone, PreloadPlan, plan_preload, time_in_band, zero_crossings
from .dynamics import constrained_acceleration
from .loop import Encoder, simulate
from .plant import InternalPlant, PlantSettings
from .results import Results

__all__ = ["DeadZone", "Encoder", "InternalPlant", "PlantSettings", "PreloadPlan", "Results", "constrained_acceleration",
           "plan_preload", "simulate", "time_in_band", "zero_crossings"]
