"""The compiled control step of a controller: estimator step, evaluation and law in one call.

:class:`FusedStep` is the one place where a controller talks to the compiled kernels: it
holds the named tuples the kernel takes (:mod:`projctl._kernels.layout`) and reads the
packed result through its :class:`~projctl._kernels.layout.StepLayout`.
"""

from __future__ import annotations

import numpy as np

from .._kernels import step as _step
from .._kernels.layout import (SC_A1, SC_ACTUATION, SC_DEMAND, SC_ERROR, SC_RANK, SC_TASK, EstimatorState,
                               LawParams, Target, step_layout)
from ..model.mechanism import Mechanism
from .output import LawValues


class FusedStep:
    """The compiled ``update`` of one controller, for a frame task and the native evaluator."""

    def __init__(self, mechanism: Mechanism, task: str, k: int) -> None:
        ev = mechanism.evaluator
        assert ev.handle is not None
        self.mechanism = mechanism
        self.handle = ev.handle
        self.plan = mechanism.plan.kernel
        self.sizes = mechanism.plan.sizes(task)
        self.layout = step_layout(mechanism.N, mechanism.n, mechanism.m, mechanism.r, k)

    def run(self, law: LawParams, Kw: np.ndarray, state: EstimatorState, target: Target, q_a: np.ndarray,
            qdot_a: np.ndarray, dt: float, correct: bool, t: float) -> np.ndarray:
        """The packed result, or an empty array when the readings have the wrong length or are not finite."""
        return _step.native_update(self.handle, self.plan, self.sizes, law, Kw, state, target, q_a, qdot_a, dt,
                                   correct, t, self.layout)

    def decode(self, out: np.ndarray) -> tuple[EstimatorState, LawValues]:
        """The estimator's new state and the law's values, as views on the packed result."""
        L = self.layout
        sc = out[L.scalars : L.b].tolist()
        mech = self.mechanism
        n, N = mech.n, mech.N

        def reduced() -> tuple[np.ndarray, np.ndarray]:
            d = N - int(sc[SC_RANK])
            return out[L.Z_a : L.Z_a + n * d].reshape(n, d), out[L.b : L.b + d]

        values = LawValues(out[L.tau_par : L.tau_a], out[L.tau_a : L.tau_perp], out[L.tau_perp : L.qdd],
                           out[L.qdd : L.scalars], out[L.x : L.x_d], out[L.x_d : L.tau_par], out[L.q : L.qdot],
                           out[L.qdot : L.qdot_p], out[L.phi : L.x], sc[SC_ERROR], sc[SC_DEMAND], sc[SC_A1],
                           sc[SC_ACTUATION], sc[SC_TASK], reduced)
        return EstimatorState(out[L.qhat : L.q], out[L.qdot_p : L.phi]), values
