r"""The paper's controllers: projected inverse dynamics (18) and the Lyapunov regulator (23)/(27).

Each computes the tangential torque tau_par from the evaluated state and hands it to the
allocation of the projection core (min-norm (15), bounded (16) or min-max). Two entry
points:

* ``update(t, q_a, qdot_a)``: for the 1 kHz loop; sees only the active encoders, runs the
  passive-joint estimator, returns a :class:`~.output.ControlOutput` (motor torques, status,
  margins). With the compiled evaluator the estimator step, the evaluation and the law are
  one compiled call (:mod:`.fused`).
* ``torque(t, q, qdot)``: the same law from the full state, no estimator involved.

Both end in the compiled core's actuation (``projctl._core.Actuation``, C++: the
allocation within the limits, the status, the near-singular cap, the drives' friction and
the refusal of a non-finite torque), written once: ``update`` runs it inside its one compiled
call, ``torque`` after the law.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from .. import _core
from .._kernels.layout import (CS_ALLOCATION, CS_DEMAND, CS_ERROR, CS_NEAR, CS_RATIO, LAW_CONSISTENT, LAW_PAPER,
                               LAW_SETPOINT, SC_A1, SC_ACTUATION, SC_TASK, LawParams, Target, explicit_target)
from ..core import status as _status
from ..core.status import STATUSES
from ..core.allocation import Allocation, AllocationOptions, Preload
from ..core.allocation import settings as allocation_settings
from ..core.tolerance import SINGULAR_MARGIN
from ..core.validation import as_1d, as_number, choice, fast_vector, gain_matrix, positive_limits
from ..errors import InputError
from ..model.diagnostics import require_assumption1
from ..model.drives import MotorFriction
from ..model.mechanism import Mechanism
from ..model.state import State
from .choices import LAW_TYPES, allocation_keywords
from .estimator import PassiveJointEstimator
from .fused import FusedStep
from .output import ControlOutput
from .preload import PreloadSchedule
from .trajectory import Trajectory

_F64 = np.dtype(np.float64)
_LOG = logging.getLogger("projctl")

DEFAULT_SINGULAR_MARGIN = SINGULAR_MARGIN
"""The default ``singular_margin`` (:data:`projctl.core.tolerance.SINGULAR_MARGIN`)."""
DEFAULT_MANIFOLD_TOLERANCE = 1e-6
"""The default ``manifold_tolerance`` [m, rad] of ``torque``."""

LAWS = ("paper", "consistent")
ALLOCATIONS = ("min-norm", "bounded", "min-max", "weighted", "preload")
FORMS = ("projected", "unprojected", "reduced")


class ProjectedController:
    """The common part of the controllers: gains, allocation, estimator, the two entry points."""

    _law_code = LAW_CONSISTENT
    _form = "projected"

    def __init__(self, mechanism: Mechanism, task: str | None, allocation: str, torque_limit,
                 estimator: PassiveJointEstimator | str | None, rate: float, weights=None, preload=None,
                 internal_preload=None) -> None:
        if not isinstance(allocation, str):  # an allocation object (projctl.control.choices)
            if any(v is not None for v in (torque_limit, weights, preload, internal_preload)):
                raise InputError("give the limit, weights and preload inside the allocation object (for example "
                                 "Bounded(limit=3.2)), not beside it")
            kw = allocation_keywords(allocation)
            allocation, torque_limit = kw["allocation"], kw["torque_limit"]
            weights, preload, internal_preload = kw.get("weights"), kw.get("preload"), kw.get("internal_preload")
        self._ready = False  # the settings reach the compiled actuation once all are set
        self._actuation = _core.Actuation()
        self._fused = None
        self._warned_singular = False
        self.singular_margin = DEFAULT_SINGULAR_MARGIN
        self.singular_torque_cap = None
        self.manifold_tolerance = DEFAULT_MANIFOLD_TOLERANCE
        if not isinstance(mechanism, Mechanism):
            raise InputError(f"mechanism must be a projctl Mechanism, got {type(mechanism).__name__}")
        self.mechanism = mechanism
        self.task = mechanism.task_name(task)
        self.k = mechanism.tasks[self.task].size
        self._allocation = choice("allocation", allocation, ALLOCATIONS)
        limit = torque_limit if torque_limit is not None else mechanism.torque_limit
        self._torque_limit = None if limit is None else positive_limits("torque_limit", limit, mechanism.n)
        if allocation == "bounded" and self._torque_limit is None:
            raise InputError("allocation='bounded' needs torque_limit (or a mechanism with torque limits)")
        require_assumption1(mechanism, mechanism.projection(mechanism.home), type(self).__name__)
        rate = as_number("rate", rate, positive=True)
        self.rate = rate
        """The control rate [Hz] the controller was built for."""
        if estimator is None or isinstance(estimator, str):
            estimator = PassiveJointEstimator(mechanism, estimator or "dynamic", dt=1.0 / rate)
        self.estimator = estimator
        self._Kp = self._Kd = np.eye(self.k)
        self._damping = 0.0
        self._target: Target | None = None  # the compiled form of the desired motion, if any
        self._fused_for: tuple | None = None
        self._weights: np.ndarray | None = None
        self._preload: Preload | None = None
        self._schedule: PreloadSchedule | None = None
        self._internal: np.ndarray | None = None
        self.weights = weights
        self.internal_preload = internal_preload
        self._friction = mechanism.friction
        if preload is not None:
            self.preload = preload
        if self._allocation == "preload" and self._torque_limit is None:
            raise InputError("allocation='preload' needs torque_limit (or a mechanism with torque limits): a floor "
                             "without a limit can ask for an unbounded internal torque")
        if self._allocation == "preload" and self._preload is None:
            raise InputError("allocation='preload' needs preload=(signs, floor): a sign (+1 or -1) per motor and "
                             "a floor [N m] (see projctl.simulation.backlash.plan_preload)")
        self.fused = True
        """Take the compiled step in ``update`` where it applies (False: the estimator's
        ``update`` followed by :meth:`torque`, which give the same numbers)."""

    # ------------------------------------------------------------ settings
    @property
    def Kp(self) -> np.ndarray:
        """The proportional gain, k x k, symmetric positive definite."""
        return self._Kp

    @Kp.setter
    def Kp(self, value) -> None:
        self._Kp = gain_matrix("Kp", value, self.k)
        self._law_params = None

    @property
    def Kd(self) -> np.ndarray:
        """The derivative gain, k x k, symmetric positive definite."""
        return self._Kd

    @Kd.setter
    def Kd(self, value) -> None:
        self._Kd = gain_matrix("Kd", value, self.k)
        self._law_params = None

    @property
    def damping(self) -> float:
        """The damping of the consistent law's inverse of Lambda P (0: exact)."""
        return self._damping

    @damping.setter
    def damping(self, value: float) -> None:
        self._damping = as_number("damping", value, nonnegative=True)
        self._law_params = None

    @property
    def torque_limit(self) -> np.ndarray | None:
        """The motor limits [N m], one per motor, or None."""
        return self._torque_limit

    @torque_limit.setter
    def torque_limit(self, value) -> None:
        limit = None if value is None else positive_limits("torque_limit", value, self.mechanism.n)
        if limit is None and self._allocation in ("bounded", "preload"):
            raise InputError(f"allocation={self._allocation!r} needs torque_limit; set allocation first")
        if self._preload is not None and limit is not None and bool(np.any(self._preload.floor >= limit)):
            raise InputError(f"torque_limit {limit.tolist()} [N m] must exceed the preload floor "
                             f"{self._preload.floor.tolist()}: lower the floor first")
        self._torque_limit = limit
        self._reconfigure()

    @property
    def allocation(self) -> str:
        """The allocation method: "min-norm", "bounded", "min-max", "weighted" or "preload"
        (:mod:`projctl.core.allocation`)."""
        return self._allocation

    @allocation.setter
    def allocation(self, value: str) -> None:
        choice("allocation", value, ALLOCATIONS)
        if value == "bounded" and self._torque_limit is None:
            raise InputError("allocation='bounded' needs torque_limit; set torque_limit first")
        if value == "preload" and self._torque_limit is None:
            raise InputError("allocation='preload' needs torque_limit; set torque_limit first")
        if value == "preload" and self._preload is None:
            raise InputError("allocation='preload' needs a preload; set preload = (signs, floor) first")
        self._allocation = value
        self._reconfigure()

    @property
    def weights(self) -> np.ndarray | None:
        """w [1/(N m)^2], one positive weight per motor, of the ``weighted`` and ``preload``
        allocations' norm sum_i w_i tau_a,i^2 (None: all 1)."""
        return self._weights

    @weights.setter
    def weights(self, value) -> None:
        self._weights = None if value is None else positive_limits("weights", value, self.mechanism.n)
        self._reconfigure()

    @property
    def preload(self) -> Preload | PreloadSchedule | None:
        """The ``preload`` allocation's sign pattern and floor: a :class:`Preload`, a pair
        (signs, floor [N m]), or a :class:`~.preload.PreloadSchedule` of patterns by time (see
        :func:`projctl.simulation.backlash.plan_preload`). Every motor torque keeps sign
        sigma_i and |tau_a,i| >= floor_i wherever the limits allow."""
        if self._schedule is not None and len(self._schedule.preloads) > 1:
            return self._schedule
        return self._preload

    @preload.setter
    def preload(self, value) -> None:
        n, lim = self.mechanism.n, self._torque_limit
        if value is None:
            if self._allocation == "preload":
                raise InputError("allocation='preload' needs a preload; set allocation first")
            schedule = None
        elif isinstance(value, PreloadSchedule):
            schedule = PreloadSchedule.checked(value.starts, value.signs, value.preloads[0].floor, n, lim)
        elif isinstance(value, Preload):
            schedule = PreloadSchedule.constant(Preload.checked(value.signs, value.floor, n, lim))
        elif isinstance(value, (tuple, list)) and len(value) == 2:
            schedule = PreloadSchedule.constant(Preload.checked(value[0], value[1], n, lim))
        else:
            raise InputError(f"preload must be a projctl Preload, a PreloadSchedule or a pair (signs, floor), "
                             f"got {value!r}")
        self._schedule = schedule
        self._preload = None if schedule is None else schedule.preloads[0]
        self._reconfigure()

    def _preload_at(self, t: float) -> None:
        """Put the schedule's pattern in force at t [s] (a no-op for a single pattern)."""
        sched = self._schedule
        # (a clock that is not a finite number is refused later, by the entry point's own check)
        if sched is not None and len(sched.preloads) > 1 and isinstance(t, (int, float)) and math.isfinite(t):
            p = sched.at(t)
            if p is not self._preload:
                self._preload = p
                self._reconfigure()

    @property
    def internal_preload(self) -> np.ndarray | None:
        """xi [N m], a motor torque whose internal part (its component in null(P1)) is added
        to every allocation but min-max: the motion is unchanged (None: no internal preload)."""
        return self._internal

    @internal_preload.setter
    def internal_preload(self, value) -> None:
        self._internal = None if value is None else as_1d("internal_preload", value, self.mechanism.n)
        self._reconfigure()

    @property
    def friction(self) -> MotorFriction | None:
        """The motors' friction that every step compensates (default: the mechanism's,
        ``mechanism.friction``; None: none): tau_f(qdot_a) [N m] is added to the allocated
        torque, so that the joints receive the law's torque. The sum is clipped to the
        torque limit, and a step whose compensation the limit clips reports ``"clipped"``."""
        return self._friction

    @friction.setter
    def friction(self, value: MotorFriction | None) -> None:
        if value is not None and (not isinstance(value, MotorFriction) or value.n != self.mechanism.n):
            raise InputError(f"friction must be a projctl MotorFriction of {self.mechanism.n} motors or None, got "
                             f"{value!r}")
        self._friction = value
        self._reconfigure()

    @property
    def compiled_allocation(self) -> bool:
        """Whether the compiled loop can make this controller's torques: every allocation of
        the projected form, but not a preload schedule (its patterns change with t in Python)
        nor the baseline forms."""
        return self._form == "projected" and (self._schedule is None or len(self._schedule.preloads) == 1)

    @property
    def plain_allocation(self) -> bool:
        """Whether the allocation is the plain minimum-norm torque (15), with no limit, option,
        cap or friction (what a controller description for C++ carries)."""
        return (self._allocation == "min-norm" and self._torque_limit is None and self._weights is None
                and self._preload is None and self._internal is None and self._singular_cap is None)

    def _allocation_settings(self) -> _core.AllocationSettings:
        """The compiled allocation's settings: the weights where ``weighted`` and ``preload``
        read them, the preload for ``preload``, the internal preload except for ``min-max``."""
        method = self._allocation
        opts = AllocationOptions(self._weights if method in ("weighted", "preload") else None,
                                 self._preload if method == "preload" else None,
                                 self._internal if method != "min-max" else None)
        return allocation_settings(method, self.mechanism.n, self._torque_limit, opts, self.mechanism.rtol)

    def _configure(self, target) -> None:
        """Hand the settings to a compiled actuation (``_core.Actuation``) or a compiled
        controller (``_core.Controller``)."""
        s = self._allocation_settings()
        f = self._friction
        empty = np.zeros(0)
        try:
            target.set_allocation(s, self.mechanism.n)
            target.set_singular_margin(self._singular_margin)
            target.set_singular_cap(empty if self._singular_cap is None else self._singular_cap)
            if f is None:
                target.set_friction(empty, empty, 1e-2)
            else:
                target.set_friction(f.viscous, f.coulomb, f.velocity)
        except ValueError as exc:
            raise InputError(str(exc)) from None

    def _reconfigure(self) -> None:
        """Push the settings to the compiled actuations (after the constructor has set them all)."""
        if not self._ready:
            return
        self._configure(self._actuation)
        if self._fused is not None:
            self._configure(self._fused.core)

    _law_params: LawParams | None = None

    @property
    def singular_margin(self) -> float:
        """The margin below which a step is ``"near-singular"``: when sigma_min(A_p)
        (Assumption 1), sigma_min(Z_a) (actuation) or sigma_min(Lambda P) (task) falls below it,
        the law is leaving its domain (default 1e-2; 0 turns the status off)."""
        return self._singular_margin

    @singular_margin.setter
    def singular_margin(self, value: float) -> None:
        self._singular_margin = as_number("singular_margin", value, nonnegative=True)
        self._reconfigure()

    @property
    def singular_torque_cap(self) -> np.ndarray | None:
        """Motor torque cap [N m] applied on near-singular steps (None: no cap; the damped
        inverse, ``damping``, is the other remedy)."""
        return self._singular_cap

    @singular_torque_cap.setter
    def singular_torque_cap(self, value) -> None:
        self._singular_cap = None if value is None else positive_limits("singular_torque_cap", value,
                                                                        self.mechanism.n)
        self._reconfigure()

    @property
    def manifold_tolerance(self) -> float:
        """The largest ||phi(q)|| [m, rad] ``torque`` accepts: a state farther from the
        constraint manifold is refused (project it with ``mechanism.project``)."""
        return self._manifold_tolerance

    @manifold_tolerance.setter
    def manifold_tolerance(self, value: float) -> None:
        self._manifold_tolerance = as_number("manifold_tolerance", value, positive=True)

    @property
    def law_params(self) -> LawParams:
        """The law as the compiled kernels take it."""
        if self._law_params is None:
            mech = self.mechanism
            self._law_params = LawParams(self._law_code, np.ascontiguousarray(self._Kp), np.ascontiguousarray(self._Kd),
                                         self._damping, mech.rtol, mech.active, mech.passive)
        return self._law_params

    @property
    def compiled_target(self) -> Target | None:
        """The desired motion in a form the kernels evaluate, or None (a Python trajectory)."""
        return self._target

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, xd_dot, xdd_d at t [s], checked (the subclass's target)."""
        raise NotImplementedError

    def _baseline_torque(self, state: State, qdd: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    # ------------------------------------------------------------ the law
    def _law_values(self, t: float, state: State, jumped: bool = False) -> ControlOutput:
        """The law at an evaluated state, then the compiled actuation: the step's output."""
        xd, vd, ad = self.desired(t)
        ts = state.task(self.task)
        lp = self.law_params
        tau_par, tau0, Za, b, sc, tau_perp, qdd = _core.control_step(
            state.M, state.h, state.g, state.A, state.Adot_qdot, state.qdot, ts.Lambda, ts.Lambdadot_qdot, ts.x,
            xd, vd, ad, lp.law, lp.Kp, lp.Kd, lp.damping, lp.rtol, lp.active.tolist(), lp.passive.tolist())
        scl = sc.tolist()
        a1, act, task = scl[SC_A1], scl[SC_ACTUATION], scl[SC_TASK]
        active = self.mechanism.active
        if self._form != "projected":
            tau_a = self._baseline_torque(state, qdd)
            if self._friction is not None:
                tau_a = np.asarray(self._actuation.compensate(tau_a, state.qdot[active])[0])
            tau_perp = -tau_par
            tau_perp[active] += tau_a
            th = self._singular_margin
            near = a1 < th or act < th or task < th
            return ControlOutput(tau_a, tau_par, tau_perp, None, ts.x, xd, state.q, state.qdot, state.phi, qdd,
                                 a1, act, task, near, jumped)
        cmd = self._actuation.finish(tau_par, tau0, Za, b, scl, state.qdot[active], jumped, active.tolist())
        a = cmd.allocation
        alloc = Allocation(np.array(cmd.tau_a), self._allocation, STATUSES[a.status], a.tangential_error, a.demand,
                           0.0, a.limit_ratio)
        return self._output(alloc, tau_par, np.array(cmd.tau_perp), cmd.near_singular, ts.x, xd, state.q,
                            state.qdot, state.phi, qdd, a1, act, task, jumped)

    def _output(self, alloc: Allocation, tau_par, tau_perp, near: bool, x, xd, q, qdot, phi, qdd, a1: float,
                act: float, task: float, jumped: bool) -> ControlOutput:
        if near and not self._warned_singular and alloc.status != _status.INVALID:
            self._warned_singular = True
            _LOG.warning("%s on %r: near a singularity (margins: Assumption 1 %.3g, actuation %.3g, task %.3g, "
                         "below singular_margin %.3g); its torques may grow without bound",
                         type(self).__name__, self.mechanism.name, a1, act, task, self._singular_margin)
        return ControlOutput(alloc.tau_a, tau_par, tau_perp, alloc, x, xd, q, qdot, phi, qdd, a1, act, task, near,
                             jumped)

    # ---------------------------------------------------------- entry points
    def torque(self, t: float, q: np.ndarray, qdot: np.ndarray) -> ControlOutput:
        """The control step from the full state (q, q_dot) [rad], [rad/s]; no estimator involved.

        Raises:
            InputError: t is not a finite number, or (q, q_dot) is not a finite state of the
                mechanism's size.
        """
        t = as_number("t", t)
        self._preload_at(t)
        state = self.mechanism.evaluate(q, qdot)
        if state.phi.size and not math.sqrt(state.phi.dot(state.phi)) <= self._manifold_tolerance:
            raise InputError(f"the state is off the constraint manifold (||phi|| = {np.linalg.norm(state.phi):.3g} > "
                             f"manifold_tolerance = {self._manifold_tolerance:g}): pass mechanism.project(q, qdot)")
        return self._law_values(t, state)

    def reset(self, q_a: np.ndarray, qhat_p: np.ndarray) -> None:
        """Start an episode: reset the passive-joint estimator (initial reading q_a, initial
        estimate qhat_p) and re-arm the near-singular warning."""
        self.estimator.reset(q_a, qhat_p)
        self._warned_singular = False

    def _warm_up(self) -> None:
        """Build the compiled step and the evaluator at construction, so that the first
        ``update`` in a 1 kHz loop does no setup."""
        self._ready = True
        self._configure(self._actuation)
        fused = self.compiled_step()
        if fused is not None:
            target = self._target if self._target is not None else explicit_target(*self.desired(0.0))
            fused.prepare(self.law_params, self.estimator.params, target, self._singular_margin)

    def compiled_step(self) -> FusedStep | None:
        """The compiled step where it applies (the controller's own estimator by eq. (28) or
        integration, the projected form; any task, a joint task's rows being coordinate maps of
        the plan); kept until the estimator or ``fused`` changes."""
        key = (self.estimator, self.fused)
        if self._fused_for != key:
            mech, est = self.mechanism, self.estimator
            ok = (self.fused and est.mechanism is mech and est.method != "assemble" and self._form == "projected")
            self._fused = FusedStep(mech, self.task, self.k) if ok else None
            self._fused_for = key
            if self._fused is not None and self._ready:
                self._configure(self._fused.core)
        return self._fused

    def update(self, t: float, q_a: np.ndarray, qdot_a: np.ndarray) -> ControlOutput:
        """A real-loop step: encoder readings of the active joints in [rad], [rad/s], motor
        torques out [N m], with the status and margins.

        The clock: t [s] must be a finite number and must not decrease from one call to the
        next; a gap longer than the estimator's ``max_gap`` (default 100 control periods)
        restarts the estimator from its estimate rather than integrating across it. The
        readings must be finite vectors of the motors' length. A rejected sample raises
        InputError and leaves the controller as it was, ready for the next good sample.

        With the compiled evaluator the estimator step, the evaluation at the estimate and
        the law are one compiled call; the result is the same as ``estimator.update``
        followed by :meth:`torque` (tested)."""
        fused = self.compiled_step()
        n = self.mechanism.n
        offset = self.mechanism.encoder_offset
        if offset is not None:  # the encoders read q_a + o
            q_a = fast_vector("q_a", q_a, n) - offset
        if self._schedule is not None:
            self._preload_at(t)
        # (arrays made by cached compiled code carry an equal but distinct float64 dtype object)
        if fused is None or not (type(q_a) is np.ndarray and type(qdot_a) is np.ndarray
                                 and (q_a.dtype is _F64 or q_a.dtype == _F64)
                                 and (qdot_a.dtype is _F64 or qdot_a.dtype == _F64) and q_a.ndim == 1
                                 and qdot_a.ndim == 1):
            q_a = fast_vector("q_a", q_a, n)
            qdot_a = fast_vector("qdot_a", qdot_a, n)
            if fused is None:
                estimate = self.estimator.update(t, q_a, qdot_a)
                # (the estimate is off the manifold while it converges: no manifold check here)
                evaluated = self.mechanism.evaluate(estimate.q, estimate.qdot)
                return self._law_values(t, evaluated, self.estimator.jumped)
        est = self.estimator
        dt, correct, previous = est.timing(t)
        target = self._target
        if target is None:
            target = explicit_target(*self.desired(t))
        packed = fused.run(self.law_params, est.params, previous, target, q_a, qdot_a, dt, correct, float(t))
        if packed.size == 0:  # the readings have the wrong length or are not finite: say which
            fast_vector("q_a", q_a, n)
            fast_vector("qdot_a", qdot_a, n)
            raise InputError("q_a and qdot_a must be finite vectors of the motors' length")  # not reached
        est.state, v = fused.decode(packed)
        est.t = float(t)
        cs = fused.command_scalars(packed)
        alloc = Allocation(fused.command(packed), self._allocation, STATUSES[int(cs[CS_ALLOCATION])], cs[CS_ERROR],
                           cs[CS_DEMAND], 0.0, cs[CS_RATIO])
        return self._output(alloc, v.tau_par, fused.command_perp(packed), cs[CS_NEAR] > 0.5, v.x, v.x_d, v.q, v.qdot,
                            v.phi, v.qdd, v.assumption1_margin, v.actuation_margin, v.task_margin, v.estimator_jump)


class TrackingController(ProjectedController):
    r"""Projected inverse-dynamics tracking, eq. (18).

    law="paper": eq. (18) as printed (with xdd_d in the bracket, docs/theory.md),

        tau_par = P (C q_dot + g) + P M Lambda^+ (xdd_d - Lambdadot q_dot + K_D e_dot + K_P e);

    law="consistent": the constraint-consistent form (docs/theory.md), exact whenever
    Lambda P has full row rank,

        qdd* = P (Lambda P)^+ (a* - Lambdadot q_dot + Lambda A^+ Adot q_dot) - A^+ Adot q_dot,
        a*   = xdd_d + K_D (xd_dot - x_dot) + K_P (x_d - x),
        tau_par = P (C q_dot + g + M qdd*),

    computed with P (Lambda P)^+ = Z (Lambda Z)^+ (Z the null-space basis of A).

    Args:
        mechanism: the controller's model of the mechanism.
        trajectory: a :class:`~.trajectory.Trajectory`: a callable t -> (x_d, xd_dot, xdd_d), each
            of the task's size k, optionally with a compiled form.
        Kp, Kd: positive-definite k x k gains (scalars or diagonals accepted) [1/s^2], [1/s].
        law: "paper" or "consistent", or a law object with its gains (``Consistent(Kp, Kd,
            damping)``, ``Paper(Kp, Kd)``, :mod:`.choices`), whose gains then replace Kp, Kd.
        allocation: "min-norm", "bounded", "min-max", "weighted" or "preload"
            (:mod:`projctl.core.allocation`), or an allocation object carrying its limit,
            weights and preload (``MinNorm()``, ``Bounded(3.2)``, ``MinMax(3.2)``,
            ``Weighted(w, limit)``, ``Preloaded(signs, floor, limit)``, :mod:`.choices`).
        torque_limit: motor limits [N m] for the bounded / min-max allocations.
        weights, preload, internal_preload: the ``weighted`` and ``preload`` allocations'
            weights and (signs, floor [N m]), and a motor torque xi [N m] whose internal part
            is added (see the properties of the same names).
        form: "projected" (the paper's torque), or a baseline producing the same motion:
            "unprojected" (tree inverse dynamics, passive torque removed by the
            smallest constraint force, docs/reproduction.md) or "reduced" (D'Alembert /
            Nakamura reduced coordinates).
        estimator: a PassiveJointEstimator, or its method name, used by ``update``.
        rate: control rate [Hz] (for the estimator's default gain).
        damping: law "consistent" only: a damped inverse of Lambda P near task
            singularities, V diag(s / (s^2 + damping^2)) U^T [same units as the singular
            values of Lambda Z, m/rad]; 0 (default) is the exact law. It trades tracking
            accuracy for bounded torques where sigma_min(Lambda P) (``task_margin``) is small.
    """

    def __init__(self, mechanism: Mechanism, trajectory: Trajectory, Kp=480.0, Kd=45.0, law: str = "consistent",
                 task: str | None = None, allocation: str = "min-norm", torque_limit=None,
                 form: str = "projected", estimator: PassiveJointEstimator | str | None = None,
                 rate: float = 1000.0, damping: float = 0.0, *, weights=None, preload=None,
                 internal_preload=None) -> None:
        if isinstance(law, LAW_TYPES):  # a law object (projctl.control.choices): its gains win
            Kp, Kd = law.Kp, law.Kd
            damping = getattr(law, "damping", damping)
            law = law.name
        super().__init__(mechanism, task, allocation, torque_limit, estimator, rate, weights, preload,
                         internal_preload)
        choice("law", law, LAWS)
        choice("form", form, FORMS)
        self._law_name = law
        self._law_code = LAW_PAPER if law == "paper" else LAW_CONSISTENT
        self._form = form
        self.damping = damping
        self.Kp = Kp
        self.Kd = Kd
        self.trajectory = trajectory
        self._warm_up()

    @property
    def trajectory(self) -> Trajectory:
        """The desired motion; setting it checks it as the constructor does."""
        return self._trajectory

    @trajectory.setter
    def trajectory(self, trajectory: Trajectory) -> None:
        if not callable(trajectory):
            raise InputError(f"trajectory must be a callable t -> (x_d, xd_dot, xdd_d), got {type(trajectory).__name__}")
        previous = getattr(self, "_trajectory", None)
        self._trajectory = trajectory
        try:
            self.desired(0.0)  # a wrong trajectory fails here, not in the loop
            self._target = _checked_target(trajectory, self.k)
        except InputError:
            if previous is not None:
                self._trajectory = previous
            raise

    @property
    def law(self) -> str:
        """"paper" (eq. (18) as printed) or "consistent"."""
        return self._law_name

    @property
    def form(self) -> str:
        """"projected", or a baseline torque form ("unprojected", "reduced")."""
        return self._form

    def desired(self, t: float):
        try:
            xd, vd, ad = self._trajectory(t)
        except (TypeError, ValueError) as exc:
            raise InputError(f"trajectory(t) must return (x_d, xd_dot, xdd_d): {exc}") from exc
        k = self.k
        return (fast_vector("trajectory x_d", xd, k), fast_vector("trajectory xd_dot", vd, k),
                fast_vector("trajectory xdd_d", ad, k))

    def _baseline_torque(self, state: State, qdd: np.ndarray) -> np.ndarray:
        from .baselines import reduced_torque, unprojected_torque

        # The baselines need the full torque M qdd + h of the same motion.
        tau = state.M @ qdd + state.h
        fn = unprojected_torque if self._form == "unprojected" else reduced_torque
        tau_a = fn(state, tau)
        if self._torque_limit is not None:
            tau_a = np.clip(tau_a, -self._torque_limit, self._torque_limit)
        return tau_a


def _checked_target(trajectory: object, k: int) -> Target | None:
    """The trajectory's compiled form when it has one of the task's size k, else None."""
    compiled = getattr(trajectory, "compiled", None)
    target = compiled() if callable(compiled) else None
    if target is None:
        return None
    if not isinstance(target, Target):
        raise InputError(f"trajectory.compiled() must return a projctl Target or None, got {type(target).__name__}")
    arrays = (target.p0, target.p1, target.p2) + ((target.p3,) if target.kind == 1 else ())
    if target.kind in (0, 1) and any(np.shape(a) != (k,) for a in arrays):
        raise InputError(f"trajectory.compiled() must describe a motion of the task's size {k}")
    return target


class SetpointController(ProjectedController):
    r"""Lyapunov set-point regulation, eq. (23), motor form (27):

        tau_par = -P Lambda^T (K_D x_dot + K_P (x - x_d)) + P g(q),   tau_a = P1^+ tau_par

    (the K_D a_dot of (27) is K_D x_dot, docs/theory.md). x must have d components
    (Theorem 2); K_P, K_D are positive-definite d x d gains [N m / m], [N m s / m].
    """

    _law_code = LAW_SETPOINT

    def __init__(self, mechanism: Mechanism, setpoint, Kp=50.0, Kd=5.0, task: str | None = None,
                 allocation: str = "min-norm", torque_limit=None,
                 estimator: PassiveJointEstimator | str | None = None, rate: float = 1000.0, *, weights=None,
                 preload=None, internal_preload=None) -> None:
        super().__init__(mechanism, task, allocation, torque_limit, estimator, rate, weights, preload,
                         internal_preload)
        self._zero_k = np.zeros(self.k)
        self.setpoint = setpoint
        self.Kp = Kp
        self.Kd = Kd
        self._warm_up()

    @property
    def setpoint(self) -> np.ndarray:
        """The set point x_d (k); setting it checks it as the constructor does."""
        return self._setpoint

    @setpoint.setter
    def setpoint(self, value) -> None:
        self._setpoint = as_1d("setpoint", value, self.k)
        self._target = explicit_target(self._setpoint, self._zero_k, self._zero_k)

    def desired(self, t: float):
        return self._setpoint, self._zero_k, self._zero_k
