"""projctl: projection-based control of parallel manipulators (F. Aghili).

The mechanism is cut into an open tree plus loop-closure constraints A q_dot = 0;
control torques are projected onto the constraint tangent space with
P = 1 - A^+ A and allocated to the actuators with the minimum norm, or the best
within their limits; passive joints are estimated from the active encoders.

The layers (``docs/architecture.md``), each importing only those below it:
:mod:`projctl.core` (projection, allocation, tolerance; no Pinocchio),
:mod:`projctl.model` (mechanisms on Pinocchio, evaluators, robot files),
:mod:`projctl.mechanisms` (built-ins), :mod:`projctl.control` (laws, estimator,
trajectories), :mod:`projctl.simulation` (plants, the loop), and the applications in
:mod:`projctl.apps` (command line, benchmarks, the paper's experiment).

The names below load their layer on first use: ``import projctl`` alone compiles nothing.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import (
    AssemblyError,
    AssumptionError,
    InputError,
    ModelError,
    ProjctlError,
    SimulationError,
)

def cmake_dir() -> str:
    """The folder of projctl's CMake config, for ``find_package(projctl)`` in a C++ project
    (``-DCMAKE_PREFIX_PATH=$(projctl cmake-dir)``): the compiled core's library and headers,
    installed with the package."""
    from ._kernels.install import cmake_dir as _cmake_dir

    return _cmake_dir()


# name -> the module that defines it
_LAZY = {
    "Allocation": "projctl.core.allocation",
    "AllocationOptions": "projctl.core.allocation",
    "Preload": "projctl.core.allocation",
    "PreloadSchedule": "projctl.control.preload",
    "DeadZone": "projctl.simulation.backlash",
    "plan_preload": "projctl.simulation.backlash",
    "Projection": "projctl.core.projection",
    "Closure": "projctl.model.frames",
    "FrameTask": "projctl.model.frames",
    "JointTask": "projctl.model.frames",
    "Mechanism": "projctl.model.mechanism",
    "State": "projctl.model.state",
    "ConsistentState": "projctl.model.state",
    "load_robot": "projctl.model.files",
    "ControlOutput": "projctl.control.output",
    "PassiveJointEstimator": "projctl.control.estimator",
    "SetpointController": "projctl.control.laws",
    "TrackingController": "projctl.control.laws",
    "Consistent": "projctl.control.choices",
    "Paper": "projctl.control.choices",
    "MinNorm": "projctl.control.choices",
    "Bounded": "projctl.control.choices",
    "MinMax": "projctl.control.choices",
    "Weighted": "projctl.control.choices",
    "Preloaded": "projctl.control.choices",
    "Constant": "projctl.control.trajectory",
    "MinimumJerk": "projctl.control.trajectory",
    "Sinusoid": "projctl.control.trajectory",
    "Trajectory": "projctl.control.trajectory",
    "Waypoints": "projctl.control.trajectory",
    "SampledTrajectory": "projctl.control.trajectory",
    "Encoder": "projctl.simulation.loop",
    "simulate": "projctl.simulation.loop",
    "PlantSettings": "projctl.simulation.plant",
    "Results": "projctl.simulation.results",
}
_SUBPACKAGES = ("core", "model", "mechanisms", "control", "simulation", "testing", "apps")

__all__ = [
    "Allocation", "AllocationOptions", "AssemblyError", "AssumptionError", "Bounded", "Closure", "Consistent",
    "ConsistentState", "Constant", "MinMax", "MinNorm", "Paper", "Preloaded", "Weighted",
    "ControlOutput", "DeadZone", "Encoder", "FrameTask", "InputError", "JointTask", "Mechanism", "MinimumJerk",
    "ModelError", "PassiveJointEstimator", "PlantSettings", "Preload", "PreloadSchedule", "ProjctlError", "Projection",
    "Results", "SampledTrajectory", "SetpointController", "SimulationError", "Sinusoid", "State", "TrackingController",
    "Trajectory", "Waypoints", "load_robot", "mechanisms", "plan_preload", "simulate",
]
assert set(__all__) == set(_LAZY) | {"mechanisms", "AssemblyError", "AssumptionError", "InputError", "ModelError",
                                     "ProjctlError", "SimulationError"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f"projctl.{name}")
    if name == "__version__":  # the installed package's (pyproject.toml, the one source)
        from importlib.metadata import version

        globals()[name] = value = version("projctl")
        return value
    raise AttributeError(f"module 'projctl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_SUBPACKAGES))


if TYPE_CHECKING:  # pragma: no cover
    from . import mechanisms
    from .control.estimator import PassiveJointEstimator
    from .control.laws import SetpointController, TrackingController
    from .control.output import ControlOutput
    from .control.trajectory import Constant, MinimumJerk, SampledTrajectory, Sinusoid, Trajectory, Waypoints
    from .core.allocation import Allocation
    from .core.projection import Projection
    from .model.files import load_robot
    from .model.frames import Closure, FrameTask, JointTask
    from .model.mechanism import Mechanism
    from .model.state import ConsistentState, State
    from .simulation.loop import Encoder, simulate
    from .simulation.plant import PlantSettings
    from .simulation.results import Results
