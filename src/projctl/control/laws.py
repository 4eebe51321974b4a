r"""The paper's controllers: projected inverse dynamics (18) and the Lyapunov regulator (23)/(27).

Each computes the tangential torque tau_par from the evaluated state and hands it to the
allocation (min-norm (15), bounded (16), min-max, weighted, preload). A controller composes a
law, an allocation and an estimator, and holds one compiled controller
(``projctl._core.Controller``, C++ ``projctl::RealtimeController``) that does the whole step.
Two entry points, one compiled call each:

* ``update(t, q_a, qdot_a)``: for the 1 kHz loop; sees only the active encoders. The
  clock, the passive-joint estimator, the evaluation at the estimate, the law, the
  allocation within the limits, the status, the near-singular cap, the drives' friction and
  the refusal of a non-finite torque.
* ``torque(t, q, qdot)``: the same law from the full state, no estimator involved.

Both return the compiled controller's :class:`~.output.ControlOutput`, whose arrays are
views on its buffers, valid until its next call (``.copy()`` keeps one). The baseline torque
forms ("unprojected", "reduced") are computed in Python from the law's motion.
"""

from __future__ import annotations

import logging
import math
import warnings

import numpy as np

from .. import _core
from .._kernels.layout import SC_A1, SC_ACTUATION, SC_TASK, TARGET_PIECEWISE, LawParams, Target, explicit_target
from ..core import status as _status
from ..core.allocation import AllocationOptions, Preload
from ..core.allocation import settings as allocation_settings
from ..core.tolerance import SINGULAR_MARGIN
from ..core.validation import as_1d, as_number, as_vector, choice, fast_vector, gain_matrix, positive_limits
from ..errors import InputError
from ..model.assembly import MANIFOLD_TOLERANCE
from ..model.diagnostics import require_assumption1
from ..model.drives import MotorFriction
from ..model.legged import base_coordinates
from ..model.mechanism import Mechanism
from ..model.state import State
from .choices import LAW_TYPES, allocation_keywords
from .estimator import PassiveJointEstimator
from .output import ControlOutput
from .preload import PreloadSchedule
from .trajectory import Trajectory

_LOG = logging.getLogger("projctl")

DEFAULT_SINGULAR_MARGIN = SINGULAR_MARGIN
"""The default ``singular_margin`` (:data:`projctl.core.tolerance.SINGULAR_MARGIN`)."""
DEFAULT_MANIFOLD_TOLERANCE = MANIFOLD_TOLERANCE
READERS = {"weights": ("weighted", "preload"), "preload": ("preload",),
           "internal_preload": ("min-norm", "bounded", "weighted", "preload")}
"""Which allocation methods read each setting a controller holds (the compiled Allocator
refuses the others); a controller keeps them all across a switch of allocation."""
"""The default ``manifold_tolerance`` [m, rad] of ``torque``."""

LAWS = ("paper", "consistent")
ALLOCATIONS = ("min-norm", "bounded", "min-max", "weighted", "preload")
FORMS = ("projected", "unprojected", "reduced")


