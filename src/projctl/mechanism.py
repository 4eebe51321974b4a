r"""Constrained mechanism models on Pinocchio: the open tree, loop closures, tasks, assembly.

A :class:`Mechanism` is the paper's "model of the parallel mechanism in the form of
a constrained multibody system": a Pinocchio model of the open tree (q in R^N,
one coordinate per 1-DoF joint), the actuated coordinates q_a (any order; the rest
are the passive q_p), loop closures phi(q) = 0 with A = dphi/dq (eq. (2)), and task
maps x(q) with Lambda = dx/dq (eq. (17)).

:meth:`Mechanism.evaluate` is the one call a control step makes: a single
``pinocchio.computeAllTerms`` pass (kinematics, Jacobians, M, C q_dot + g, g) and
the closure and task quantities read from it, returned as a :class:`State`.

Residuals
---------
Both closures and tasks are :class:`FrameMap` s between a frame ``a`` and a frame
``b`` (or a fixed placement in the world):

* translation components: ``S_t R_ref^T (p_a - p_b)`` [m], with R_ref a fixed
  rotation of the reference axes in the world (identity: world axes);
* rotation components: ``S_r log3(R_b^T R_a)`` [rad], wrap-safe (a function of the
  rotation, in (-pi, pi]), components along the axes of frame b.

Their exact derivatives use Pinocchio's frame Jacobians and accelerations and the
derivatives of the SO(3) log (``Jlog3``, ``Hlog3``): A = dphi/dq everywhere, not only on
the manifold. One compiled kernel (:mod:`projctl._kernels`) assembles them;
:mod:`projctl.reference` has the same maps written plainly, and the tests check one
against the other and both against finite differences.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from . import _kernels as _K
from . import native
from ._validation import as_vector
from .errors import AssemblyError, AssumptionError, InputError, ModelError
from .projection import DEFAULT_RTOL, Projection

_LOCAL = pin.ReferenceFrame.LOCAL
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _components(name: str, comps: Sequence[int]) -> tuple[int, ...]:
    out = tuple(int(c) for c in comps)
    if any(c not in (0, 1, 2) for c in out) or len(set(out)) != len(out):
        raise ModelError(f"{name} must be distinct axis indices among 0, 1, 2 (x, y, z); got {comps!r}")
    return out


@dataclass(frozen=True)
class FrameMap:
    r"""Selected components of the relative pose of frame ``a`` with respect to ``b``.

    Args:
        frame_a: name of a frame of the model.
        frame_b: name of a frame of the model, or None for a fixed placement in the world.
        translation: components (0 = x, 1 = y, 2 = z) of R_ref^T (p_a - p_b) [m].
        rotation: components of log3(R_b^T R_a) [rad], along the axes of b.
        target: the world placement used as frame b when ``frame_b`` is None.
        axes: R_ref, the 3 x 3 rotation whose columns are the reference axes (in world)
            of the translation components; identity by default.
        name: a label for tables and errors.
    """

    frame_a: str
    frame_b: str | None = None
    translation: tuple[int, ...] = (0, 1, 2)
    rotation: tuple[int, ...] = ()
    target: pin.SE3 = field(default_factory=pin.SE3.Identity)
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "translation", _components("translation", self.translation))
        object.__setattr__(self, "rotation", _components("rotation", self.rotation))
        axes = np.asarray(self.axes, dtype=float)
        if axes.shape != (3, 3) or not np.allclose(axes.T @ axes, np.eye(3), atol=1e-9):
            raise ModelError(f"axes of {self.label} must be a 3 x 3 rotation matrix")
        object.__setattr__(self, "axes", axes)
        if not isinstance(self.target, pin.SE3):
            raise ModelError(f"target of {self.label} must be a pinocchio.SE3")
        if self.size == 0:
            raise ModelError(f"{self.label} selects no component; give translation and/or rotation")

    @property
    def label(self) -> str:
        return self.name or f"{self.frame_a}-{self.frame_b or 'world'}"

    @property
    def size(self) -> int:
        return len(self.translation) + len(self.rotation)


class Closure(FrameMap):
    """A loop-closure constraint phi(q) = 0 between two frames (or a frame and the world).

    Typical cases: the paper's slider (``translation=(1,), rotation=(2,)`` against a
    world target), a planar point coincidence (``translation=(0, 1)``), a spherical
    joint (``translation=(0, 1, 2)``) and a weld (all six components).
    """


class FrameTask(FrameMap):
    """A task x(q): position components of a frame point and, optionally, orientation components.

    With ``frame_b`` None and the identity target, x is the world position of frame
    ``a`` (and the rotation vector log3 of its orientation).
    """


@dataclass(frozen=True)
class JointTask:
    """The task x = q[coordinates], e.g. the motor coordinates of a fully actuated mechanism."""

    coordinates: tuple[int, ...]
    name: str = "joints"

    @property
    def size(self) -> int:
        return len(self.coordinates)

    @property
    def label(self) -> str:
        return self.name


Task = FrameTask | JointTask


@dataclass(frozen=True)
class TaskState:
    """A task evaluated at a state: x, Lambda = dx/dq (k x N), Lambdadot q_dot (k)."""

    x: np.ndarray
    Lambda: np.ndarray
    Lambdadot_qdot: np.ndarray


class State:
    r"""Everything a control step needs, evaluated once at (q, q_dot).

    Attributes (units: [rad], [rad/s], [kg m^2], [N m]):
        q, qdot: the full state of the tree.
        M: N x N inertia matrix; Cqdot: C(q, q_dot) q_dot; g: gravity torque; h = Cqdot + g.
        phi: closure residual (r); A = dphi/dq (r x N); Adot_qdot (r).
        tasks: name -> :class:`TaskState`.
        projection: :class:`Projection` of A (computed on first access, then cached).
    """

    __slots__ = ("mechanism", "q", "qdot", "M", "Cqdot", "g", "phi", "A", "Adot_qdot", "tasks", "__dict__")

    def __init__(self, mechanism: Mechanism, q, qdot, M, Cqdot, g, phi, A, Adot_qdot, tasks):
        self.mechanism = mechanism
        self.q = q
        self.qdot = qdot
        self.M = M
        self.Cqdot = Cqdot
        self.g = g
        self.phi = phi
        self.A = A
        self.Adot_qdot = Adot_qdot
        self.tasks: dict[str, TaskState] = tasks

    @property
    def h(self) -> np.ndarray:
        """C q_dot + g [N m]."""
        return self.Cqdot + self.g

    @cached_property
    def projection(self) -> Projection:
        return Projection(self.A, self.mechanism.active, rtol=self.mechanism.rtol)

    def task(self, name: str | None = None) -> TaskState:
        return self.tasks[self.mechanism.task_name(name)]

    def task_velocity(self, name: str | None = None) -> np.ndarray:
        """x_dot = Lambda q_dot (eq. (17))."""
        return self.task(name).Lambda @ self.qdot


class Mechanism:
    r"""A parallel mechanism: open tree (Pinocchio), actuated joints, closures, tasks.

    Args:
        model: Pinocchio model of the open tree; every joint must have one coordinate
            (revolute or prismatic), so q and q_dot both lie in R^N.
        active: actuated joints, by joint name or coordinate index, in motor order.
        closures: the loop closures; their rows stack into phi (r = sum of sizes).
        tasks: task maps by name; the first is the default task.
        home: a consistent configuration (phi(home) = 0); None: the neutral one.
        name, description: labels.
        torque_limit: optional motor limits [N m], a scalar or one per motor.
        rtol: rank tolerance of the projection (see :mod:`projctl.projection`).

    The evaluations of the hot path (:meth:`evaluate`, the plant's dynamics, the
    estimator's constraints) go through the compiled evaluator of :mod:`projctl.native`
    when it is available, which takes a copy of ``model`` at the first evaluation; after
    changing ``model`` in place, call :meth:`use_native` again. The Python bindings give
    the same numbers (tested) and are used otherwise.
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
    ) -> None:
        if model.nq != model.nv:
            raise ModelError(
                "every joint must have one coordinate (revolute or prismatic); model has "
                f"nq = {model.nq} != nv = {model.nv}. Model spherical or universal joints as "
                "chains of revolute joints."
            )
        for j in range(1, model.njoints):
            if model.joints[j].nq != 1:
                raise ModelError(
                    f"joint {model.names[j]!r} has {model.joints[j].nq} coordinates; only 1-DoF joints are supported"
                )
        self.model = model
        self.data = model.createData()
        self.params: object | None = None  # the Params of a built-in mechanism
        self.assembly_note: str = ""  # why the home pose could not be made consistent, if so
        self.name = name
        self.description = description
        self.rtol = rtol
        self.N = model.nv
        self.coordinate_names: list[str] = [""] * self.N
        for j in range(1, model.njoints):
            self.coordinate_names[model.joints[j].idx_q] = model.names[j]
        self.active = np.array([self._coordinate(a) for a in active], dtype=int)
        if self.active.size == 0:
            raise ModelError("active is empty: name at least one actuated joint")
        if np.unique(self.active).size != self.active.size:
            raise ModelError(f"active names a joint twice: {list(active)}")
        mask = np.ones(self.N, dtype=bool)
        mask[self.active] = False
        self.passive = np.flatnonzero(mask)
        self.n = self.active.size
        self.m = self.passive.size
        self.closures: list[FrameMap] = list(closures)
        self.tasks: dict[str, Task] = dict(tasks or {})
        self._frame_ids: dict[str, int] = {}
        for c in self.closures:
            self._frame_id(c.frame_a, c.label)
            if c.frame_b is not None:
                self._frame_id(c.frame_b, c.label)
        for tname, t in self.tasks.items():
            if isinstance(t, JointTask):
                for coord in t.coordinates:
                    if not 0 <= coord < self.N:
                        raise ModelError(f"task {tname!r}: coordinate {coord} outside 0..{self.N - 1}")
            else:
                self._frame_id(t.frame_a, f"task {tname!r}")
                if t.frame_b is not None:
                    self._frame_id(t.frame_b, f"task {tname!r}")
        self.r = sum(c.size for c in self.closures)
        self._build_plans()
        self._evaluator: native.Evaluator | None = None
        self._ev: tuple | None = None
        self._native_wanted = native.enabled()
        self.torque_limit = None
        if torque_limit is not None:
            from ._validation import positive_limits

            self.torque_limit = positive_limits("torque_limit", torque_limit, self.n)
        self.home = pin.neutral(model) if home is None else as_vector("home", home, self.N)
        proj = self.evaluate(self.home, np.zeros(self.N)).projection
        if proj.d <= 0:
            raise ModelError(
                f"the closures of {name!r} leave d = {proj.d} degrees of freedom (N = {self.N}, "
                f"rank A = {proj.rank}): remove a closure or components of one"
            )
        for tname, t in self.tasks.items():
            if t.size > proj.d:
                raise ModelError(
                    f"task {tname!r} has {t.size} components but the mechanism has only d = {proj.d} "
                    "degrees of freedom: select at most d components"
                )

    # ------------------------------------------------------------- naming
    def _coordinate(self, key: str | int) -> int:
        if isinstance(key, (int, np.integer)):
            if not 0 <= int(key) < self.N:
                raise ModelError(f"active coordinate {key} outside 0..{self.N - 1}")
            return int(key)
        if not self.model.existJointName(key):
            raise ModelError(f"unknown joint {key!r}; the model's joints are {self.coordinate_names}")
        return self.model.joints[self.model.getJointId(key)].idx_q

    def _frame_id(self, frame: str, where: str) -> int:
        if frame not in self._frame_ids:
            if not self.model.existFrame(frame):
                names = [f.name for f in self.model.frames]
                raise ModelError(f"{where}: unknown frame {frame!r}; the model's frames are {names}")
            self._frame_ids[frame] = self.model.getFrameId(frame)
        return self._frame_ids[frame]

    def task_name(self, name: str | None = None) -> str:
        if not self.tasks:
            raise ModelError(f"mechanism {self.name!r} has no task; add one with tasks={{...}}")
        if name is None:
            return next(iter(self.tasks))
        if name not in self.tasks:
            raise InputError(f"task must be one of {list(self.tasks)}, got {name!r}")
        return name

    @property
    def active_names(self) -> list[str]:
        return [self.coordinate_names[i] for i in self.active]

    @property
    def passive_names(self) -> list[str]:
        return [self.coordinate_names[i] for i in self.passive]

    # --------------------------------------------------------- evaluation
    def _build_plans(self) -> None:
        """Flatten the frame maps into the arrays of the compiled kernel (done once).

        One plan holds the closures, then the frame tasks; the frames of the closures come
        first, so that a constraints-only evaluation reads fewer frames.
        """
        frames: list[int] = []

        def index(name: str) -> int:
            fid = self._frame_ids[name]
            if fid not in frames:
                frames.append(fid)
            return frames.index(fid)

        maps: list[FrameMap] = list(self.closures)
        for c in self.closures:
            index(c.frame_a)
            if c.frame_b is not None:
                index(c.frame_b)
        self._closure_frames = len(frames)
        self._task_rows: dict[str, tuple[int, int, int] | None] = {}
        row = self.r
        for tname, t in self.tasks.items():
            if isinstance(t, JointTask):
                self._task_rows[tname] = None
            else:
                maps.append(t)
                self._task_rows[tname] = (row, row + t.size, len(maps))
                row += t.size
        self._rows = row
        K = len(maps)
        ints = np.zeros((max(K, 1), 8), dtype=np.int64)
        S = np.zeros((max(K, 1), 3, 3))
        Rt = np.zeros((max(K, 1), 3, 3))
        pt = np.zeros((max(K, 1), 3))
        row = 0
        for k, fm in enumerate(maps):
            ia = index(fm.frame_a)
            ib = -1 if fm.frame_b is None else index(fm.frame_b)
            ints[k, :5] = (ia, ib, len(fm.translation), len(fm.rotation), row)
            ints[k, 5 : 5 + len(fm.rotation)] = fm.rotation
            S[k, : len(fm.translation)] = fm.axes.T[list(fm.translation)]
            Rt[k] = fm.target.rotation
            pt[k] = fm.target.translation
            row += fm.size
        self._plan = (ints, S, Rt, pt)
        self._maps = K
        self._closure_maps = len(self.closures)
        self._frames = [int(f) for f in frames]
        F = len(frames)
        self._H = np.zeros((max(F, 1), 4, 4))
        self._J = np.zeros((max(F, 1), 6, self.N))
        self._acc = np.zeros((max(F, 1), 6))
        self._zero = np.zeros(self.N)
        self._shape = (self.N,)

    def _check_state(self, q, qdot) -> tuple[np.ndarray, np.ndarray]:
        # The fast path of the common case; as_vector gives the precise message otherwise.
        if (type(q) is np.ndarray and type(qdot) is np.ndarray and q.dtype == np.float64
                and qdot.dtype == np.float64 and q.shape == self._shape and qdot.shape == self._shape
                and math.isfinite(q.dot(q) + qdot.dot(qdot))):
            return q, qdot
        return as_vector("q", q, self.N), as_vector("qdot", qdot, self.N)

    def use_native(self, enabled: bool = True) -> bool:
        """Use the compiled evaluator (True) or the Python bindings (False) from now on.

        Enabling (re)builds the evaluator from the current ``model``. Returns whether it
        is in use: False if it is unavailable here (see :func:`projctl.native.available`).
        """
        self._evaluator, self._ev = None, None
        self._native_wanted = bool(enabled)
        return self._native() is not None

    @property
    def backend(self) -> str:
        """'native' (the compiled evaluator) or 'python' (Pinocchio's Python bindings)."""
        return "native" if self._native() is not None else "python"

    def _native(self) -> tuple | None:
        """The evaluator tuple of the compiled kernels, made on first use; None: Python path."""
        if self._ev is None and self._native_wanted:
            if native.available():
                ev = native.Evaluator(self.model, self._frames)
                N = self.N
                self._evaluator = ev
                self._ev = (ev.address, ev.handle, np.zeros((N, N)), np.zeros(N), np.zeros(N), self._H, self._J,
                            self._acc)
            else:
                self._native_wanted = False
        return self._ev

    def __getstate__(self) -> dict:
        # The C handle does not survive pickling; the copy makes its own on first use.
        state = self.__dict__.copy()
        state["_evaluator"], state["_ev"] = None, None
        return state

    def _gather(self, count: int, jacobians: bool, accelerations: bool) -> None:
        """Copy the placements (and Jacobians, accelerations) of the first ``count`` frames."""
        model, data = self.model, self.data
        H, J, acc, oMf = self._H, self._J, self._acc, data.oMf
        for i in range(count):
            f = self._frames[i]
            H[i] = oMf[f].homogeneous
            if jacobians:
                J[i] = pin.getFrameJacobian(model, data, f, _LOCAL)
            if accelerations:
                acc[i] = pin.getFrameAcceleration(model, data, f, _LOCAL).vector

    def _maps_only(self, maps: int, mode: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
        val = np.zeros(rows)
        jac = np.zeros((rows, self.N))
        ints, S, Rt, pt = self._plan
        _K.frame_maps(ints[:maps], S, Rt, pt, self._H, self._J, self._acc, self._zero, val, jac, val, mode)
        return val, jac

    def _task_state(self, name: str, q: np.ndarray, val, jac, drift) -> TaskState:
        rows = self._task_rows[name]
        task = self.tasks[name]
        if rows is None or isinstance(task, JointTask):
            return self._joint_task(task, q)  # type: ignore[arg-type]
        a, b, _ = rows
        return TaskState(val[a:b], jac[a:b], drift[a:b])

    def _joint_task(self, t: JointTask, q: np.ndarray) -> TaskState:
        L = np.zeros((t.size, self.N))
        L[np.arange(t.size), list(t.coordinates)] = 1.0
        return TaskState(q[list(t.coordinates)].copy(), L, np.zeros(t.size))

    def evaluate(self, q: np.ndarray, qdot: np.ndarray, tasks: bool = True) -> State:
        r"""Evaluate everything a control step needs at (q, q_dot), in one Pinocchio pass.

        ``pinocchio.computeAllTerms`` gives the kinematics with zero acceleration (so
        frame accelerations are the drift terms Adot q_dot, Lambdadot q_dot), the joint
        Jacobians, M, C q_dot + g and g; the frame Jacobians and accelerations come from
        ``getFrameJacobian`` and ``getFrameAcceleration``, and one compiled kernel turns
        them into phi, A, Adot q_dot and the task terms. ``tasks=False`` skips the task
        maps (plants need none).
        """
        q, qdot = self._check_state(q, qdot)
        return self._evaluate(q, qdot, tasks)

    def _evaluate(self, q: np.ndarray, qdot: np.ndarray, tasks: bool) -> State:
        """:meth:`evaluate` without the argument checks (for states the library made itself)."""
        ev = self._native()
        frames = len(self._frames) if tasks else self._closure_frames
        maps, rows = (self._maps, self._rows) if tasks else (self._closure_maps, self.r)
        if ev is not None:
            M, Cqdot, g, val, jac, drift = _K.native_terms(ev, self._plan, q, qdot, frames, maps, rows)
        else:
            model, data = self.model, self.data
            pin.computeAllTerms(model, data, q, qdot)
            pin.updateFramePlacements(model, data)
            self._gather(frames, True, True)
            ints, S, Rt, pt = self._plan
            M, Cqdot, g, val, jac, drift = _K.evaluate_terms(ints, S, Rt, pt, self._H, self._J, self._acc, qdot,
                                                             maps, rows, data.M, data.nle, data.g)
        r = self.r
        task_states = {name: self._task_state(name, q, val, jac, drift) for name in self.tasks} if tasks else {}
        return State(self, q, qdot, M, Cqdot, g, val[:r], jac[:r], drift[:r], task_states)

    def _constrained_qdd(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray, alpha: float,
                         beta: float) -> np.ndarray:
        """The plant's q_dd (see :mod:`projctl.simulation.dynamics`) in one Pinocchio pass and one
        kernel call, without building a :class:`State`."""
        ev = self._native()
        if ev is not None:
            return _K.native_qdd(ev, self._plan, q, qdot, self._closure_frames, self._closure_maps, self.r, tau,
                                 alpha, beta, self.rtol)
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, qdot)
        pin.updateFramePlacements(model, data)
        self._gather(self._closure_frames, True, True)
        ints, S, Rt, pt = self._plan
        return _K.plant_qdd(ints, S, Rt, pt, self._H, self._J, self._acc, qdot, self._closure_maps, self.r,
                            data.M, data.nle, tau, alpha, beta, self.rtol)

    def constraints(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi(q) and A(q) only (kinematics and Jacobians, no dynamics)."""
        q, _ = self._check_state(q, self._zero)
        ev = self._native()
        if ev is not None:
            return _K.native_maps(ev, self._plan, q, self._closure_frames, self._closure_maps, self.r, 1)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        self._gather(self._closure_frames, True, False)
        return self._maps_only(self._closure_maps, 1, self.r)

    def phi(self, q: np.ndarray) -> np.ndarray:
        """The closure residual phi(q) ([m] and [rad]), length r."""
        q, _ = self._check_state(q, self._zero)
        pin.framesForwardKinematics(self.model, self.data, q)
        self._gather(self._closure_frames, False, False)
        return self._maps_only(self._closure_maps, 0, self.r)[0]

    def task_value(self, q: np.ndarray, name: str | None = None) -> np.ndarray:
        """x(q) of a task."""
        name = self.task_name(name)
        q, _ = self._check_state(q, self._zero)
        rows = self._task_rows[name]
        task = self.tasks[name]
        if rows is None or isinstance(task, JointTask):
            return self._joint_task(task, q).x  # type: ignore[arg-type]
        pin.framesForwardKinematics(self.model, self.data, q)
        self._gather(len(self._frames), False, False)
        val, _ = self._maps_only(rows[2], 0, self._rows)
        return val[rows[0] : rows[1]].copy()

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World position [m] of a frame."""
        q = as_vector("q", q, self.N)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self._frame_id(frame, "frame_position")].translation.copy()

    def projection(self, q: np.ndarray) -> Projection:
        """The :class:`Projection` of A(q)."""
        return Projection(self.constraints(q)[1], self.active, rtol=self.rtol)

    # ------------------------------------------------------------ assembly
    def undetermined_passive(self, proj: Projection) -> list[str]:
        """Passive joints that move without any active joint moving (the null space of A_p)."""
        if proj.assumption1:
            return []
        _, s, vt = np.linalg.svd(proj.A_p, full_matrices=True)
        rank = int(np.count_nonzero(s > proj.tol))
        null = vt[rank:]
        involved = np.flatnonzero(np.abs(null).max(axis=0) > 1e-6)
        return [self.coordinate_names[self.passive[i]] for i in involved]

    def require_assumption1(self, proj: Projection, where: str) -> None:
        if not proj.assumption1:
            names = self.undetermined_passive(proj)
            kind = "underactuated: " if proj.d > self.n else ""
            raise AssumptionError(
                f"{where}: {kind}Assumption 1 fails for {self.name!r} (smallest singular value of A_p "
                f"{proj.assumption1_margin:.3g}, d = {proj.d}, n = {self.n}); the passive joints "
                f"{names} are not determined by the active ones: add a closure or actuate one of them"
            )

    def assemble(
        self,
        q_a: np.ndarray,
        guess: np.ndarray | None = None,
        qdot_a: np.ndarray | None = None,
        tol: float = 1e-12,
        max_residual: float = 1e-8,
        max_iter: int = 100,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        r"""Solve phi(q_a, q_p) = 0 for q_p by Gauss-Newton with a backtracking line search.

        When r > m (redundant actuation) q_a itself must be consistent: from a q_a
        slightly off the manifold (rounded encoder values) the least-squares q_p is
        returned when its residual stays below ``max_residual``.

        Args:
            q_a: active coordinates (motor order), length n [rad] or [m].
            guess: full configuration to start from (its active part is replaced by
                q_a); None: the home pose.
            qdot_a: optional active velocities; then the consistent q_p_dot = Q q_a_dot
                (eq. (3)) is computed too.
            tol: convergence threshold on ||phi||.
            max_residual: the largest ||phi|| accepted at the end.

        Returns:
            q (length N), or (q, q_dot) when ``qdot_a`` is given.

        Raises:
            AssemblyError: no solution found from the guess, or A_p singular there.
        """
        q_a = as_vector("q_a", q_a, self.n)
        q = self.home.copy() if guess is None else as_vector("guess", guess, self.N).copy()
        q[self.active] = q_a
        phi, A = self.constraints(q)
        cost = float(phi @ phi)
        for _ in range(max_iter):
            if np.sqrt(cost) < tol:
                break
            step = -np.linalg.lstsq(A[:, self.passive], phi, rcond=None)[0]
            if np.linalg.norm(step) < 1e-14 * (1.0 + np.linalg.norm(q)):
                break  # a least-squares minimum (q_a off the manifold when r > m)
            alpha = 1.0
            while alpha > 1e-6:
                trial = q.copy()
                trial[self.passive] += alpha * step
                phi_t = self.phi(trial)
                if float(phi_t @ phi_t) < cost * (1.0 - 1e-4 * alpha) or float(phi_t @ phi_t) < tol**2:
                    break
                alpha *= 0.5
            else:
                break
            q = trial
            phi, A = self.constraints(q)
            cost = float(phi @ phi)
        if np.sqrt(cost) > max(tol, max_residual):
            raise AssemblyError(
                f"assembly of {self.name!r} failed at q_a = {np.round(q_a, 6).tolist()}: "
                f"||phi|| = {np.sqrt(cost):.3g} after Gauss-Newton; the active coordinates may be outside "
                "the workspace (or, with r > m, inconsistent), or try another guess"
            )
        proj = Projection(A, self.active, rtol=self.rtol)
        if not proj.assumption1:
            raise AssemblyError(
                f"assembly of {self.name!r} at q_a = {np.round(q_a, 6).tolist()}: A_p is singular there "
                f"(smallest singular value {proj.assumption1_margin:.3g}); the passive joints "
                f"{self.undetermined_passive(proj)} are not determined"
            )
        if qdot_a is None:
            return q
        qdot_a = as_vector("qdot_a", qdot_a, self.n)
        qdot = np.zeros(self.N)
        qdot[self.active] = qdot_a
        qdot[self.passive] = proj.Q @ qdot_a
        return q, qdot

    def project(self, q: np.ndarray, qdot: np.ndarray | None = None, tol: float = 1e-12, max_iter: int = 100):
        r"""The nearest consistent state: q by minimum-norm Gauss-Newton on all coordinates,
        q_dot by P q_dot (the closest velocity in the tangent space).

        Returns q, or (q, q_dot) when ``qdot`` is given.
        """
        q = as_vector("q", q, self.N).copy()
        for _ in range(max_iter):
            phi, A = self.constraints(q)
            if np.linalg.norm(phi) < tol:
                break
            q -= np.linalg.lstsq(A, phi, rcond=None)[0]
        else:
            phi, A = self.constraints(q)
        if np.linalg.norm(phi) > max(tol, 1e-9):
            raise AssemblyError(f"projection onto the constraint manifold of {self.name!r} did not converge "
                                f"(||phi|| = {np.linalg.norm(phi):.3g})")
        if qdot is None:
            return q
        qdot = as_vector("qdot", qdot, self.N)
        return q, Projection(A, self.active, rtol=self.rtol).tangential(qdot)

    def perturbed(self, relative: float, seed: int = 0) -> Mechanism:
        """A copy whose body masses and inertias are scaled by independent factors drawn
        uniformly in [1 - relative, 1 + relative]: a controller model with parameter mismatch."""
        if not 0.0 <= relative < 1.0:
            raise InputError(f"relative must lie in [0, 1), got {relative}")
        model = pin.Model(self.model)
        rng = np.random.default_rng(seed)
        for i in range(1, model.njoints):
            inertia = model.inertias[i]
            f = 1.0 + relative * rng.uniform(-1.0, 1.0)
            model.inertias[i] = pin.Inertia(inertia.mass * f, inertia.lever.copy(), inertia.inertia * f)
        other = Mechanism(model, self.active.tolist(), self.closures, self.tasks, self.home, name=self.name,
                          description=self.description, torque_limit=self.torque_limit, rtol=self.rtol)
        other.params = self.params
        return other

    def __repr__(self) -> str:
        return f"Mechanism({self.name!r}, N={self.N}, n={self.n}, m={self.m}, r={self.r}, tasks={list(self.tasks)})"
