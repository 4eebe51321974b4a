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
from dataclasses import dataclass, field, replace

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
        min_normal: [N] the least normal force every contact of the phase keeps, where its
            own floor is lower (a foot about to lift still carries a share of the weight:
            an unloaded foot slides on a real floor while its closure still tells the
            estimator where the base is); None: the contacts' own.
        base_gains: (kp [1/s^2], kd [1/s]) for every row of the base's task during the
            phase (:func:`projctl.model.legged.balance_gains` on one foot), set on the
            controller the factory makes; the swing foot's rows keep the factory's gains.
            None: the factory's gains on every row.
    """

    contacts: tuple[str, ...]
    duration: float
    trajectory: Trajectory
    swing: str | None = None
    name: str = ""
    min_normal: float | None = None
    base_gains: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.min_normal is not None:
            value = self.min_normal
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                    or not (np.isfinite(value) and value >= 0):
                raise InputError(f"phase {self.name!r}: min_normal must be a force >= 0 [N] or None, got {value!r}")
            object.__setattr__(self, "min_normal", float(value))
        if self.base_gains is not None:
            gains = self.base_gains
            ok = (isinstance(gains, (tuple, list, np.ndarray)) and len(gains) == 2
                  and all(isinstance(g, (int, float, np.floating, np.integer)) and not isinstance(g, bool)
                          and np.isfinite(g) and g > 0 for g in gains))
            if not ok:
                raise InputError(f"phase {self.name!r}: base_gains must be (kp [1/s^2], kd [1/s]), both > 0, or None; "
                                 f"got {gains!r}")
            object.__setattr__(self, "base_gains", (float(gains[0]), float(gains[1])))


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
    if phase.min_normal is not None:
        out.contacts = tuple(replace(c, min_normal=max(c.min_normal, phase.min_normal)) for c in out.contacts)
    return out


def contact_summary(run: Results, mech: Mechanism) -> dict:
    """What the contacts did in a run of ``mech`` (its contacts throughout): the largest
    excess of a planned wrench over its conditions [N] (<= 0: every planned force in its
    pyramid, above its floor, its CoP in its sole, as the allocation keeps them with its
    margin), and from the plant's closure residual each foot's largest slip along the ground
    and lift [m] and rotation [rad] (zero on the internal plant, whose feet are closures)."""
    from ..model.legged import KINDS, contact_set

    out = {"planned_wrench_excess_max_N": float("nan"), "foot_slip_max_m": 0.0, "foot_lift_max_m": 0.0,
           "foot_rotation_max_rad": 0.0}
    if not mech.contacts or len(run) == 0:
        return out
    cs = contact_set(mech)
    out["planned_wrench_excess_max_N"] = float(max(cs.wrench_violation(w) for w in run.contact_wrench))
    row = sum(c.size for c in mech.loops)
    for contact in mech.contacts:
        translation, rotation = KINDS[contact.kind]
        for comp in translation:
            value = float(np.abs(run.phi[:, row]).max())
            key = "foot_lift_max_m" if comp == 2 else "foot_slip_max_m"
            out[key] = max(out[key], value)
            row += 1
        for _ in rotation if len(rotation) != 3 else range(3):
            out["foot_rotation_max_rad"] = max(out["foot_rotation_max_rad"], float(np.abs(run.phi[:, row]).max()))
            row += 1
    return out


@dataclass
class GaitResults:
    """The runs of the phases, one :class:`Results` each, and their mechanisms."""

    phases: list[Phase]
    runs: list[Results]
    mechanisms: list[Mechanism] = field(default_factory=list)
    base_units: tuple[str, ...] = ()
    """The unit of each row of the base task ("m" or "rad"), the first rows of every phase's task."""

    def base_error(self, unit: str = "m") -> np.ndarray:
        """||x - x_d|| of the base task's rows of ``unit`` at every step [m] or [rad]."""
        rows = [i for i, u in enumerate(self.base_units) if u == unit]
        return np.concatenate([np.linalg.norm(r.x[:-1, rows] - r.x_d[:-1, rows], axis=1) for r in self.runs])

    def combined(self) -> Results:
        """One log of the whole motion: the state, the torques, the base task's rows as x and
        x_d, the loops' residual as phi, and 6 wrench columns per contact of the catalog (zero
        while it is off the ground)."""
        first = self.mechanisms[0]
        catalog = [c.frame for c in first.contact_catalog]
        k, r = len(self.base_units), sum(c.size for c in first.loops)
        parts: dict[str, list[np.ndarray]] = {}
        last = len(self.runs) - 1
        for i, (run, pm) in enumerate(zip(self.runs, self.mechanisms)):
            rows = slice(None) if i == last else slice(0, -1)  # (a phase's last row is the next one's first)
            wrench = np.zeros((len(run.t[rows]), 6 * len(catalog)))
            for j, c in enumerate(pm.contacts):
                col = catalog.index(c.frame)
                wrench[:, 6 * col:6 * col + 6] = run.contact_wrench[rows, 6 * j:6 * j + 6]
            for name, value in (("q", run.q), ("qdot", run.qdot), ("tau_a", run.tau_a), ("x", run.x[:, :k]),
                                ("x_d", run.x_d[:, :k]), ("phi", run.phi[:, :r]), ("tau_par_norm", run.tau_par_norm),
                                ("tangential_error", run.tangential_error), ("status", run.status),
                                ("assumption1_margin", run.assumption1_margin),
                                ("actuation_margin", run.actuation_margin), ("task_margin", run.task_margin)):
                parts.setdefault(name, []).append(value[rows])
            parts.setdefault("contact_wrench", []).append(wrench)
            parts.setdefault("t", []).append(run.t[rows] + sum(p.duration for p in self.phases[:i]))
            # the passive estimate is of the phase's own passive joints: the same joints in every phase
            parts.setdefault("qhat_p", []).append(run.qhat_p[rows])
        columns = {name: np.concatenate(v) for name, v in parts.items()}
        meta = dict(self.runs[0].meta)
        meta.update(duration=float(sum(p.duration for p in self.phases)),
                    phases=[{"name": p.name, "contacts": list(p.contacts), "duration_s": p.duration,
                             "swing": p.swing} for p in self.phases])
        return Results(first.name, first.passive.copy(), wall_time_s=float(sum(r.wall_time_s for r in self.runs)),
                       meta=meta, task_units=tuple(self.base_units), motor_units=first.motor_units, **columns)

    def statuses(self) -> np.ndarray:
        return np.concatenate([r.status[:-1] for r in self.runs])

    def metrics(self) -> dict:
        """Summary numbers: the base task's rms and largest position error [m], its largest
        rotation error [rad], the steps per status, the least planned normal force [N]."""
        e = self.base_error("m")
        turn = self.base_error("rad")
        status, counts = np.unique(self.statuses(), return_counts=True)
        normals = [w[:, 2::6].min() for w in (r.contact_wrench for r in self.runs) if w.size]
        feet = [contact_summary(r, m) for r, m in zip(self.runs, self.mechanisms)]
        return {"duration_s": float(sum(p.duration for p in self.phases)),
                **{key: float(max(f[key] for f in feet)) for key in feet[0]},
                "base_error_rms_m": float(np.sqrt(np.mean(e**2))), "base_error_max_m": float(e.max()),
                "base_rotation_error_max_rad": float(turn.max()),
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
    out = GaitResults(phases, [], [], mech.task_units())
    for ph in phases:
        pm = phase_mechanism(mech, ph, q, base)
        state = pm.project(q, qdot)  # a landing foot stops (its closure's velocity projected out)
        q, qdot = state.q, state.qdot
        ctrl = controller(pm, ph.trajectory)
        if ph.base_gains is not None:
            _set_base_gains(ctrl, base.size, ph.base_gains)
        run = simulate(pm, ctrl, ph.duration, rate, q, qdot, **simulate_options)
        out.runs.append(run)
        out.mechanisms.append(pm)
        q, qdot = run.q[-1].copy(), run.qdot[-1].copy()
        mech = pm
    return out


def _set_base_gains(ctrl, rows: int, gains: tuple[float, float]) -> None:
    """Set (kp, kd) on the first ``rows`` rows of the controller's gains (the base's task)."""
    kp, kd = np.diag(ctrl.Kp).copy(), np.diag(ctrl.Kd).copy()
    if np.count_nonzero(ctrl.Kp - np.diag(kp)) or np.count_nonzero(ctrl.Kd - np.diag(kd)):
        raise InputError("a phase's base_gains set the rows of diagonal gains; this controller's Kp or Kd is not "
                         "diagonal")
    kp[:rows], kd[:rows] = gains
    ctrl.Kp, ctrl.Kd = np.diag(kp), np.diag(kd)