class ProjectedController:
    """The common part of the controllers: gains, allocation, estimator, the two entry points."""

    _law_name = "consistent"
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
        self._ready = False  # the settings reach the compiled controller once all are set
        self._core = None  # the compiled controller (projctl._core.Controller), made by _warm_up
        self._stepper = None  # the same where update takes the compiled step, else None
        self._warned_singular = False
        self._warned_runaway = False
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
        self._law_changed()

    @property
    def Kd(self) -> np.ndarray:
        """The derivative gain, k x k, symmetric positive definite."""
        return self._Kd

    @Kd.setter
    def Kd(self, value) -> None:
        self._Kd = gain_matrix("Kd", value, self.k)
        self._law_changed()

    @property
    def damping(self) -> float:
        """The damping of the consistent law's inverse of Lambda P (0: exact)."""
        return self._damping

    @damping.setter
    def damping(self, value: float) -> None:
        self._damping = as_number("damping", value, nonnegative=True)
        self._law_changed()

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
        opts = AllocationOptions(*(value if method in READERS[name] else None
                                   for name, value in self._held_settings().items()))
        return allocation_settings(method, self.mechanism.n, self._torque_limit, opts, self.mechanism.rtol)

    def _configure(self, core) -> None:
        """Hand the settings to the compiled controller (``_core.Controller``)."""
        s = self._allocation_settings()
        f = self._friction
        empty = np.zeros(0)
        offset = self.mechanism.encoder_offset
        try:
            core.set_allocation(s, self.mechanism.n)
            core.set_singular_margin(self._singular_margin)
            core.set_period(1.0 / self.rate)
            core.set_singular_cap(empty if self._singular_cap is None else self._singular_cap)
            core.set_drives(empty if offset is None else np.asarray(offset, dtype=float),
                            empty if f is None else f.viscous, empty if f is None else f.coulomb,
                            1e-2 if f is None else f.velocity)
            if self.mechanism.contacts:
                from ..model.legged import contact_set

                core.set_contacts(contact_set(self.mechanism))
        except ValueError as exc:
            raise InputError(str(exc)) from None

    def _reconfigure(self) -> None:
        """Push the settings to the compiled controller (after the constructor has set them all),
        and say so when a setting is held that the allocation does not read."""
        self._warn_unread()
        if self._ready:
            self._configure(self._core)

    def _warn_unread(self) -> None:
        """A UserWarning, once per setting and method, for a held setting that the method does
        not read (it is kept for a switch to a method that does; see _allocation_settings)."""
        method = getattr(self, "_allocation", None)
        unread = {name for name, value in self._held_settings().items()
                  if value is not None and method not in READERS[name]}
        for name in sorted(unread - getattr(self, "_unread_said", set())):
            warnings.warn(f"{name} is set but allocation={method!r} does not read it (read by "
                          f"{', '.join(repr(m) for m in READERS[name])}); it is kept for a switch of allocation",
                          UserWarning, stacklevel=4)
        self._unread_said = unread

    def _held_settings(self) -> dict:
        """The allocation settings the controller holds, in AllocationOptions' order (None: not
        set; the constructor may ask before it has set them all)."""
        return {"weights": getattr(self, "_weights", None), "preload": getattr(self, "_preload", None),
                "internal_preload": getattr(self, "_internal", None)}

    def _law_changed(self) -> None:
        self._law_params = None
        if self._ready:
            lp = self.law_params
            self._core.set_law(lp)

    def _target_changed(self) -> None:
        """Hand the compiled target to the compiled controller (a Python trajectory's values
        travel with each step instead)."""
        t = self._target
        if self._ready and t is not None:
            self._core.set_target(t)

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
            self._law_params = LawParams(self._law_name, self._Kp, self._Kd, self._damping, mech.rtol,
                                         mech.active.tolist(), mech.passive.tolist(), base_coordinates(mech))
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
    def _baseline_values(self, t: float, state: State, jumped: bool = False) -> ControlOutput:
        """A baseline torque form at an evaluated state: the law's motion, then the baseline's
        motor torque (no projected allocation; status "baseline")."""
        xd, vd, ad = self.desired(t)
        ts = state.task(self.task)
        lp = self.law_params
        tau_par, _, _, _, sc, _, qdd = _core.control_step(
            state.M, state.h, state.g, state.A, state.Adot_qdot, state.qdot, ts.Lambda, ts.Lambdadot_qdot, ts.x,
            xd, vd, ad, lp)
        scl = sc.tolist()
        a1, act, task = scl[SC_A1], scl[SC_ACTUATION], scl[SC_TASK]
        active = self.mechanism.active
        tau_a = self._baseline_torque(state, qdd)
        if self._friction is not None:
            tau_a = self._core.compensate(tau_a, state.qdot[active])
        tau_perp = -tau_par
        tau_perp[active] += tau_a
        return ControlOutput(tau_a, tau_par, tau_perp, ts.x, xd, state.q, state.qdot, state.phi, qdd, a1, act, task,
                             _core.near_singular(a1, act, task, self._singular_margin), jumped)

    def _warn(self, out: ControlOutput) -> None:
        """The near-singular and runaway warnings, once per episode each."""
        if out.runaway and not self._warned_runaway and out.status != _status.INVALID:
            self._warned_runaway = True
            _LOG.warning("%s on %r: the law commands an acceleration of %.3g [rad/s^2 or m/s^2], more than a control "
                         "period can take (status 'runaway'): its torque is out of proportion",
                         type(self).__name__, self.mechanism.name, float(np.abs(out.qdd).max()))
        if not out.near_singular:
            return
        if not self._warned_singular and out.status != _status.INVALID:
            self._warned_singular = True
            # (the rule: a margin, or the actuation and task margins' product, below singular_margin)
            _LOG.warning("%s on %r: near a singularity (margins: Assumption 1 %.3g, actuation %.3g, task %.3g, "
                         "actuation x task %.3g; one of them below singular_margin %.3g); its torques may grow "
                         "without bound", type(self).__name__, self.mechanism.name, out.assumption1_margin,
                         out.actuation_margin, out.task_margin, out.actuation_margin * out.task_margin,
                         self._singular_margin)

    def _compiled_torque(self, t: float, q, qdot, tolerance: float, jumped: bool) -> ControlOutput:
        """The compiled controller's step from a full state (one call; see :meth:`torque`)."""
        core = self._core
        try:
            if self._target is None:
                xd, vd, ad = self.desired(t)
                out = core.torque(t, q, qdot, tolerance, jumped, xd, vd, ad)
            else:
                out = core.torque(t, q, qdot, tolerance, jumped)
        except ValueError as exc:  # the core's checks
            raise InputError(str(exc)) from None
        except TypeError:  # a state of another type: convert it, or say what is wrong
            N = self.mechanism.N
            return self._compiled_torque(t, as_vector("q", q, N), as_vector("qdot", qdot, N), tolerance, jumped)
        if out.near_singular or out.runaway:
            self._warn(out)
        return out

    # ---------------------------------------------------------- entry points
    def torque(self, t: float, q: np.ndarray, qdot: np.ndarray) -> ControlOutput:
        """The control step from the full state (q, q_dot) [rad], [rad/s]; no estimator involved.

        One compiled call for the projected form (the evaluation, the law, the allocation and
        the command). The result's arrays are views on the controller's buffers for ``torque``,
        valid until its next ``torque`` call: ``.copy()`` keeps them.

        Raises:
            InputError: t is not a finite number, (q, q_dot) is not a finite state of the
                mechanism's size, or the state is farther than ``manifold_tolerance`` from
                the constraint manifold.
        """
        t = as_number("t", t)
        self._preload_at(t)
        if self._form == "projected":
            return self._compiled_torque(t, q, qdot, self._manifold_tolerance, False)
        state = self.mechanism.evaluate(q, qdot)
        if state.phi.size and not math.sqrt(state.phi.dot(state.phi)) <= self._manifold_tolerance:
            raise InputError(f"the state is off the constraint manifold (||phi|| = {np.linalg.norm(state.phi):.3g} > "
                             f"manifold_tolerance = {self._manifold_tolerance:g}): pass mechanism.project(q, qdot)")
        return self._baseline_values(t, state)

    def reset(self, q_a: np.ndarray, qhat_p: np.ndarray) -> None:
        """Start an episode: reset the passive-joint estimator (initial reading q_a, initial
        estimate qhat_p) and re-arm the near-singular warning."""
        self.estimator.reset(q_a, qhat_p)
        self._warned_singular = False
        self._warned_runaway = False

    def _warm_up(self) -> None:
        """Build the compiled controller at construction and hand it every setting, so that
        the first ``update`` in a 1 kHz loop does no setup."""
        mech = self.mechanism
        slot = mech.plan.tasks[self.task]
        self._core = _core.Controller(mech.evaluator.core, slot.start, slot.stop)
        self._ready = True
        self._configure(self._core)
        self._law_changed()
        self._target_changed()
        self.compiled_step()

    def compiled_step(self):
        """The compiled controller (``projctl._core.Controller``) where ``update`` takes its
        compiled step (the controller's own estimator by eq. (28) or integration, the
        projected form; any task), else None. That step owns the estimator's state and clock
        (:meth:`PassiveJointEstimator.attach`)."""
        est, fused, key = self.estimator, self.fused, self._fused_for
        if key is None or key[0] is not est or key[1] is not fused:  # (identity: a step's cost)
            key = (est, fused)
            mech = self.mechanism
            ok = self.fused and est.mechanism is mech and est.method != "assemble" and self._form == "projected"
            self._stepper = self._core if ok else None
            if ok:
                est.attach(self._core)
            elif self._fused_for is not None and self._fused_for[0]._owner is self._core:
                self._fused_for[0]._detach()
            self._fused_for = key
        return self._stepper

    def update(self, t: float, q_a: np.ndarray, qdot_a: np.ndarray) -> ControlOutput:
        """A real-loop step: encoder readings of the active joints in [rad], [rad/s], motor
        torques out [N m], with the status and margins.

        The clock: t [s] must be a finite number and must not decrease from one call to the
        next; a gap longer than the estimator's ``max_gap`` (default 100 control periods)
        restarts the estimator from its estimate rather than integrating across it. The
        readings must be finite vectors of the motors' length. A rejected sample raises
        InputError and leaves the controller as it was, ready for the next good sample.

        With the compiled step this is one call into the compiled controller: the clock, the
        estimator step, the evaluation at the estimate, the law, the allocation and the
        command. The result's arrays are views on the controller's buffers, valid until the
        next ``update``: ``.copy()`` keeps them. The result is the same as ``estimator.update``
        followed by :meth:`torque` (tested)."""
        core = self.compiled_step()
        if core is None:
            return self._estimated_update(t, q_a, qdot_a)
        if self.estimator._owner is not core:
            self.estimator.attach(core)
        if self._schedule is not None:
            self._preload_at(t)
        target = self._target
        if target is None:  # a Python trajectory: its values travel with the step, checked in C++
            try:
                xd, vd, ad = self._trajectory(t)
            except (TypeError, ValueError) as exc:
                raise InputError(f"trajectory(t) must return (x_d, xd_dot, xdd_d): {exc}") from exc
        try:
            out = core.update(t, q_a, qdot_a) if target is not None else core.update(t, q_a, qdot_a, xd, vd, ad)
        except ValueError as exc:  # the core's checks: the clock, the readings, the target
            raise InputError(str(exc)) from None
        except TypeError:  # arguments of other types: convert them, or say which is wrong
            out = self._converted_update(core, t, q_a, qdot_a)
        if out.restarted:
            _LOG.warning("passive-joint estimator: more than max_gap = %.3g s between samples; restarting from the "
                         "current estimate", self.estimator.max_gap)
        if out.near_singular or out.runaway:
            self._warn(out)
        return out

    def _converted_update(self, core, t, q_a, qdot_a) -> ControlOutput:
        n = self.mechanism.n
        t = as_number("t", t)
        q_a, qdot_a = fast_vector("q_a", q_a, n), fast_vector("qdot_a", qdot_a, n)
        try:
            if self._target is not None:
                return core.update(t, q_a, qdot_a)
            return core.update(t, q_a, qdot_a, *self.desired(t))
        except ValueError as exc:
            raise InputError(str(exc)) from None

    def _estimated_update(self, t: float, q_a, qdot_a) -> ControlOutput:
        """``update`` without the compiled step: the estimator's ``update``, then the law from
        its estimate (no manifold check: the estimate is off the manifold while it converges)."""
        n = self.mechanism.n
        q_a = fast_vector("q_a", q_a, n)
        offset = self.mechanism.encoder_offset
        if offset is not None:  # the encoders read q_a + o
            q_a = q_a - offset
        qdot_a = fast_vector("qdot_a", qdot_a, n)
        if self._schedule is not None:
            self._preload_at(t)
        estimate = self.estimator.update(t, q_a, qdot_a)
        jumped = self.estimator.jumped
        if self._form == "projected":
            return self._compiled_torque(float(t), estimate.q, estimate.qdot, math.inf, jumped)
        return self._baseline_values(t, self.mechanism.evaluate(estimate.q, estimate.qdot), jumped)


