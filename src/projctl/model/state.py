"""The evaluated state: everything a control step reads, computed once at (q, q_dot)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..core.projection import Projection

if TYPE_CHECKING:  # pragma: no cover
    from .mechanism import Mechanism


class ConsistentState(NamedTuple):
    """A state on the constraint manifold: phi(q) = 0 and A(q) q_dot = 0 ([rad], [rad/s])."""

    q: np.ndarray
    qdot: np.ndarray


@dataclass(frozen=True)
class TaskState:
    """A task evaluated at a state: x, Lambda = dx/dq (k x N), Lambdadot q_dot (k)."""

    x: np.ndarray
    Lambda: np.ndarray
    Lambdadot_qdot: np.ndarray


class State:
    r"""Everything a control step needs, evaluated once at (q, q_dot) (:meth:`Mechanism.evaluate`).

    Attributes (units: [rad], [rad/s], [kg m^2], [N m]):
        q, qdot: the full state of the tree.
        M: N x N inertia matrix; Cqdot: C(q, q_dot) q_dot; g: gravity torque; h = Cqdot + g.
        phi: closure residual (r); A = dphi/dq (r x N); Adot_qdot (r).
        tasks: name -> :class:`TaskState`.
        projection: :class:`~projctl.core.projection.Projection` of A (computed on first
            access, then cached).
    """

    __slots__ = ("mechanism", "q", "qdot", "M", "Cqdot", "g", "phi", "A", "Adot_qdot", "tasks", "__dict__")

    def __init__(self, mechanism: Mechanism, q: np.ndarray, qdot: np.ndarray, M: np.ndarray, Cqdot: np.ndarray,
                 g: np.ndarray, phi: np.ndarray, A: np.ndarray, Adot_qdot: np.ndarray,
                 tasks: dict[str, TaskState]) -> None:
        self.mechanism = mechanism
        self.q = q
        self.qdot = qdot
        self.M = M
        self.Cqdot = Cqdot
        self.g = g
        self.phi = phi
        self.A = A
        self.Adot_qdot = Adot_qdot
        self.tasks = tasks

    @property
    def h(self) -> np.ndarray:
        """C q_dot + g [N m]."""
        return self.Cqdot + self.g

    @cached_property
    def projection(self) -> Projection:
        return Projection(self.A, self.mechanism.active, rtol=self.mechanism.rtol)

    def task(self, name: str | None = None) -> TaskState:
        return self.tasks[self.mechanism.task_name(name)]

    def task_velocity(self, name: str | None = None) -> np.ndarray:
        """x_dot = Lambda q_dot (eq. (17))."""
        return self.task(name).Lambda @ self.qdot
