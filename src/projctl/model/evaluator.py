r"""The evaluator: the one Pinocchio pass of a step and the frame maps read from it.

An :class:`Evaluator` holds, in the compiled core (``projctl._core``, C++ against Pinocchio's
C++ API), a copy of the Pinocchio model, its Data and the frames of an
:class:`~.plan.EvaluationPlan`. One pass makes the calls a step needs (``computeAllTerms``,
the placements of the frames read, their LOCAL Jacobians and accelerations); the frame maps,
their Jacobians and drifts are computed from it in the same call. Its :attr:`~Evaluator.core`
is what the compiled controller, plant and loop share.

It is made by a mechanism on its first evaluation, never at its construction. It holds one
Pinocchio Data, which every evaluation overwrites: use one mechanism per thread (a pickled copy
makes its own evaluator), as the compiled loop releases the interpreter while it runs.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .. import _core
from .plan import EvaluationPlan


class Terms(NamedTuple):
    """One evaluation: M (N x N, symmetric), C q_dot, g [N m], and the stacked frame-map
    values, Jacobians and drifts (rows: the closures, then the tasks)."""

    M: np.ndarray
    Cqdot: np.ndarray
    g: np.ndarray
    values: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray


class Evaluator:
    """The compiled evaluation of one mechanism (a copy of its model, taken here)."""

    def __init__(self, model: pin.Model, plan: EvaluationPlan, rtol: float) -> None:
        ints, S, Rt, pt = plan.kernel
        K = plan.maps
        counts = list(plan.sizes())[:6]  # the task-free counts, in the order of projctl::PlanSizes
        self.rtol = rtol
        self.core = _core.Evaluator(model.saveToString(), list(plan.frame_ids), ints, S.reshape(K, 9),
                                    Rt.reshape(K, 9), pt, counts)
        """The compiled evaluator (``projctl._core.Evaluator``) the compiled paths share."""

    def terms(self, q: np.ndarray, qdot: np.ndarray, tasks: bool) -> Terms:
        """M, C q_dot, g and the frame maps (all, or the closures only) at (q, q_dot)."""
        return Terms(*self.core.terms(q, qdot, tasks))

    def maps(self, q: np.ndarray, jacobians: bool, tasks: bool) -> tuple[np.ndarray, np.ndarray]:
        """Values and (with ``jacobians``) Jacobians of all maps, or of the closures, at q."""
        return self.core.maps(q, jacobians, tasks)

    def values(self, q: np.ndarray) -> np.ndarray:
        """The values of every frame map at q (placements only)."""
        return self.core.values(q)

    def qdd(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray, alpha: float, beta: float) -> np.ndarray:
        """q_dd of the constrained dynamics under tau [N m] (see :mod:`projctl.simulation.dynamics`)."""
        return self.core.qdd(q, qdot, tau, float(alpha), float(beta), self.rtol)
