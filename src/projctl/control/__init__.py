"""The control layer: the laws, the step's output, the passive-joint estimator, trajectories,
baselines; the compiled step is the core's controller (``projctl._core.Controller``)."""

from .baselines import reduced_torque, unprojected_torque
from .choices import Bounded, Consistent, MinMax, MinNorm, Paper, Preloaded, Weighted
from .estimator import PassiveJointEstimator
from .laws import SetpointController, TrackingController
from .output import ControlOutput
from .preload import PreloadSchedule
from .trajectory import (Constant, MinimumJerk, SampledTrajectory, Sinusoid, Target, Trajectory, Waypoints,
                         explicit_target, sine_target, trajectory_from_spec)

__all__ = [
    "Bounded",
    "Consistent",
    "Constant",
    "ControlOutput",
    "MinMax",
    "MinNorm",
    "MinimumJerk",
    "Paper",
    "Preloaded",
    "SampledTrajectory",
    "PassiveJointEstimator",
    "PreloadSchedule",
    "SetpointController",
    "Sinusoid",
    "Target",
    "Trajectory",
    "TrackingController",
    "Waypoints",
    "Weighted",
    "reduced_torque",
    "explicit_target",
    "sine_target",
    "trajectory_from_spec",
    "unprojected_torque",
]
