"""Controllers, the passive-joint estimator and trajectories."""

from .baselines import reduced_torque, unprojected_torque
from .estimator import PassiveJointEstimator
from .laws import ControlOutput, SetpointController, TrackingController
from .trajectory import Constant, MinimumJerk, Sinusoid

__all__ = [
    "Constant",
    "ControlOutput",
    "MinimumJerk",
    "PassiveJointEstimator",
    "SetpointController",
    "Sinusoid",
    "TrackingController",
    "reduced_torque",
    "unprojected_torque",
]
