"""The model layer: a mechanism's description (frames, closures, tasks), its evaluation plan
and evaluators, the evaluated state, assembly, robot files and diagnostics."""

from .frames import Closure, FrameMap, FrameTask, JointTask, Task
from .mechanism import Mechanism
from .state import ConsistentState, State, TaskState

__all__ = ["Closure", "ConsistentState", "FrameMap", "FrameTask", "JointTask", "Mechanism", "State", "Task",
           "TaskState"]
