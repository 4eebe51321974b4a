"""The control layer: the laws, the step's output, the passive-joint estimator, trajectories,
baselines, and the compiled step (:mod:`.fused`)."""

from .baselines import reduced_torque, unprojected_torque
from .estimator import PassiveJointEstimator
from .laws import SetpointController, TrackingController
from .output import ControlOutput
from .trajectory import Constant, MinimumJerk, Sinusoid, Target, Trajectory, explicit_target, sine_target

__all__ = [
    "Constant",
    "ControlOutput",
    "MinimumJerk",
    "PassiveJointEstimator",
    "SetpointController",
    "Sinusoid",
    "Target",
    "Trajectory",
    "TrackingController",
    "reduced_torque",
    "explicit_target",
    "sine_target",
    "unprojected_torque",
]
