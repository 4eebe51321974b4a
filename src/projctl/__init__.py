"""projctl: projection-based control of parallel manipulators (F. Aghili).

The mechanism is cut into an open tree plus loop-closure constraints A q_dot = 0;
control torques are projected onto the constraint tangent space with
P = 1 - A^+ A and allocated to the actuators with the minimum norm, or the best
within their limits; passive joints are estimated from the active encoders.
"""

from .allocation import Allocation
from .errors import (
    AssemblyError,
    AssumptionError,
    InputError,
    ModelError,
    ProjctlError,
    SimulationError,
)
from .projection import Projection

__version__ = "0.1.0"

__all__ = [
    "Allocation",
    "AssemblyError",
    "AssumptionError",
    "InputError",
    "ModelError",
    "ProjctlError",
    "Projection",
    "SimulationError",
]

from . import mechanisms  # noqa: E402
from .control import (  # noqa: E402
    Constant,
    MinimumJerk,
    PassiveJointEstimator,
    SetpointController,
    Sinusoid,
    TrackingController,
)
from .mechanism import Closure, FrameTask, JointTask, Mechanism, State  # noqa: E402
from .simulation import Encoder, PlantSettings, Results, simulate  # noqa: E402

__all__ += [
    "Closure",
    "Constant",
    "Encoder",
    "FrameTask",
    "JointTask",
    "Mechanism",
    "MinimumJerk",
    "PassiveJointEstimator",
    "PlantSettings",
    "Results",
    "SetpointController",
    "Sinusoid",
    "State",
    "TrackingController",
    "mechanisms",
    "simulate",
]
