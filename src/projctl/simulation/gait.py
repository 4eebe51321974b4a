r"""Legged motions as phases: a contact set, a task and its trajectory, one after another.

A phase is one closure set (the feet in contact) held for a while: the mechanism of that set
(:func:`projctl.model.legged.switch`), a tracking controller on it and the plant of it run for
the phase's duration with :func:`.loop.simulate`; the next phase starts from the state where
this one ended. A foot that lands is placed where it touches, and the velocity is projected
onto the new closures (a plastic impact: the landing foot stops).

The task of a phase is the base's task (the mechanism's first task, the pelvis) and, where a
foot swings, that foot's contact map (:func:`swing_map`): in the contact's axes, its
displacement from where it lifted off [m] and its rotation [rad], so that lifting it by 3 cm
is its third component going from 0 to 0.03 and back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..control.trajectory import Trajectory
from ..errors import InputError
from ..model.frames import FrameTask, StackedTask, Task
from ..model.legged import contact_closure, switch
from ..model.mechanism import Mechanism
from .results import Results


@dataclass(frozen=True)
class Phase:
    """One phase of a legged motion.

    Args:
        contacts: the frames in contact during the phase.
        duration: [s].
        trajectory: the desired motion of the phase's task, in time from the phase's start
            [s]: the base's task, then (with ``swing``) the swing foot's map.
        swing: the frame of a foot that moves during the phase (not in contact), or None.
        name: a label.
    """

    contacts: tuple[str, ...]
    duration: float
    trajectory: Trajectory
    swing: str | None = None
    name: str = ""


def swing_map(mech: Mechanism, frame: str, q: np.ndarray) -> FrameTask:
    """The swing foot's task: its contact's closure map at q (zero there) as a task."""
    catalog = {c.frame: c for c in mech.contact_catalog}
    if frame not in catalog:
        raise InputError(f"swing must name a contact among {list(catalog)}, got {frame!r}")
    c = contact_closure(mech, catalog[frame], q)
    return FrameTask(c.frame_a, None, translation=c.translation, rotation=c.rotation, target=c.target, axes=c.axes,
                     name=f"{frame} swing")


def phase_mechanism(mech: Mechanism, phase: Phase, q: np.ndarray, base: Task) -> Mechanism:
    """The mechanism of a phase at the state q: its contacts (those still in contact keep their
    placements), and its task ``"phase"``: ``base`` and, where a foot swings, its map."""
    other = switch(mech, phase.contacts, q)
    if phase.swing is not None:
        if phase.swing in phase.contacts:
            raise InputError(f"phase {phase.name!r}: the swing foot {phase.swing!r} is also in contact")
        parts = (base.parts if isinstance(base, StackedTask) else (base,)) + (swing_map(mech, phase.swing, q),)
        task = StackedTask(parts, name="phase")
    else:
        task = base
    tasks = {"phase": task}
    out = other.with_model(other.model, tasks=tasks)
    out.home = other.home
    return out


@dataclass
class GaitResults:
    """The runs of the phases, one :class:`Results` each, and their mechanisms."""

    phases: list[Phase]
    runs: list[Results]
    mechanisms: list[Mechanism] = field(default_factory=list)
    base_rows: int = 0

    @property
    def t(self) -> np.ndarray:
        """The time of every step from the motion's start [s]."""
        out, t0 = [], 0.0
        for ph, run in zip(self.phases, self.runs):
            out.append(run.t[:-1] + t0)
            t0 += ph.duration
        return np.concatenate(out)

    def base_error(self) -> np.ndarray:
        """||x - x_d|| of the base's task rows at every step [m or rad]."""
        k = self.base_rows
        return np.concatenate([np.linalg.norm(r.x[:-1, :k] - r.x_d[:-1, :k], axis=1) for r in self.runs])

    def statuses(self) -> np.ndarray:
        return np.concatenate([r.status[:-1] for r in self.runs])

    def metrics(self) -> dict:
        """Summary numbers: the base task's rms and largest error, the steps per status, the
        least planned normal force [N]."""
        e = self.base_error()
        status, counts = np.unique(self.statuses(), return_counts=True)
        normals = [w[:, 2::6].min() for w in (r.contact_wrench for r in self.runs) if w.size]
        return {"duration_s": float(sum(p.duration for p in self.phases)),
                "base_error_rms": float(np.sqrt(np.mean(e**2))), "base_error_max": float(e.max()),
                "statuses": {str(s): int(c) for s, c in zip(status, counts)},
                "least_normal_force_N": float(min(normals)) if normals else float("nan")}


def simulate_gait(mech: Mechanism, phases: Sequence[Phase], controller, rate: float = 1000.0,
                  q0: np.ndarray | None = None, **simulate_options) -> GaitResults:
    """Run the phases one after another, each with its own contact set, task and controller.

    Args:
        mech: a mechanism on the ground (:func:`projctl.model.legged.stand`).
        phases: the :class:`Phase` s, in order.
        controller: a callable (mechanism of the phase, its trajectory) -> a projected
            controller (e.g. ``lambda m, tr: TrackingController(m, tr, Kp=100, Kd=20)``).
        rate: control rate [Hz].
        q0: the initial configuration (None: the home, at rest).
        simulate_options: passed to :func:`.loop.simulate` (the plant, its settings, ...).
    """
    from .loop import simulate

    if not mech.contact_catalog:
        raise InputError(f"mechanism {mech.name!r} has no contacts: stand it on the ground first "
                         "(projctl.model.legged.stand)")
    phases = list(phases)
    if not phases:
        raise InputError("phases must hold at least one Phase")
    q = mech.home.copy() if q0 is None else np.asarray(q0, dtype=float).copy()
    qdot = np.zeros(mech.N)
    base = mech.tasks[mech.task_name()]
    out = GaitResults(phases, [], [], base.size)
    for ph in phases:
        pm = phase_mechanism(mech, ph, q, base)
        state = pm.project(q, qdot)  # a landing foot stops (its closure's velocity projected out)
        q, qdot = state.q, state.qdot
        ctrl = controller(pm, ph.trajectory)
        run = simulate(pm, ctrl, ph.duration, rate, q, qdot, **simulate_options)
        out.runs.append(run)
        out.mechanisms.append(pm)
        q, qdot = run.q[-1].copy(), run.qdot[-1].copy()
        mech = pm
    return out
