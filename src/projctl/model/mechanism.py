r"""The mechanism: a Pinocchio tree, its motors, loop closures and tasks (the paper's
"model of the parallel mechanism in the form of a constrained multibody system").

q in R^N are the coordinates of the open tree (one per one-axis joint; any other joint is
written as one-axis joints, :mod:`.joints`, so that q_dot = dq/dt), the actuated q_a
(any order: the motor order) and the passive q_p the rest; the closures phi(q) = 0 give
A = dphi/dq (eq. (2)), the tasks x(q) give Lambda = dx/dq (eq. (17)).

Constructing a :class:`Mechanism` validates the description (joints, frames, components,
limits) and builds its :class:`~.plan.EvaluationPlan`; it evaluates and compiles nothing.
The first evaluation makes the evaluator (:mod:`.evaluator`) and checks, at the home pose,
that the closures leave d > 0 degrees of freedom and that every task fits in them.
:meth:`Mechanism.evaluate` is the one call a control step makes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..core.projection import Projection
from ..core.tolerance import DEFAULT_RTOL
from ..core.validation import as_vector, choice, positive_limits
from ..errors import InputError, ModelError
from .drives import MotorFriction
from .frames import ComTask, FrameMap, JointTask, StackedTask, Task
from .joints import JointChart, needs_rewrite, one_coordinate_model
from .plan import EvaluationPlan, build_plan
from .state import ConsistentState, State, TaskState


class Mechanism:
    r"""A parallel mechanism: open tree (Pinocchio), actuated joints, closures, tasks.

    Args:
        model: Pinocchio model of the open tree (fixed base). A joint other than a one-axis
            revolute or prismatic one (continuous, universal, planar, spherical) is rewritten
            as one-axis joints (:mod:`.joints`, recorded in :attr:`chart`), so that q and q_dot
            both lie in R^N with q_dot = dq/dt; ``mech.model`` is then the rewritten model.
        active: actuated joints, by joint name or coordinate index, in motor order.
        closures: the loop closures; their rows stack into phi (r = sum of sizes).
        tasks: task maps by name; the first is the default task.
        home: a configuration near the constraint manifold (of ``mech.model``, or of the
            original model, converted by the chart); None: the neutral one.
        home_velocity: the velocity of :meth:`initial_state` [rad/s]; None: at rest.
        name, description: labels.
        torque_limit: optional motor limits [N m], a scalar or one per motor.
        rtol: rank tolerance (:mod:`projctl.core.tolerance`).

    The evaluator (the compiled core, :mod:`.evaluator`) takes a copy of ``model`` at the
    first evaluation; after changing ``model`` in place, call :meth:`reload`.
    """

    def __init__(
        self,
        model: pin.Model,
        active: Sequence[str | int],
        closures: Sequence[FrameMap],
        tasks: Mapping[str, Task] | None = None,
        home: np.ndarray | None = None,
        name: str = "mechanism",
        description: str = "",
        torque_limit: float | Sequence[float] | np.ndarray | None = None,
        rtol: float = DEFAULT_RTOL,
        home_velocity: np.ndarray | None = None,
    ) -> None:
        if not isinstance(model, pin.Model):
            raise ModelError(f"model must be a pinocchio.Model, got {type(model).__name__}")
        self.chart: JointChart | None = None
        """How the joints of a model with other than one-axis joints were rewritten
        (:mod:`.joints`), or None when every joint already was one."""
        if needs_rewrite(model):
            original_nq = model.nq
            model, self.chart = one_coordinate_model(model)
            if home is not None and np.size(home) == original_nq and original_nq != model.nq:
                home = self.chart.configuration(np.asarray(home, dtype=float))
        if not (0.0 < rtol < 1.0):
            raise InputError(f"rtol must lie in (0, 1), got {rtol}")
        self.model = model
        self.params: object | None = None  # the Params of a built-in mechanism
        self.home_shift: tuple[str, float] = ("", 0.0)
        """The joint that closing the loops moved most from the robot file's home, and by how much."""
        self.locked_idle: list[str] = []
        """The joints locked to remove idle motions (:mod:`.idle`), if any."""
        self.urdf: Path | None = None
        """The URDF the mechanism was loaded from (its visual geometry, for a replay), or None."""
        self.trajectory_spec: tuple[object, Path] | None = None
        """A robot file's ``trajectory:`` entry and its folder (see
        :func:`projctl.control.trajectory.trajectory_from_spec`), or None."""
        self.assembly_note: str = ""  # why the home pose could not be made consistent, if so
        self.friction: MotorFriction | None = None
        self.controller_gains: dict[str, float] = {}
        """A robot file's ``controller:`` gains (``kp`` [1/s^2], ``kd`` [1/s], ``estimator_rate``
        [1/s]): the defaults ``projctl simulate`` takes (``projctl tune`` writes them)."""
        """The motors' friction (:class:`~.drives.MotorFriction`), which controllers compensate, or None."""
        self.contacts: tuple = ()
        """The contacts in contact (:class:`~.legged.Contact`), whose closures end the list, or ()."""
        self.contact_catalog: tuple = ()
        """Every contact the robot has, in contact or not (:func:`~.legged.switch` reads it)."""
        self.encoder_offset: np.ndarray | None = None
        """The encoders' zero offsets o [rad] (reading = q_a + o), which controllers remove, or None."""
        self.torque_constant: np.ndarray | None = None
        """The motors' torque constants [N m/A] (torque = k current), or None."""
        self.name = name
        self.description = description
        self.rtol = float(rtol)
        self.N: int = model.nv
        self.coordinate_names: list[str] = [""] * self.N
        self.revolute = np.zeros(self.N, dtype=bool)
        """Which coordinates are angles of revolute joints (their values matter modulo 2 pi)."""
        for j in range(1, model.njoints):
            self.coordinate_names[model.joints[j].idx_q] = model.names[j]
            self.revolute[model.joints[j].idx_q] = model.joints[j].shortname().startswith("JointModelR")
        self.active = np.array([self._coordinate(a) for a in active], dtype=int)
        if self.active.size == 0:
            raise ModelError("active is empty: name at least one actuated joint")
        if np.unique(self.active).size != self.active.size:
            raise ModelError(f"active names a joint twice: {list(active)}")
        mask = np.ones(self.N, dtype=bool)
        mask[self.active] = False
        self.passive = np.flatnonzero(mask)
        self.n: int = self.active.size
        self.m: int = self.passive.size
        self.closures: list[FrameMap] = list(closures)
        self.tasks: dict[str, Task] = dict(tasks or {})
        frame_ids: dict[str, int] = {}
        for c in self.closures:
            self._frame_id(c.frame_a, c.label, frame_ids)
            if c.frame_b is not None:
                self._frame_id(c.frame_b, c.label, frame_ids)
        for tname, t in self.tasks.items():
            if isinstance(t, JointTask):
                for coord in t.coordinates:
                    if not 0 <= coord < self.N:
                        raise ModelError(f"task {tname!r}: coordinate {coord} outside 0..{self.N - 1}")
            else:
                for part in t.parts if isinstance(t, StackedTask) else (t,):
                    if isinstance(part, ComTask):
                        continue
                    self._frame_id(part.frame_a, f"task {tname!r}", frame_ids)
                    if part.frame_b is not None:
                        self._frame_id(part.frame_b, f"task {tname!r}", frame_ids)
        self.r: int = sum(c.size for c in self.closures)
        self.plan: EvaluationPlan = build_plan(frame_ids, self.closures, self.tasks)
        """The flattened frame maps every evaluator reads."""
        self.torque_limit = None if torque_limit is None else positive_limits("torque_limit", torque_limit, self.n)
        self.home = pin.neutral(model) if home is None else as_vector("home", home, self.N)
        self.home_velocity = np.zeros(self.N) if home_velocity is None else as_vector("home_velocity", home_velocity,
                                                                                      self.N)
        self._evaluator = None
        self._shape = (self.N,)
        self._zero = np.zeros(self.N)

    # ------------------------------------------------------------- naming
    def _coordinate(self, key: str | int) -> int:
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if not 0 <= int(key) < self.N:
                raise ModelError(f"active coordinate {key} outside 0..{self.N - 1}")
            return int(key)
        if not isinstance(key, str):
            raise ModelError(f"active must name joints (str) or coordinate indices (int), got {key!r}")
        if not self.model.existJointName(key):
            rewritten = [rw for rw in (self.chart.rewrites if self.chart else ()) if rw.name == key]
            if rewritten:
                raise ModelError(f"active joint {key!r} is a {rewritten[0].kind}, rewritten as the one-axis joints "
                                 f"{list(rewritten[0].names)}: a motor drives one axis; name one of them")
            raise ModelError(f"unknown joint {key!r}; the model's joints are {self.coordinate_names}")
        return self.model.joints[self.model.getJointId(key)].idx_q

    def _frame_id(self, frame: str, where: str, ids: dict[str, int]) -> int:
        if frame not in ids:
            if not self.model.existFrame(frame):
                names = [f.name for f in self.model.frames]
                raise ModelError(f"{where}: unknown frame {frame!r}; the model's frames are {names}")
            ids[frame] = self.model.getFrameId(frame)
        return ids[frame]

    def task_name(self, name: str | None = None) -> str:
        """The name of a task (``None``: the default, first one)."""
        if not self.tasks:
            raise ModelError(f"mechanism {self.name!r} has no task; give it one (the tasks argument, or the "
                             "'tasks:' key of its robot.yaml)")
        if name is None:
            return next(iter(self.tasks))
        return choice("task", name, list(self.tasks))

    @property
    def loops(self) -> list[FrameMap]:
        """The closures that are not contacts (the mechanism's own loops)."""
        names = {c.name for c in self.contacts}
        return [c for c in self.closures if c.label not in names]

    @property
    def floating(self) -> bool:
        """Whether the mechanism stands on a floating base (a free-flyer root)."""
        return self.chart is not None and self.chart.floating is not None

    def task_units(self, name: str | None = None) -> tuple[str, ...]:
        """The unit of each row of a task: "m" for a position or a prismatic joint's
        coordinate, "rad" for a rotation or a revolute joint's angle."""
        task = self.tasks[self.task_name(name)]
        parts = task.parts if isinstance(task, StackedTask) else (task,)
        out: list[str] = []
        for part in parts:
            if isinstance(part, JointTask):
                out += ["rad" if self.revolute[c] else "m" for c in part.coordinates]
            elif isinstance(part, ComTask):
                out += ["m"] * part.size
            else:
                out += ["m"] * len(part.translation) + ["rad"] * len(part.rotation)
        return tuple(out)

    @property
    def motor_units(self) -> tuple[str, ...]:
        """The unit of each motor's effort: "N m" for a revolute joint, "N" for a prismatic one."""
        return tuple("N m" if self.revolute[i] else "N" for i in self.active)

    @property
    def active_names(self) -> list[str]:
        return [self.coordinate_names[i] for i in self.active]

    @property
    def passive_names(self) -> list[str]:
        return [self.coordinate_names[i] for i in self.passive]

    # ------------------------------------------------------------ backend
    @property
    def evaluator(self):
        """The evaluator (:mod:`.evaluator`), made on first use; the first use also checks the
        degrees of freedom at the home pose (ModelError where d <= 0 or a task is too big)."""
        if self._evaluator is None:
            from .evaluator import Evaluator

            ev = Evaluator(self.model, self.plan, self.rtol)
            self._check_degrees_of_freedom(ev)
            self._evaluator = ev
        return self._evaluator

    def _check_degrees_of_freedom(self, ev) -> None:
        _, A = ev.maps(self.home, True, False)
        proj = Projection(A, self.active, rtol=self.rtol)
        if proj.d <= 0:
            raise ModelError(
                f"the closures of {self.name!r} leave d = {proj.d} degrees of freedom (N = {self.N}, "
                f"rank A = {proj.rank}): remove a closure or components of one"
            )
        for tname, t in self.tasks.items():
            if t.size > proj.d:
                raise ModelError(
                    f"task {tname!r} has {t.size} components but the mechanism has only d = {proj.d} "
                    "degrees of freedom: select at most d components"
                )

    def reload(self) -> None:
        """Take a fresh copy of ``model`` into the evaluator (after changing it in place)."""
        self._evaluator = None

    def __getstate__(self) -> dict:
        # The compiled evaluator does not survive pickling; the copy makes its own on first use.
        state = self.__dict__.copy()
        state["_evaluator"] = None
        return state

    # --------------------------------------------------------- evaluation
    def _check_state(self, q: object, qdot: object) -> tuple[np.ndarray, np.ndarray]:
        # The fast path of the common case; as_vector gives the precise message otherwise.
        if (type(q) is np.ndarray and type(qdot) is np.ndarray and q.dtype == np.float64
                and qdot.dtype == np.float64 and q.shape == self._shape and qdot.shape == self._shape
                and math.isfinite(q.dot(q) + qdot.dot(qdot))):
            return q, qdot
        return as_vector("q", q, self.N), as_vector("qdot", qdot, self.N)

    def evaluate(self, q: np.ndarray, qdot: np.ndarray, tasks: bool = True) -> State:
        r"""Evaluate everything a control step needs at (q, q_dot), in one Pinocchio pass.

        ``pinocchio.computeAllTerms`` gives the kinematics with zero acceleration (so frame
        accelerations are the drift terms Adot q_dot, Lambdadot q_dot), the joint Jacobians,
        M, C q_dot + g and g; the frame Jacobians and accelerations are read for the frames
        of the plan, and one compiled kernel turns them into phi, A, Adot q_dot and the
        task terms. ``tasks=False`` skips the task maps (plants need none).
        """
        q, qdot = self._check_state(q, qdot)
        M, Cqdot, g, val, jac, drift = self.evaluator.terms(q, qdot, tasks)
        r = self.r
        task_states: dict[str, TaskState] = {}
        if tasks:
            for name in self.tasks:
                slot = self.plan.tasks[name]
                task_states[name] = TaskState(val[slot.start : slot.stop], jac[slot.start : slot.stop],
                                              drift[slot.start : slot.stop])
        return State(self, q, qdot, M, Cqdot, g, val[:r], jac[:r], drift[:r], task_states)

    def constraints(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi(q) and A(q) only (kinematics and Jacobians, no dynamics)."""
        q, _ = self._check_state(q, self._zero)
        return self.evaluator.maps(q, True, False)

    def phi(self, q: np.ndarray) -> np.ndarray:
        """The closure residual phi(q) ([m] and [rad]), length r."""
        q, _ = self._check_state(q, self._zero)
        return self.evaluator.maps(q, False, False)[0]

    def task_value(self, q: np.ndarray, name: str | None = None) -> np.ndarray:
        """x(q) of a task."""
        name = self.task_name(name)
        q, _ = self._check_state(q, self._zero)
        slot = self.plan.tasks[name]
        val, _ = self.evaluator.maps(q, False, True)
        return val[slot.start : slot.stop].copy()

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World position [m] of a frame."""
        q = as_vector("q", q, self.N)
        if not self.model.existFrame(frame):
            raise InputError(f"frame must be a frame of the model, got {frame!r}")
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.model.getFrameId(frame)].translation.copy()

    @property
    def constraint_labels(self) -> list[str]:
        """One label per row of phi and of A, the closure's name and its component, e.g.
        ``"leg 2 closes: x"`` [m] or ``"slider: rz"`` [rad] (translations first, as stacked)."""
        out = []
        for c in self.closures:
            out += [f"{c.label}: {'xyz'[i]}" for i in c.translation]
            out += [f"{c.label}: r{'xyz'[i]}" for i in c.rotation]
        return out

    def internal_forces(self, q: np.ndarray) -> list[dict[str, float]]:
        """The internal torques of the redundancy at q, in physical terms: for each column of
        N (:attr:`projctl.core.projection.Projection.internal_basis`), the motor torques
        [N m] by motor name and the closure forces [N] and moments [N m] that balance them,
        by :attr:`constraint_labels` row. Empty when n = d."""
        proj = self.projection(q)
        labels = self.constraint_labels
        out = []
        for j in range(proj.internal_basis.shape[1]):
            entry = {f"motor {name}": float(v) for name, v in zip(self.active_names, proj.internal_basis[:, j])}
            entry.update({f"closure {lab}": float(v) for lab, v in zip(labels, proj.internal_forces[:, j])})
            out.append(entry)
        return out

    def difference(self, q1: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """q1 - q0 with each revolute coordinate's difference taken modulo 2 pi, in (-pi, pi]
        [rad] (prismatic ones in [m]): how far apart two configurations are, not their numbers."""
        d = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
        d[self.revolute] = np.arctan2(np.sin(d[self.revolute]), np.cos(d[self.revolute]))
        return d

    def projection(self, q: np.ndarray) -> Projection:
        """The :class:`~projctl.core.projection.Projection` of A(q)."""
        return Projection(self.constraints(q)[1], self.active, rtol=self.rtol)

    # ------------------------------------------------------------ assembly
    def assemble(self, q_a: np.ndarray, qdot_a: np.ndarray | None = None, guess: np.ndarray | None = None,
                 **options: Any) -> ConsistentState:
        """The consistent state with these motor coordinates (see :func:`.assembly.assemble`)."""
        from .assembly import assemble

        return assemble(self, q_a, qdot_a, guess, **options)

    def project(self, q: np.ndarray, qdot: np.ndarray | None = None, **options: Any) -> ConsistentState:
        """The nearest consistent state (see :func:`.assembly.project`)."""
        from .assembly import project

        return project(self, q, qdot, **options)

    def initial_state(self) -> ConsistentState:
        """The home pose with ``home_velocity``, projected onto the constraint manifold: the
        state a run starts from by default (for the paper's mechanism, the initial state of
        its experiment)."""
        return self.project(self.home, self.home_velocity)

    def with_model(self, model: pin.Model, closures: Sequence[FrameMap] | None = None,
                   tasks: Mapping[str, Task] | None = None, reassemble: bool = False) -> Mechanism:
        """A copy on ``model``, the same tree with other inertias or placements, with these
        closures and tasks (None: this mechanism's), and all else this one carries: motors,
        home, limits, parameters, files, locked idle joints, chart, friction, encoder offsets
        and torque constants (the robot file's trajectory only with the same tasks: it is
        their motion). ``reassemble``: the home is the assembly of the same motor positions
        on the new model (the nearest consistent pose where redundant motors disagree)."""
        from ..errors import AssemblyError

        other = Mechanism(model, self.active_names, self.closures if closures is None else closures,
                          self.tasks if tasks is None else tasks, self.home, name=self.name,
                          description=self.description, torque_limit=self.torque_limit, rtol=self.rtol,
                          home_velocity=self.home_velocity)
        other.params, other.urdf, other.chart = self.params, self.urdf, self.chart
        other.trajectory_spec = self.trajectory_spec if tasks is None else None
        other.locked_idle = list(self.locked_idle)
        other.friction = self.friction
        other.controller_gains = dict(self.controller_gains)
        other.encoder_offset = None if self.encoder_offset is None else self.encoder_offset.copy()
        other.torque_constant = None if self.torque_constant is None else self.torque_constant.copy()
        labels = {c.label for c in other.closures}
        other.contacts = tuple(c for c in self.contacts if c.name in labels)
        other.contact_catalog = self.contact_catalog
        if reassemble:
            try:
                other.home = other.assemble(self.home[self.active], guess=self.home).q
            except AssemblyError:
                other.home = other.project(self.home).q
        return other

    def perturbed(self, relative: float, seed: int = 0, com: float = 0.0, record: dict | None = None) -> Mechanism:
        """A copy with perturbed inertial parameters (see :func:`.perturbation.perturbed`)."""
        from .perturbation import perturbed

        return perturbed(self, relative, seed, com, record)

    def __repr__(self) -> str:
        return f"Mechanism({self.name!r}, N={self.N}, n={self.n}, m={self.m}, r={self.r}, tasks={list(self.tasks)})"
