r"""The paper's controllers: projected inverse dynamics (18) and the Lyapunov regulator (23)/(27).

Each computes the tangential torque tau_par from an evaluated :class:`State` and
hands it to the allocation of the projection core (min-norm (15), bounded (16) or
min-max). Two entry points:

* ``torque(t, q, qdot)``: a pure evaluation from the full state, returns tau_a [N m].
* ``update(t, q_a, qdot_a)``: for a real loop; sees only the active joints, runs the
  passive-joint estimator and returns a :class:`ControlOutput` with diagnostics.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import _kernels as _K
from .._validation import as_vector, fast_vector, gain_matrix, positive_limits
from ..allocation import Allocation, allocate_reduced
from ..errors import InputError
from ..mechanism import Mechanism, State
from .estimator import PassiveJointEstimator
from .trajectory import Sinusoid

_F64 = np.dtype(np.float64)
_NAN = float("nan")

LAWS = ("paper", "consistent")
ALLOCATIONS = ("min-norm", "bounded", "min-max")
FORMS = ("projected", "unprojected", "reduced")


@dataclass
class ControlOutput:
    """One control step.

    Attributes:
        tau_a: actuator torque [N m] (finite, within the limits when limits are set).
        tau_par: tangential torque P tau (N).
        tau_perp: [tau_a; 0] - tau_par, the impotent normal component (N), eq. (8)-(9).
        allocation: the :class:`Allocation` (None for the baseline torque forms).
        x, x_d: task value and desired value.
        q, qdot: the state the law used (estimated when from ``update``).
        phi: closure residual at that state.
        assumption1_margin, actuation_margin, task_margin: singular-value margins.
    """

    tau_a: np.ndarray
    tau_par: np.ndarray
    tau_perp: np.ndarray
    allocation: Allocation | None
    x: np.ndarray
    x_d: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    phi: np.ndarray
    assumption1_margin: float
    actuation_margin: float
    task_margin: float


def _min_norm_allocation(tau0: np.ndarray, err: float, demand: float) -> Allocation:
    """The Allocation of the minimum-norm torque (15) without limits: exact unless
    Proposition 2 fails (err = ||Z_a^T tau0 - b||)."""
    status = "ok" if err <= 1e-9 * max(1.0, demand) else "unreachable"
    return Allocation(tau0, "min-norm", status, err, demand, 0.0, _NAN)


class _ProjectedController:
    """The common part of the controllers: allocation, estimator, the two entry points."""

    Kp: np.ndarray
    Kd: np.ndarray

    def __init__(self, mechanism: Mechanism, task: str | None, allocation: str,
                 torque_limit, estimator: PassiveJointEstimator | str | None, rate: float) -> None:
        if not isinstance(mechanism, Mechanism):
            raise InputError("mechanism must be a projctl Mechanism")
        self.mechanism = mechanism
        self.task = mechanism.task_name(task)
        self.k = mechanism.tasks[self.task].size
        if allocation not in ALLOCATIONS:
            raise InputError(f"allocation must be one of {ALLOCATIONS}, got {allocation!r}")
        self.allocation = allocation
        limit = torque_limit if torque_limit is not None else mechanism.torque_limit
        self.torque_limit = None if limit is None else positive_limits("torque_limit", limit, mechanism.n)
        if allocation == "bounded" and self.torque_limit is None:
            raise InputError("allocation='bounded' needs torque_limit (or a mechanism with torque limits)")
        mechanism.require_assumption1(mechanism.projection(mechanism.home), type(self).__name__)
        if rate <= 0:
            raise InputError(f"rate must be positive [Hz], got {rate}")
        if estimator is None or isinstance(estimator, str):
            estimator = PassiveJointEstimator(mechanism, estimator or "dynamic", dt=1.0 / rate)
        self.estimator = estimator

    # Subclasses: the law code for the kernel and the desired task value at t.
    _law = 1
    damping = 0.0
    _baseline = False  # a baseline torque form instead of the projected allocation

    def _baseline_torque(self, state: State | None, qdd) -> np.ndarray:
        raise NotImplementedError

    def _targets(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def tangential_torque(self, t: float, state: State) -> tuple[np.ndarray, np.ndarray]:
        """tau_par (N) of the law at (t, state), and x_d."""
        out = self._kernel(t, state)
        return out[0], out[7]

    def _kernel(self, t: float, state: State):
        xd, vd, ad = self._targets(t)
        ts = state.task(self.task)
        mech = self.mechanism
        tau_par, tau0, Za, b, sc, tau_perp, qdd = _K.control_step(
            state.M, state.h, state.g, state.A, state.Adot_qdot, state.qdot, ts.Lambda, ts.Lambdadot_qdot, ts.x,
            xd, vd, ad, self.Kp, self.Kd, mech.active, mech.passive, self._law, mech.rtol, self.damping)
        return tau_par, tau0, Za, b, sc, tau_perp, ts.x, xd, qdd

    def _allocate(self, state: State | None, tau_par, tau0, reduced, sc, qdd) -> tuple[np.ndarray, Allocation | None]:
        """The motor torque of the law's tau_par; ``reduced()`` gives (Z_a, b) of the reduced
        problem Z_a^T tau_a = b, needed only when a limit binds."""
        if self._baseline:
            return self._baseline_torque(state, qdd), None
        tol, err, demand = sc[0], sc[5], sc[6]  # Python floats (sc is a list)
        lim = self.torque_limit
        exact = err <= 1e-9 * max(1.0, demand)
        if self.allocation == "min-norm" and lim is None:
            return tau0, _min_norm_allocation(tau0, err, demand)
        if self.allocation == "bounded" and exact and np.all(np.abs(tau0) <= lim):
            # No limit active: the QP's solution is the minimum-norm torque (eq. (16) -> (15)).
            return tau0, Allocation(tau0, "bounded", "ok", err, demand, 0.0, float(np.max(np.abs(tau0) / lim)))
        Za, b = reduced()
        alloc = allocate_reduced(Za, b, tol, lim, self.allocation, svd=_K.thin_svd(Za, tol))
        return alloc.tau_a, alloc

    def step(self, t: float, q: np.ndarray, qdot: np.ndarray) -> ControlOutput:
        """Full control step from the full state (q, q_dot)."""
        return self._output(t, self.mechanism.evaluate(q, qdot))

    def _output(self, t: float, state: State) -> ControlOutput:
        tau_par, tau0, Za, b, sc, tau_perp, x, xd, qdd = self._kernel(t, state)
        return self._finish(state, tau_par, tau0, lambda: (Za, b), sc.tolist(), tau_perp, qdd, x, xd, state.q,
                            state.qdot, state.phi)

    def _finish(self, state: State | None, tau_par, tau0, reduced, sc, tau_perp, qdd, x, xd, q, qdot,
                phi) -> ControlOutput:
        tau_a, alloc = self._allocate(state, tau_par, tau0, reduced, sc, qdd)
        if not math.isfinite(tau_a.dot(tau_a)):
            # Never send a NaN to a motor: zero torque, and say so.
            tau_a = np.zeros(self.mechanism.n)
            alloc = Allocation(tau_a, self.allocation, "invalid", float("inf"), float("nan"), float("nan"),
                               float("nan"))
        if tau_a is not tau0:  # a limited or baseline torque: its own normal component
            tau_perp = -tau_par
            tau_perp[self.mechanism.active] += tau_a
        return ControlOutput(tau_a, tau_par, tau_perp, alloc, x, xd, q, qdot, phi, sc[2], sc[3], sc[4])

    def torque(self, t: float, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """tau_a [N m] (length n) from the full state; no estimator involved."""
        return self.step(t, q, qdot).tau_a

    def reset(self, q_a: np.ndarray, qhat_p: np.ndarray) -> None:
        """Reset the passive-joint estimator (initial reading q_a, initial estimate qhat_p)."""
        self.estimator.reset(q_a, qhat_p)

    def update(self, t: float, q_a: np.ndarray, qdot_a: np.ndarray) -> ControlOutput:
        """A real-loop step: encoder readings of the active joints in, motor torques out.

        With the compiled evaluator (:mod:`projctl.native`), the estimator step, the
        evaluation at the estimate and the law are one compiled call; the result is the
        same as ``estimator.update`` followed by :meth:`step` (tested)."""
        mech = self.mechanism
        est = self.estimator
        sizes = self._sizes if est is self._sizes_estimator and self.fused is self._sizes_fused else self._fused_sizes()
        ev = None if sizes is None else (mech._ev or mech._native())
        # (arrays made by cached compiled code carry an equal but distinct float64 dtype object)
        if ev is None or not (type(q_a) is np.ndarray and type(qdot_a) is np.ndarray
                              and (q_a.dtype is _F64 or q_a.dtype == _F64)
                              and (qdot_a.dtype is _F64 or qdot_a.dtype == _F64) and q_a.ndim == 1
                              and qdot_a.ndim == 1):
            q_a = fast_vector("q_a", q_a, mech.n)
            qdot_a = fast_vector("qdot_a", qdot_a, mech.n)
            if ev is None:
                out = est.update(t, q_a, qdot_a)
                return self.step(t, out.q, out.qdot)
        # (the kernel checks the readings' lengths and finiteness itself: see below)
        t_before, feedforward_before = est._t, est._feedforward
        dt, correct = est._clock(t)
        sine = self._sine
        if sine is not None:
            targets = sine
        else:
            xd, vd, ad = self._targets(t)
            targets = (xd, vd, ad, ad)  # the kernel's targets are 4 arrays in both cases
        out = _K.native_update(ev, mech._plan, sizes, est.qhat, est._feedforward, q_a, qdot_a, dt, est.K_w, correct,
                               targets, sine is not None, float(t), self.Kp, self.Kd, mech.active, mech.passive,
                               self._law, mech.rtol, self.damping)
        if out.size == 0:  # the readings have the wrong length or are not finite
            est._t, est._feedforward = t_before, feedforward_before
            fast_vector("q_a", q_a, mech.n)
            fast_vector("qdot_a", qdot_a, mech.n)
            raise InputError("q_a and qdot_a must be finite vectors of the motors' length")  # not reached
        s = self._slices
        est.qhat, est._feedforward = out[s[0]], out[s[3]]
        tau_par, tau0, tau_perp, sc = out[s[7]], out[s[8]], out[s[9]], out[s[11]].tolist()
        # (checked every step: torque_limit and allocation may be changed between steps)
        if (self.torque_limit is None and self.allocation == "min-norm" and not self._baseline
                and math.isfinite(tau0.dot(tau0))):
            # The common case without the general allocation path: tau_a = tau0, eq. (15).
            return ControlOutput(tau0, tau_par, tau_perp, _min_norm_allocation(tau0, sc[5], sc[6]), out[s[5]],
                                 out[s[6]], out[s[1]], out[s[2]], out[s[4]], sc[2], sc[3], sc[4])
        tail = s[-1].start
        n = mech.n

        def reduced():
            d = (out.size - tail) // (n + 1)
            return out[tail + d :].reshape(n, d), out[tail : tail + d]

        return self._finish(None, tau_par, tau0, reduced, sc, tau_perp, out[s[10]], out[s[5]], out[s[6]], out[s[1]],
                            out[s[2]], out[s[4]])

    _sine: tuple | None = None  # a Sinusoid's parameters, evaluated inside the fused step

    #: Take the fused compiled step in ``update`` where it applies (False: always the
    #: estimator's ``update`` followed by :meth:`step`, which give the same numbers).
    fused: bool = True

    def _fused_sizes(self) -> tuple[int, ...] | None:
        """The sizes :func:`_kernels.native_update` needs, or None where it does not apply
        (a joint-space task, the assembling estimator, a baseline torque form); kept until
        the estimator or ``fused`` changes."""
        if self._sizes_estimator is not self.estimator or self._sizes_fused is not self.fused:
            mech, est = self.mechanism, self.estimator
            rows = mech._task_rows.get(self.task)
            ok = (self.fused and rows is not None and est.mechanism is mech and est.method != "assemble"
                  and getattr(self, "form", "projected") == "projected")
            self._sizes = (mech._closure_frames, len(mech._frames), mech._closure_maps, mech._maps, mech.r,
                           mech._rows, rows[0], rows[1]) if ok and rows is not None else None
            # The layout of native_update's result: q (estimator), q, qdot, qdot_p, phi, x,
            # x_d, tau_par, tau_a, tau_perp, qdd, 7 scalars, then b and Z_a from ``tail``.
            N = mech.N
            self._slices = []
            i = 0
            for size in (N, N, N, mech.m, mech.r, self.k, self.k, N, mech.n, N, N, 7, 0):
                self._slices.append(slice(i, i + size))
                i += size
            self._sizes_estimator, self._sizes_fused = self.estimator, self.fused
        return self._sizes

    _slices: list[slice]
    _sizes: tuple[int, ...] | None = None
    _sizes_estimator: PassiveJointEstimator | None = None
    _sizes_fused: bool | None = None


class TrackingController(_ProjectedController):
    r"""Projected inverse-dynamics tracking, eq. (18).

    law="paper": eq. (18) as printed (with xdd_d in the bracket, notes.md),

        tau_par = P (C q_dot + g) + P M Lambda^+ (xdd_d - Lambdadot q_dot + K_D e_dot + K_P e);

    law="consistent": the constraint-consistent form of notes.md, exact whenever
    Lambda P has full row rank,

        qdd* = P (Lambda P)^+ (a* - Lambdadot q_dot + Lambda A^+ Adot q_dot) - A^+ Adot q_dot,
        a*   = xdd_d + K_D (xd_dot - x_dot) + K_P (x_d - x),
        tau_par = P (C q_dot + g + M qdd*),

    computed with P (Lambda P)^+ = Z (Lambda Z)^+ (Z the null-space basis of A).

    Args:
        mechanism: the controller's model of the mechanism.
        trajectory: callable t -> (x_d, xd_dot, xdd_d), each of the task's size k.
        Kp, Kd: positive-definite k x k gains (scalars or diagonals accepted) [1/s^2], [1/s].
        law: "paper" or "consistent".
        allocation: "min-norm", "bounded" or "min-max".
        torque_limit: motor limits [N m] for the bounded / min-max allocations.
        form: "projected" (the paper's torque), or a baseline producing the same motion:
            "unprojected" (tree inverse dynamics, passive torque removed by the
            smallest constraint force, experiment.md) or "reduced" (D'Alembert /
            Nakamura reduced coordinates).
        estimator: a PassiveJointEstimator, or its method name, used by ``update``.
        rate: control rate [Hz] (for the estimator's default gain).
        damping: law "consistent" only: a damped inverse of Lambda P near task
            singularities, V diag(s / (s^2 + damping^2)) U^T [same units as the singular
            values of Lambda Z, m/rad]; 0 (default) is the exact law. It trades tracking
            accuracy for bounded torques where sigma_min(Lambda P) (``task_margin``) is small.
    """

    def __init__(self, mechanism: Mechanism, trajectory: Callable, Kp=480.0, Kd=45.0, law: str = "consistent",
                 task: str | None = None, allocation: str = "min-norm", torque_limit=None,
                 form: str = "projected", estimator: PassiveJointEstimator | str | None = None,
                 rate: float = 1000.0, damping: float = 0.0) -> None:
        super().__init__(mechanism, task, allocation, torque_limit, estimator, rate)
        if law not in LAWS:
            raise InputError(f"law must be one of {LAWS}, got {law!r}")
        if form not in FORMS:
            raise InputError(f"form must be one of {FORMS}, got {form!r}")
        self.law = law
        self.form = form
        self._baseline = form != "projected"
        if not (damping >= 0.0 and math.isfinite(damping)):
            raise InputError(f"damping must be a finite non-negative number, got {damping}")
        self.damping = float(damping)
        self.Kp = gain_matrix("Kp", Kp, self.k)
        self.Kd = gain_matrix("Kd", Kd, self.k)
        if not callable(trajectory):
            raise InputError("trajectory must be a callable t -> (x_d, xd_dot, xdd_d)")
        self.trajectory = trajectory
        self._law = 0 if law == "paper" else 1
        self._checked_trajectory = False
        self._targets(0.0)
        if isinstance(trajectory, Sinusoid) and np.size(trajectory.center) == self.k:
            # A library Sinusoid of the task's size returns finite float vectors of size k
            # by construction: its outputs need no checks in the loop, and the fused step
            # can evaluate it itself.
            self._checked_trajectory = True
            self._sine = (trajectory.center, trajectory.amplitude, trajectory.omega, trajectory.phase)

    def _targets(self, t: float):
        if self._checked_trajectory:
            return self.trajectory(t)
        try:
            xd, vd, ad = self.trajectory(t)
        except (TypeError, ValueError) as exc:
            raise InputError(f"trajectory(t) must return (x_d, xd_dot, xdd_d): {exc}") from exc
        k = self.k
        return (fast_vector("trajectory x_d", xd, k), fast_vector("trajectory xd_dot", vd, k),
                fast_vector("trajectory xdd_d", ad, k))

    def acceleration(self, t: float, state: State) -> tuple[np.ndarray, np.ndarray]:
        """The joint acceleration qdd [rad/s^2] the law commands, and x_d (see the class docstring)."""
        out = self._kernel(t, state)
        return out[8], out[7]

    def _baseline_torque(self, state: State | None, qdd) -> np.ndarray:
        assert state is not None  # the baseline forms never take the fused path
        from .baselines import reduced_torque, unprojected_torque

        # The baselines need the full torque M qdd + h of the same motion.
        tau = state.M @ qdd + state.h
        fn = unprojected_torque if self.form == "unprojected" else reduced_torque
        tau_a = fn(state, tau)
        if self.torque_limit is not None:
            tau_a = np.clip(tau_a, -self.torque_limit, self.torque_limit)
        return tau_a


class SetpointController(_ProjectedController):
    r"""Lyapunov set-point regulation, eq. (23), motor form (27):

        tau_par = -P Lambda^T (K_D x_dot + K_P (x - x_d)) + P g(q),   tau_a = P1^+ tau_par

    (the K_D a_dot of (27) is K_D x_dot, notes.md). x must have d components
    (Theorem 2); K_P, K_D are positive-definite d x d gains [N m / m], [N m s / m].
    """

    def __init__(self, mechanism: Mechanism, setpoint, Kp=50.0, Kd=5.0, task: str | None = None,
                 allocation: str = "min-norm", torque_limit=None,
                 estimator: PassiveJointEstimator | str | None = None, rate: float = 1000.0) -> None:
        super().__init__(mechanism, task, allocation, torque_limit, estimator, rate)
        self.setpoint = as_vector("setpoint", np.atleast_1d(setpoint), self.k)
        self._zero_k = np.zeros(self.k)
        self.Kp = gain_matrix("Kp", Kp, self.k)
        self.Kd = gain_matrix("Kd", Kd, self.k)

    _law = 2

    def _targets(self, t: float):
        return self.setpoint, self._zero_k, self._zero_k
