"""The compiled control step of a controller: estimator step, evaluation and law in one call.

:class:`FusedStep` is the one place where a controller talks to the compiled core
(``projctl._core.Controller``): it hands it the law, the estimator and the target as they
change (the named tuples of :mod:`projctl._kernels.layout`) and reads the packed result of a
step through its :class:`~projctl._kernels.layout.StepLayout`.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from .. import _core
from .._kernels.layout import (SC_A1, SC_ACTUATION, SC_DEMAND, SC_ERROR, SC_JUMPED, SC_MONITOR, SC_RANK, SC_TASK,
                               TARGET_EXPLICIT, EstimatorParams, EstimatorState, LawParams, Target, step_layout)
from ..model.mechanism import Mechanism
from .output import LawValues

_new = tuple.__new__
_empty = np.empty
_NOTHING = np.empty(0)


class FusedStep:
    """The compiled ``update`` of one controller (its task's rows in the plan)."""

    def __init__(self, mechanism: Mechanism, task: str, k: int) -> None:
        self.mechanism = mechanism
        slot = mechanism.plan.tasks[task]
        self.core = _core.Controller(mechanism.evaluator.core, slot.start, slot.stop)
        """The compiled controller (``projctl._core.Controller``), shared with the compiled loop."""
        self.layout = L = step_layout(mechanism.N, mechanism.n, mechanism.m, mechanism.r, k)
        self._law: LawParams | None = None
        self._est: EstimatorParams | None = None
        self._target: Target | None = None
        self._margin: float | None = None
        self._state: EstimatorState | None = None  # the state the core holds (its last step's)
        # The fields' slices, in LawValues' order, made once.
        self._slices = tuple(slice(a, b) for a, b in (
            (L.tau_par, L.tau_a), (L.tau_a, L.tau_perp), (L.tau_perp, L.qdd), (L.qdd, L.scalars), (L.x, L.x_d),
            (L.x_d, L.tau_par), (L.q, L.qdot), (L.qdot, L.qdot_p), (L.phi, L.x)))
        self._state_slices = (slice(L.qhat, L.q), slice(L.qdot_p, L.phi))
        self._scalars = slice(L.scalars, L.b)

    def prepare(self, law: LawParams, est: EstimatorParams, target: Target, singular_margin: float = 0.0) -> None:
        """Hand the core what changed since the last step (compared by identity: the
        controller makes new tuples when its settings change)."""
        if law is not self._law:
            self.core.set_law(law.law, law.Kp, law.Kd, law.damping, law.rtol, law.active.tolist(), law.passive.tolist())
            self._law = law
        if est is not self._est:
            self.core.set_estimator(est.Kw, est.dynamic, est.jump_threshold, est.jump_time)
            self._est = est
        if target is not self._target:
            self.core.set_target(target.kind, target.p0, target.p1, target.p2, target.p3, target.table, target.t0,
                                 target.h)
            self._target = target
        if singular_margin != self._margin:
            self.core.set_singular_margin(singular_margin)
            self._margin = singular_margin

    def run(self, law: LawParams, est: EstimatorParams, state: EstimatorState, target: Target, q_a: np.ndarray,
            qdot_a: np.ndarray, dt: float, correct: bool, t: float) -> np.ndarray:
        """The packed result, or an empty array when the readings have the wrong length or are
        not finite."""
        out = _empty(self.layout.end)
        if state is not self._state:  # a reset, a restart or another run's state: hand it over
            self.core.set_state(state.qhat, state.feedforward, state.monitor, bool(state.jumped))
            self._state = state
        if target.kind == TARGET_EXPLICIT:
            if law is not self._law or est is not self._est:
                self.prepare(law, est, target, self._margin or 0.0)
            self._target = None  # the core now holds this instant's values
            ok = self.core.update(q_a, qdot_a, dt, bool(correct), t, out, target.p0, target.p1, target.p2)
        else:
            if law is not self._law or est is not self._est or target is not self._target:
                self.prepare(law, est, target, self._margin or 0.0)
            ok = self.core.update(q_a, qdot_a, dt, bool(correct), t, out)
        if not ok:
            return _NOTHING
        self._state = None  # the core's state moved on: it is the one decode returns
        return out

    def decode(self, out: np.ndarray) -> tuple[EstimatorState, LawValues]:
        """The estimator's new state and the law's values, as views on the packed result."""
        sc = out[self._scalars].tolist()
        s_par, s_min, s_perp, s_qdd, s_x, s_xd, s_q, s_qdot, s_phi = self._slices
        # (tuple.__new__: the named tuples without their Python-level constructors, 0.3 us a step)
        values = _new(LawValues, (out[s_par], out[s_min], out[s_perp], out[s_qdd], out[s_x], out[s_xd], out[s_q],
                                  out[s_qdot], out[s_phi], sc[SC_ERROR], sc[SC_DEMAND], sc[SC_A1], sc[SC_ACTUATION],
                                  sc[SC_TASK], partial(self._reduced, out, int(sc[SC_RANK])), sc[SC_JUMPED] > 0.5))
        s_qhat, s_ff = self._state_slices
        state = self._state = _new(EstimatorState, (out[s_qhat], out[s_ff], sc[SC_MONITOR], sc[SC_JUMPED] > 0.5))
        return state, values

    def command(self, out: np.ndarray) -> np.ndarray:
        """The motor torque sent [N m] (after the allocation and the drives' compensation)."""
        L = self.layout
        return out[L.command : L.command_perp]

    def command_perp(self, out: np.ndarray) -> np.ndarray:
        """[tau_a; 0] - tau_par of the torque sent [N m]."""
        L = self.layout
        return out[L.command_perp : L.command_scalars]

    def command_scalars(self, out: np.ndarray) -> list[float]:
        """The command's scalars (:data:`projctl._kernels.layout.COMMAND_SCALARS`)."""
        return out[self.layout.command_scalars :].tolist()

    def _reduced(self, out: np.ndarray, rank: int) -> tuple[np.ndarray, np.ndarray]:
        """(Z_a, b) of the reduced allocation problem, from a packed result."""
        L, n = self.layout, self.mechanism.n
        d = self.mechanism.N - rank
        return out[L.Z_a : L.Z_a + n * d].reshape(n, d), out[L.b : L.b + d]
