"""The compiled control step of a controller: estimator step, evaluation and law in one call.

:class:`FusedStep` is the one place where a controller talks to the compiled kernels: it
holds the named tuples the kernel takes (:mod:`projctl._kernels.layout`) and reads the
packed result through its :class:`~projctl._kernels.layout.StepLayout`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np

from .._kernels import step as _step
from .._kernels._jit import contiguous, entry_point
from .._kernels.layout import (SC_A1, SC_ACTUATION, SC_DEMAND, SC_ERROR, SC_JUMPED, SC_MONITOR, SC_RANK, SC_TASK,
                               EstimatorParams, EstimatorState, LawParams, Target, step_layout)
from ..model.mechanism import Mechanism
from .output import LawValues

_new = tuple.__new__


class FusedStep:
    """The compiled ``update`` of one controller, for a frame task and the native evaluator."""

    def __init__(self, mechanism: Mechanism, task: str, k: int) -> None:
        ev = mechanism.evaluator
        assert ev.handle is not None
        self.mechanism = mechanism
        self.handle = ev.handle
        self.plan = mechanism.plan.kernel
        self.sizes = mechanism.plan.sizes(task)
        self.layout = L = step_layout(mechanism.N, mechanism.n, mechanism.m, mechanism.r, k)
        self._update: Callable[..., np.ndarray] | None = None
        # The fields' slices, in LawValues' order, made once.
        self._slices = tuple(slice(a, b) for a, b in (
            (L.tau_par, L.tau_a), (L.tau_a, L.tau_perp), (L.tau_perp, L.qdd), (L.qdd, L.scalars), (L.x, L.x_d),
            (L.x_d, L.tau_par), (L.q, L.qdot), (L.qdot, L.qdot_p), (L.phi, L.x)))
        self._state_slices = (slice(L.qhat, L.q), slice(L.qdot_p, L.phi))
        self._scalars = slice(L.scalars, L.b)

    def prepare(self, law: LawParams, est: EstimatorParams, state: EstimatorState, target: Target) -> None:
        """Compile (or load from the cache) the compiled step for these argument types now, so
        that the first :meth:`run` does not pay for it."""
        if self._update is None:
            n = self.mechanism.n
            reading = np.zeros(n)
            self._update = entry_point(_step.native_update, self.handle, self.plan, self.sizes, law, est, state,
                                       target, reading, reading, 0.0, False, 0.0, self.layout)

    def run(self, law: LawParams, est: EstimatorParams, state: EstimatorState, target: Target, q_a: np.ndarray,
            qdot_a: np.ndarray, dt: float, correct: bool, t: float) -> np.ndarray:
        """The packed result, or an empty array when the readings have the wrong length or are
        not finite. ``q_a``, ``qdot_a``: float64 vectors (made contiguous here)."""
        if self._update is None:
            self.prepare(law, est, state, target)
        assert self._update is not None
        # (the compiled entry converts Python or numpy scalars to its float64 and boolean)
        return self._update(self.handle, self.plan, self.sizes, law, est, state, target, contiguous(q_a),
                            contiguous(qdot_a), dt, correct, t, self.layout)

    def decode(self, out: np.ndarray) -> tuple[EstimatorState, LawValues]:
        """The estimator's new state and the law's values, as views on the packed result."""
        sc = out[self._scalars].tolist()
        s_par, s_min, s_perp, s_qdd, s_x, s_xd, s_q, s_qdot, s_phi = self._slices
        # (tuple.__new__: the named tuples without their Python-level constructors, 0.3 us a step)
        values = _new(LawValues, (out[s_par], out[s_min], out[s_perp], out[s_qdd], out[s_x], out[s_xd], out[s_q],
                                  out[s_qdot], out[s_phi], sc[SC_ERROR], sc[SC_DEMAND], sc[SC_A1], sc[SC_ACTUATION],
                                  sc[SC_TASK], partial(self._reduced, out, int(sc[SC_RANK])), sc[SC_JUMPED] > 0.5))
        s_qhat, s_ff = self._state_slices
        return _new(EstimatorState, (out[s_qhat], out[s_ff], sc[SC_MONITOR], sc[SC_JUMPED] > 0.5)), values

    def _reduced(self, out: np.ndarray, rank: int) -> tuple[np.ndarray, np.ndarray]:
        """(Z_a, b) of the reduced allocation problem, from a packed result."""
        L, n = self.layout, self.mechanism.n
        d = self.mechanism.N - rank
        return out[L.Z_a : L.Z_a + n * d].reshape(n, d), out[L.b : L.b + d]
