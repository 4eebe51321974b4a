r"""Passive-joint estimation from the active encoders (section IV of the paper).

Three methods:

* ``"dynamic"``, eq. (28): qhat_p_dot = Q(q_a, qhat_p) q_a_dot - A_p^T K_w phi(q_a, qhat_p),
  K_w = W^T K W (r x r; docs/theory.md), integrated with explicit Euler at the control rate.
  Proposition 1: phi' = W phi converges exponentially, at the rate
  lambda_min(K) sigma_min(W A_p)^2.
* ``"integrate"``: pure integration of eq. (3), qhat_p_dot = Q q_a_dot (drifts).
* ``"assemble"``: solve phi(q_a, q_p) = 0 by Gauss-Newton every step (exact, costlier).

Defaults: W picks m independent rows of A_p at the home pose (QR with column pivoting
of A_p^T), and K = k 1_m with k = (1 - exp(-rate dt)) / (sigma_min(W A_p)^2 dt), so
that the Euler-discretised estimator contracts phi' by exp(-rate dt) per step at
home (rate default 200 1/s, a 5 ms time constant), capped for the stability of the
step (k sigma_max(W A_p)^2 dt <= 1).
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg

from .. import _core
from .._kernels.layout import EstimatorParams, EstimatorState
from ..core.validation import as_matrix, as_number, as_vector, choice, gain_matrix
from ..errors import AssemblyModeWarning, InputError
from ..model.diagnostics import require_assumption1
from ..model.mechanism import Mechanism

METHODS = ("dynamic", "integrate", "assemble")
_LOG = logging.getLogger("projctl")


@dataclass
class EstimatorOutput:
    q: np.ndarray  # full configuration estimate [rad]
    qdot: np.ndarray  # full velocity estimate [rad/s]
    phi: np.ndarray  # closure residual at the estimate


class Timing(NamedTuple):
    """The time step of a sample: dt [s] since the last accepted one (0 at the first), whether
    the feedback of (28) applies, and the state to step from (the feedforward restarts at
    the first sample)."""

    dt: float
    correct: bool
    state: EstimatorState


class PassiveJointEstimator:
    """Estimates q_p and q_p_dot from q_a, q_a_dot.

    Args:
        mechanism: the mechanism.
        method: "dynamic" (eq. (28)), "integrate" or "assemble".
        W: m x r weighting matrix (default: a selection of m independent rows).
        K: m x m positive-definite gain (default: see the module docstring).
        rate: the desired convergence rate [1/s] for the default K.
        dt: the control period [s], for the default K's stability cap.
        jump_threshold: the jump monitor's threshold [rad]: when the feedback of (28) has moved the
            estimate by more than this (summed, forgotten over ``jump_time`` [s]), the estimate
            was far off and may have settled on another assembly branch; ``jumped`` turns true
            and the controller's status says ``"estimator-jump"`` until the estimate has
            converged (the monitor below a tenth of the threshold and ||phi(q_hat)|| <= 1e-5)
            or the next reset.
        jump_time: the monitor's forgetting time [s].
        max_gap: the largest time step [s] the estimate is integrated over (default 100 dt).
            After a longer gap between two samples (a paused loop, a clock jump) the estimator
            restarts from its estimate instead of integrating (3) across the gap; ``restarts``
            counts those.

    The clock: every sample's t [s] must be a finite number, not smaller than the last
    accepted one (InputError otherwise, and the estimator is left as it was, ready for the
    next good sample). :attr:`state` holds the estimate, :attr:`t` the last sample's time.
    """

    def __init__(self, mechanism: Mechanism, method: str = "dynamic", W=None, K=None,
                 rate: float = 200.0, dt: float = 1e-3, max_gap: float | None = None,
                 jump_threshold: float = 0.5, jump_time: float = 0.05) -> None:
        if not isinstance(mechanism, Mechanism):
            raise InputError(f"mechanism must be a projctl Mechanism, got {type(mechanism).__name__}")
        rate = as_number("rate", rate, positive=True)
        dt = as_number("dt", dt, positive=True)
        self._owner = None  # the compiled controller holding the state, if one does (see attach)
        self.max_gap = 100.0 * dt if max_gap is None else as_number("max_gap", max_gap, positive=True)
        self._restarts = 0
        choice("estimator method", method, METHODS)
        self.mechanism = mechanism
        self.method = method
        mech = mechanism
        proj = mech.projection(mech.home)
        require_assumption1(mech, proj, "passive-joint estimator")
        m, r = mech.m, mech.r
        if W is None:
            _, _, piv = scipy.linalg.qr(proj.A_p.T, pivoting=True)
            W = np.zeros((m, r))
            W[np.arange(m), np.sort(piv[:m])] = 1.0
        self.W = as_matrix("W", W, m, r)
        WA = self.W @ proj.A_p
        s = np.linalg.svd(WA, compute_uv=False) if m else np.ones(1)
        if m and s[-1] <= proj.tol:
            raise InputError("W A_p must be invertible (W must select m independent constraint rows)")
        if K is None:
            # The Euler step contracts phi' by (1 - k sigma^2 dt): match exp(-rate dt) exactly.
            k = (1.0 - np.exp(-rate * dt)) / (s[-1] ** 2 * dt)
            k = min(k, 1.0 / (s[0] ** 2 * dt))
            K = k * np.eye(m)
        self.K = gain_matrix("K", K, m) if m else np.zeros((0, 0))
        self.K_w = self.W.T @ self.K @ self.W
        self.params = EstimatorParams(self.K_w, method == "dynamic",
                                      as_number("jump_threshold", jump_threshold, positive=True),
                                      as_number("jump_time", jump_time, positive=True))
        self._state = EstimatorState(mech.home.copy(), np.zeros(m), 0.0, False)
        self._t: float | None = None

    # The state and the clock live here, or in the compiled controller that steps this
    # estimator (``attach``): then they are read from it and written to it.
    @property
    def state(self) -> EstimatorState:
        """The :class:`~projctl._kernels.layout.EstimatorState` (q_hat, feedforward, jump monitor)."""
        owner = self._owner
        if owner is not None:
            return EstimatorState(*owner.state)
        return self._state

    @state.setter
    def state(self, value: EstimatorState) -> None:
        self._state = value
        owner = self._owner
        if owner is not None:
            self._push(owner, owner.time if owner.started else None)

    @property
    def t(self) -> float | None:
        """The time of the last accepted sample [s] (None before the first)."""
        owner = self._owner
        if owner is not None:
            return owner.time if owner.started else None
        return self._t

    @property
    def restarts(self) -> int:
        """The restarts after a gap longer than ``max_gap`` since the last reset."""
        owner = self._owner
        return self._restarts + (owner.restarts if owner is not None else 0)

    @property
    def max_gap(self) -> float:
        """The largest time step [s] the estimate is integrated over."""
        return self._max_gap

    @max_gap.setter
    def max_gap(self, value: float) -> None:
        self._max_gap = as_number("max_gap", value, positive=True)
        if self._owner is not None:
            self._owner.max_gap = self._max_gap

    def attach(self, owner) -> None:
        """Hand the state and the clock to a compiled controller (``projctl._core.Controller``),
        which then steps them; a previous owner hands them over first."""
        if self._owner is owner:
            return
        self._detach()
        owner.set_estimator(self.params)
        owner.max_gap = self._max_gap
        self._push(owner, self._t)
        self._restarts -= owner.restarts  # (restarts adds the owner's count)
        self._owner = owner

    def _detach(self) -> None:
        owner = self._owner
        if owner is not None:
            self._state = EstimatorState(*owner.state)
            self._t = owner.time if owner.started else None
            self._restarts += owner.restarts
            self._owner = None

    def _push(self, owner, t: float | None) -> None:
        st = self._state
        owner.set_state(st.qhat, st.feedforward, float(st.monitor), bool(st.jumped), t is not None,
                        0.0 if t is None else t)

    def reset(self, q_a: np.ndarray, qhat_p: np.ndarray) -> None:
        """Start from the encoder reading q_a and an initial passive estimate qhat_p."""
        mech = self.mechanism
        qhat = mech.home.copy()
        qhat[mech.active] = as_vector("q_a", q_a, mech.n)
        qhat[mech.passive] = as_vector("qhat_p", qhat_p, mech.m)
        self._state = EstimatorState(qhat, np.zeros(mech.m), 0.0, False)
        self._t = None
        self._restarts = 0
        if self._owner is not None:
            self._owner.reset(qhat[mech.active], qhat[mech.passive])  # (which zeroes its restarts)

    @property
    def jumped(self) -> bool:
        """Whether the estimate has jumped since the last reset (see ``jump_threshold``)."""
        return self.state.jumped

    @property
    def qhat(self) -> np.ndarray:
        """The full configuration estimate [rad]."""
        return self.state.qhat

    @property
    def qhat_p(self) -> np.ndarray:
        return self.state.qhat[self.mechanism.passive].copy()

    def timing(self, t: float) -> Timing:
        """The :class:`Timing` of a sample at t [s], without accepting it (see :meth:`accept`).

        Raises:
            InputError: t is not a finite number, or smaller than the last accepted sample's.
        """
        if not (isinstance(t, float) and t - t == 0.0):  # the common case: a finite float
            t = as_number("t", t)
        st = self.state
        if self.t is None:
            return self._restart(st)
        dt = t - self.t
        if dt < 0.0:
            raise InputError(f"t must not decrease between updates (got {t} after {self.t}); call reset()")
        if dt > self.max_gap:
            # Integrating (3) over a long gap would move the estimate by whatever the last
            # velocity says: restart from the estimate instead.
            self._restarts += 1
            _LOG.warning("passive-joint estimator: %.3g s between samples (more than max_gap = %.3g s); "
                         "restarting from the current estimate", dt, self.max_gap)
            return self._restart(st)
        return Timing(dt, self.method == "dynamic" and dt > 0.0, st)

    def _restart(self, st: EstimatorState) -> Timing:
        """The first sample's timing: no step, no feedback, the feedforward restarted."""
        return Timing(0.0, False, EstimatorState(st.qhat, np.zeros(self.mechanism.m), st.monitor, st.jumped))

    def accept(self, t: float, state: EstimatorState) -> None:
        """Take the state computed for the sample at t (checked by :meth:`timing`)."""
        self._t = float(t)
        self._state = state
        if self._owner is not None:
            self._push(self._owner, self._t)

    def update(self, t: float, q_a: np.ndarray, qdot_a: np.ndarray) -> EstimatorOutput:
        r"""Advance the estimate to time t [s] with the readings q_a, q_a_dot.

        One explicit Euler step of (28). The estimate at this sample is the last state carried
        over the period by its feedforward Q q_a_dot, with the new reading q_a: the returned q,
        its velocity (Q q_a_dot at q) and phi(q) are all at that point, where a controller
        evaluates its law. The feedback -A_p^T K_w phi(q), evaluated there, moves the state
        (``qhat``) for the next sample. One kinematics pass per step.
        """
        mech = self.mechanism
        dt, correct, state = self.timing(t)
        q = state.qhat.copy()
        q[mech.active] = q_a
        q[mech.passive] += dt * state.feedforward  # the motion's prediction
        predicted = q[mech.passive].copy()
        if self.method == "assemble":
            # Noisy readings of a redundant mechanism (r > m) are slightly inconsistent:
            # take the least-squares q_p; only a gross residual means failure.
            with warnings.catch_warnings():  # (the jump monitor below reports a change of branch)
                warnings.simplefilter("ignore", AssemblyModeWarning)
                q = mech.assemble(q_a, guess=q, max_residual=1e-2).q
        phi, A = mech.constraints(q)
        step, qdot_p = _core.estimator_step(A, phi, self.K_w, dt, qdot_a, mech.active.tolist(), mech.passive.tolist(),
                                            bool(correct), mech.rtol)
        qnext = q.copy()
        qnext[mech.passive] += step
        # What moved the estimate beyond the motion's prediction: the feedback (or the assembly).
        monitor, jumped = _core.jump_monitor(state.monitor, bool(state.jumped), qnext[mech.passive] - predicted, dt,
                                            self.params.jump_threshold, self.params.jump_time,
                                            float(np.linalg.norm(phi)))
        self.accept(t, EstimatorState(qnext, qdot_p, monitor, jumped))
        qdot = np.empty(mech.N)
        qdot[mech.active] = qdot_a
        qdot[mech.passive] = qdot_p
        return EstimatorOutput(q, qdot, phi)
