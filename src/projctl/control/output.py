"""What a control step returns, and what a law computes before allocation."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core import status as _status
from ..core.allocation import Allocation


@dataclass(slots=True)
class ControlOutput:
    """One control step.

    Attributes:
        tau_a: actuator torque [N m] (finite, within the limits when limits are set).
        tau_par: tangential torque P tau (N) [N m].
        tau_perp: [tau_a; 0] - tau_par, the impotent normal component (N), eqs. (8)-(9).
        allocation: the :class:`~projctl.core.allocation.Allocation` (None for the
            baseline torque forms).
        x, x_d: task value and desired value.
        q, qdot: the state the law used (estimated when from ``update``).
        phi: closure residual at that state.
        qdd: the joint acceleration the law commands [rad/s^2] (zero for the set-point law).
        assumption1_margin, actuation_margin, task_margin: singular-value margins
            (sigma_min(A_p), sigma_min(Z_a), sigma_min(Lambda P)).
        near_singular: a margin is below the controller's ``singular_margin``.
        estimator_jump: the passive-joint estimate has jumped since the last reset (see
            :data:`projctl.core.status.ESTIMATOR_JUMP`).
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
    qdd: np.ndarray
    assumption1_margin: float
    actuation_margin: float
    task_margin: float
    near_singular: bool = False
    estimator_jump: bool = False

    @property
    def status(self) -> str:
        """The step's status (:data:`projctl.core.status.STATUSES`): ``"invalid"`` first, then
        ``"estimator-jump"``, ``"near-singular"``, then the allocation's status
        (``"baseline"`` without one)."""
        own = self.allocation.status if self.allocation is not None else _status.BASELINE
        if own == _status.INVALID:
            return own
        if self.estimator_jump:
            return _status.ESTIMATOR_JUMP
        if self.near_singular:
            return _status.NEAR_SINGULAR
        return own


class LawValues(NamedTuple):
    """A law evaluated at one state, before the allocation: the tangential torque and its
    minimum-norm torque (15), with the margins. ``reduced()`` gives (Z_a, b) of the
    reduced allocation problem Z_a^T tau_a = b, needed only when a limit binds."""

    tau_par: np.ndarray
    tau_min_norm: np.ndarray
    tau_perp: np.ndarray
    qdd: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    phi: np.ndarray
    error: float  # ||Z_a^T tau_min_norm - b|| [N m]
    demand: float  # ||P tau_par|| [N m]
    assumption1_margin: float
    actuation_margin: float
    task_margin: float
    reduced: Callable[[], tuple[np.ndarray, np.ndarray]]
    estimator_jump: bool = False
