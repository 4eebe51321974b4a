r"""A straightforward reference implementation of one control step, as a reader of the paper
would write it: a pseudo-inverse per formula, no shared factorization.

It is the yardstick of the benchmarks and of the tests of the optimised path: both must
return the same torques. Not for use in a control loop.

    P = 1 - pinv(A) A                                          (5)
    P1 = P[:, active]                                          (12)
    qdd* = P pinv(Lambda P) (a* - Lambdadot qdot + Lambda pinv(A) Adot qdot) - pinv(A) Adot qdot
    tau_par = P (h + M qdd*)                                   (consistent law, notes.md)
    tau_par = P h + P M pinv(Lambda) (xdd_d - Lambdadot qdot + K_D e_dot + K_P e)   (18)
    tau_a = pinv(P1) tau_par                                   (15)
    qhat_p_dot = -pinv(A_p) A_a qdot_a - A_p^T K_w phi          (3), (28)
"""

from __future__ import annotations

import numpy as np

from .mechanism import State

RCOND = 1e-9


def tracking_torque(state: State, task: str | None, x_d, xd_dot, xdd_d, Kp, Kd, law: str = "consistent") -> np.ndarray:
    """tau_a [N m] of the tracking law with the minimum-norm allocation, a pinv per formula."""
    mech = state.mechanism
    A, M, h, qdot = state.A, state.M, state.h, state.qdot
    N = qdot.size
    P = np.eye(N) - np.linalg.pinv(A, rcond=RCOND) @ A
    P1 = P[:, mech.active]
    ts = state.task(task)
    L = ts.Lambda
    e = x_d - ts.x
    edot = xd_dot - L @ qdot
    if law == "paper":
        tau_par = P @ h + P @ M @ np.linalg.pinv(L, rcond=RCOND) @ (xdd_d - ts.Lambdadot_qdot + Kd @ edot + Kp @ e)
    else:
        a_star = xdd_d + Kd @ edot + Kp @ e
        drift = np.linalg.pinv(A, rcond=RCOND) @ state.Adot_qdot
        qdd = P @ np.linalg.pinv(L @ P, rcond=RCOND) @ (a_star - ts.Lambdadot_qdot + L @ drift) - drift
        tau_par = P @ (h + M @ qdd)
    return np.linalg.pinv(P1, rcond=RCOND) @ tau_par


def passive_velocity(state: State, qdot_a: np.ndarray) -> np.ndarray:
    """q_p_dot = -pinv(A_p) A_a q_a_dot, eq. (3)."""
    mech = state.mechanism
    A = state.A
    return -np.linalg.pinv(A[:, mech.passive], rcond=RCOND) @ A[:, mech.active] @ qdot_a
