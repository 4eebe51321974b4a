r"""Constrained forward dynamics in the projection form of Aghili (IEEE T-RO 21(5), 2005).

With b = -Adot q_dot - 2 alpha A q_dot - beta^2 phi (Baumgarte drift stabilisation),

    M_c q_dd = P (tau - h) + M A^+ b,    M_c = M + P M - (P M)^T,

which holds for any rank of A (M_c is invertible: its symmetric part is M > 0).
It equals the Lagrange-multiplier (KKT) solution of M q_dd + h = tau + A^T lambda,
A q_dd = b (checked against Pinocchio's ``forwardDynamics`` in the tests).
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..model.state import State


def constrained_acceleration(state: State, tau: np.ndarray, alpha: float = 0.0, beta: float = 0.0) -> np.ndarray:
    """q_dd [rad/s^2] of the constrained tree under the generalized force ``tau`` (length N) [N m].

    Args:
        state: the evaluated state (q, q_dot).
        tau: generalized force on the tree coordinates (zeros on the passive joints).
        alpha, beta: Baumgarte gains [1/s]; 0 for the exact acceleration.
    """
    tau = np.asarray(tau, dtype=float)
    return _core.constrained_qdd(state.M, state.h, tau, state.A, state.Adot_qdot, state.phi, state.qdot,
                                 float(alpha), float(beta), state.mechanism.rtol)
