"""The evaluation plan: a mechanism's frame maps flattened once for the evaluators and kernels.

The plan holds the closures first, then the tasks (a joint task's rows as coordinate maps,
x = q[i]), and the frames they read with
the closures' frames first, so that a constraints-only evaluation (the estimator, the
plant) reads fewer frames. It is frozen: made once per :class:`~.mechanism.Mechanism`,
public, and read by every evaluator.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._kernels.layout import COM_MAP, COORDINATE_MAP, FramePlan, PlanSizes
from .frames import ComTask, FrameMap, JointTask, StackedTask, Task


@dataclass(frozen=True)
class TaskSlot:
    """Where a task lies in the stacked map values: rows [start, stop), computed by the
    first ``maps`` maps of the plan."""

    start: int
    stop: int
    maps: int


@dataclass(frozen=True)
class EvaluationPlan:
    """The flattened frame maps of a mechanism.

    Attributes:
        frame_ids: Pinocchio frame ids the maps read, the closures' first.
        kernel: the arrays of :class:`~projctl._kernels.layout.FramePlan`.
        closure_frames: how many of ``frame_ids`` the closures read.
        closure_maps, maps: the number of closure maps, of all maps.
        r, rows: closure rows, all rows (closures then tasks).
        tasks: task name -> :class:`TaskSlot`; a joint task's rows are coordinate maps.
    """

    frame_ids: tuple[int, ...]
    kernel: FramePlan
    closure_frames: int
    closure_maps: int
    maps: int
    r: int
    rows: int
    tasks: Mapping[str, TaskSlot]

    def sizes(self, task: str | None = None) -> PlanSizes:
        """The counts the kernels take, with the rows of ``task`` (None: no task rows)."""
        slot = self.tasks.get(task) if task is not None else None
        start, stop = (slot.start, slot.stop) if slot is not None else (0, 0)
        return PlanSizes(self.closure_frames, len(self.frame_ids), self.closure_maps, self.maps, self.r, self.rows,
                         start, stop)


def build_plan(frame_id: Mapping[str, int], closures: Sequence[FrameMap], tasks: Mapping[str, Task]) -> EvaluationPlan:
    """The plan of these closures and tasks; ``frame_id`` maps every frame name they use to its id."""
    frames: list[int] = []

    def slot(name: str) -> int:
        fid = frame_id[name]
        if fid not in frames:
            frames.append(fid)
        return frames.index(fid)

    maps: list[FrameMap | int] = list(closures)
    for c in closures:
        slot(c.frame_a)
        if c.frame_b is not None:
            slot(c.frame_b)
    closure_frames = len(frames)
    r = sum(c.size for c in closures)
    task_slots: dict[str, TaskSlot] = {}
    row = r
    for name, t in tasks.items():
        if isinstance(t, JointTask):
            maps += [int(c) for c in t.coordinates]  # one coordinate map per component
        elif isinstance(t, StackedTask):
            maps += list(t.parts)
        else:
            maps.append(t)
        task_slots[name] = TaskSlot(row, row + t.size, len(maps))
        row += t.size
    K = len(maps)
    ints = np.zeros((K, 8), dtype=np.int64)
    S = np.zeros((K, 3, 3))
    Rt = np.zeros((K, 3, 3))
    pt = np.zeros((K, 3))
    offset = 0
    for k, fm in enumerate(maps):
        if isinstance(fm, int):  # x = q[fm] (COORDINATE_MAP): one row, Jacobian e_fm, no drift
            ints[k, :6] = (COORDINATE_MAP, -1, 1, 0, offset, fm)
            offset += 1
            continue
        if isinstance(fm, ComTask):  # x = S (c - origin): its rows, no frame
            ints[k, :5] = (COM_MAP, -1, fm.size, 0, offset)
            S[k, : fm.size] = fm.axes.T[list(fm.translation)]
            Rt[k] = np.eye(3)
            pt[k] = fm.origin
            offset += fm.size
            continue
        ia = slot(fm.frame_a)
        ib = -1 if fm.frame_b is None else slot(fm.frame_b)
        ints[k, :5] = (ia, ib, len(fm.translation), len(fm.rotation), offset)
        ints[k, 5 : 5 + len(fm.rotation)] = fm.rotation
        S[k, : len(fm.translation)] = fm.axes.T[list(fm.translation)]
        Rt[k] = fm.target.rotation
        pt[k] = fm.target.translation
        offset += fm.size
    return EvaluationPlan(tuple(int(f) for f in frames), FramePlan(ints, S, Rt, pt), closure_frames, len(closures),
                          len(maps), r, row, task_slots)