class TrackingController(ProjectedController):
    r"""Projected inverse-dynamics tracking, eq. (18).

    law="paper": eq. (18) as printed, with the xdd_d its bracket omits restored (docs/theory.md),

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
        self._target_changed()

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
    if target.kind == TARGET_PIECEWISE:
        knots, C = np.asarray(target.p0), np.asarray(target.table)
        segments = knots.size - 1
        if (segments < 1 or C.ndim != 2 or C.shape[1] != k or C.shape[0] % segments or not C.shape[0]
                or not np.all(np.diff(knots) > 0) or not np.all(np.isfinite(C))):
            raise InputError(f"trajectory.compiled(): a piecewise target needs increasing knots and finite "
                             f"coefficients of the task's size {k}, a block of rows per segment")
    return target


class SetpointController(ProjectedController):
    r"""Lyapunov set-point regulation, eq. (23), motor form (27):

        tau_par = -P Lambda^T (K_D x_dot + K_P (x - x_d)) + P g(q),   tau_a = P1^+ tau_par

    (the K_D a_dot of (27) is K_D x_dot, docs/theory.md). x must have d components
    (Theorem 2); K_P, K_D are positive-definite d x d gains [N m / m], [N m s / m].
    """

    _law_name = "setpoint"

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
        self._target_changed()

    def desired(self, t: float):
        return self._setpoint, self._zero_k, self._zero_k
