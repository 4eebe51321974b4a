r"""Evaluators: the one Pinocchio pass of a step and the frame maps read from it.

An evaluator computes, for the frames of an :class:`~.plan.EvaluationPlan`, what the
control step, the estimator and the plant need, through one of two backends that make the
same Pinocchio calls (``computeAllTerms``, ``updateFramePlacements``, LOCAL frame
Jacobians and accelerations) and give the same numbers (tested):

* :class:`NativeEvaluator`: Pinocchio's C++ API (:mod:`.native`), called from the compiled
  kernels; its :attr:`~NativeEvaluator.handle` lets a whole step or RK4 period run in one
  compiled call;
* :class:`BindingsEvaluator`: Pinocchio's Python bindings (the fallback without a C++
  compiler, or with ``PROJCTL_NATIVE=0``).

Both are made by :func:`make_evaluator` on a mechanism's first evaluation, never at its
construction.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np
import pinocchio as pin


from .._kernels import dynamics as _dynamics
from .._kernels import evaluator as _native_calls
from .._kernels import frame_maps as _frame_maps
from .._kernels._jit import contiguous as _c
from .._kernels._jit import entry_point
from .._kernels.layout import EvaluatorHandle
from . import native
from .plan import EvaluationPlan

_LOCAL = pin.ReferenceFrame.LOCAL

MODE_PLACEMENTS, MODE_JACOBIANS, MODE_ALL = 0, 1, 2


class Terms(NamedTuple):
    """One evaluation: M (N x N, symmetric), C q_dot, g [N m], and the stacked frame-map
    values, Jacobians and drifts (rows: the closures, then the frame tasks)."""

    M: np.ndarray
    Cqdot: np.ndarray
    g: np.ndarray
    values: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray


class Evaluator(Protocol):
    """What a mechanism needs from a backend."""

    backend: str

    @property
    def handle(self) -> EvaluatorHandle | None:
        """The compiled evaluator, for the fused paths (None: the bindings)."""

    def terms(self, q: np.ndarray, qdot: np.ndarray, tasks: bool) -> Terms: ...

    def maps(self, q: np.ndarray, jacobians: bool, tasks: bool) -> tuple[np.ndarray, np.ndarray]: ...

    def qdd(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray, alpha: float, beta: float) -> np.ndarray: ...


class _Counts:
    def __init__(self, plan: EvaluationPlan) -> None:
        self.plan = plan
        self.kernel = plan.kernel

    def counts(self, tasks: bool) -> tuple[int, int, int]:
        """(frames, maps, rows) of all maps or of the closures only."""
        p = self.plan
        return (len(p.frame_ids), p.maps, p.rows) if tasks else (p.closure_frames, p.closure_maps, p.r)


class BindingsEvaluator(_Counts):
    """The evaluation through Pinocchio's Python bindings, the frame maps in the compiled kernels."""

    backend = "python"
    handle = None

    def __init__(self, model: pin.Model, plan: EvaluationPlan, rtol: float) -> None:
        super().__init__(plan)
        self.model = model
        self.data = model.createData()
        self.rtol = rtol
        F, N = max(len(plan.frame_ids), 1), model.nv
        self.H = np.zeros((F, 4, 4))
        self.J = np.zeros((F, 6, N))
        self.acc = np.zeros((F, 6))
        self.zero = np.zeros(N)

    def _gather(self, count: int, jacobians: bool, accelerations: bool) -> None:
        """Copy the placements (and Jacobians, accelerations) of the first ``count`` frames."""
        model, data = self.model, self.data
        H, J, acc, oMf = self.H, self.J, self.acc, data.oMf
        for i in range(count):
            f = self.plan.frame_ids[i]
            H[i] = oMf[f].homogeneous
            if jacobians:
                J[i] = pin.getFrameJacobian(model, data, f, _LOCAL)
            if accelerations:
                acc[i] = pin.getFrameAcceleration(model, data, f, _LOCAL).vector

    def _all_terms(self, q: np.ndarray, qdot: np.ndarray, frames: int) -> None:
        pin.computeAllTerms(self.model, self.data, q, qdot)
        pin.updateFramePlacements(self.model, self.data)
        self._gather(frames, True, True)

    def terms(self, q: np.ndarray, qdot: np.ndarray, tasks: bool) -> Terms:
        frames, maps, rows = self.counts(tasks)
        self._all_terms(q, qdot, frames)
        ints, S, Rt, pt = self.kernel
        d = self.data
        return Terms(*_frame_maps.evaluate_terms(ints, S, Rt, pt, self.H, self.J, self.acc, qdot, maps, rows, d.M,
                                                 d.nle, d.g))

    def maps(self, q: np.ndarray, jacobians: bool, tasks: bool) -> tuple[np.ndarray, np.ndarray]:
        frames, maps, rows = self.counts(tasks)
        if jacobians:
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
        else:
            pin.framesForwardKinematics(self.model, self.data, q)
        self._gather(frames, jacobians, False)
        val = np.zeros(rows)
        jac = np.zeros((rows, q.size))
        ints, S, Rt, pt = self.kernel
        _frame_maps.frame_maps(ints[:maps], S, Rt, pt, self.H, self.J, self.acc, self.zero, val, jac, val,
                               MODE_JACOBIANS if jacobians else MODE_PLACEMENTS)
        return val, jac

    def qdd(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray, alpha: float, beta: float) -> np.ndarray:
        frames, maps, rows = self.counts(False)
        self._all_terms(q, qdot, frames)
        ints, S, Rt, pt = self.kernel
        return _dynamics.plant_qdd(ints, S, Rt, pt, self.H, self.J, self.acc, qdot, maps, rows, self.data.M,
                                   self.data.nle, tau, alpha, beta, self.rtol)


class NativeEvaluator(_Counts):
    """The evaluation by the compiled Pinocchio evaluator (a copy of the model, taken here)."""

    backend = "native"

    def __init__(self, model: pin.Model, plan: EvaluationPlan, rtol: float) -> None:
        super().__init__(plan)
        self.rtol = rtol
        self.native = native.Evaluator(model, list(plan.frame_ids))
        F, N = max(len(plan.frame_ids), 1), model.nv
        self.handle: EvaluatorHandle = EvaluatorHandle(self.native.address, self.native.handle, np.zeros((N, N)),
                                                       np.zeros(N), np.zeros(N), np.zeros((F, 4, 4)),
                                                       np.zeros((F, 6, N)), np.zeros((F, 6)))
        self._entries: dict[str, object] = {}

    def _call(self, kernel, *args):
        """``kernel(*args)`` through its compiled entry (see :func:`projctl._kernels._jit.entry_point`)."""
        entry = self._entries.get(kernel.__name__)
        if entry is None:
            entry = self._entries[kernel.__name__] = entry_point(kernel, *args)
        return entry(*args)

    def terms(self, q: np.ndarray, qdot: np.ndarray, tasks: bool) -> Terms:
        frames, maps, rows = self.counts(tasks)
        return Terms(*self._call(_native_calls.native_terms, self.handle, self.kernel, _c(q), _c(qdot), frames, maps,
                                 rows))

    def maps(self, q: np.ndarray, jacobians: bool, tasks: bool) -> tuple[np.ndarray, np.ndarray]:
        frames, maps, rows = self.counts(tasks)
        return self._call(_native_calls.native_maps, self.handle, self.kernel, _c(q), frames, maps, rows,
                          MODE_JACOBIANS if jacobians else MODE_PLACEMENTS)

    def values(self, q: np.ndarray) -> np.ndarray:
        """The values of every frame map at q (placements only)."""
        frames, maps, rows = self.counts(True)
        return self._call(_native_calls.native_values, self.handle, self.kernel, _c(q), frames, maps, rows)

    def qdd(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray, alpha: float, beta: float) -> np.ndarray:
        frames, maps, rows = self.counts(False)
        return self._call(_native_calls.native_qdd, self.handle, self.kernel, _c(q), _c(qdot), frames, maps, rows,
                          _c(tau), float(alpha), float(beta), self.rtol)


def make_evaluator(model: pin.Model, plan: EvaluationPlan, rtol: float, native_wanted: bool) -> Evaluator:
    """The compiled evaluator where it is wanted and available (built on first use, warns
    once if it cannot be), else the bindings."""
    if native_wanted and native.available():
        return NativeEvaluator(model, plan, rtol)
    return BindingsEvaluator(model, plan, rtol)
