r"""Baseline torque forms that produce the same motion as the projected law.

Both take the tree torque tau = M qdd + C q_dot + g of a constraint-consistent
acceleration and return motor torques whose tangential part equals P tau:

* :func:`unprojected_torque` (the paper's comparison, docs/reproduction.md): remove the passive entries with the
  smallest constraint force, [tau_a; 0] = tau + A^T lambda, lambda = -pinv(A_p^T) tau_p.
* :func:`reduced_torque` (D'Alembert / Nakamura): choose d independent coordinates
  by column-pivoted QR of A, form W = dq/dq_ind (N x d, identity on the independent
  rows), and take the minimum-norm solution of W_a^T tau_a = W^T tau.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..core.tolerance import pinv, rank
from ..model.state import State


def unprojected_torque(state: State, tau: np.ndarray) -> np.ndarray:
    """Motor torques [N m] of the "unprojected" inverse dynamics (Figs. 7 and 8 of the paper)."""
    mech = state.mechanism
    A = state.A
    A_p = A[:, mech.passive]
    lam = -pinv(A_p.T, mech.rtol) @ tau[mech.passive]
    return (tau + A.T @ lam)[mech.active]


def reduced_basis(A: np.ndarray, rtol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """W (N x d) with A W = 0 and identity rows on d independent coordinates; returns (W, independent)."""
    N = A.shape[1]
    if A.shape[0] == 0:
        return np.eye(N), np.arange(N)
    # The rank by the rule of projctl.core.tolerance; the pivoted QR only orders the coordinates.
    k = rank(np.linalg.svd(A, compute_uv=False), rtol)
    _, _, piv = scipy.linalg.qr(A, pivoting=True)
    dep, ind = piv[:k], np.sort(piv[k:])
    # Independent rows of A span its row space; solve A_dep dq_dep = -A_ind dq_ind on them.
    rows = scipy.linalg.qr(A[:, dep].T, pivoting=True)[2][:k]
    W = np.zeros((N, ind.size))
    W[ind, np.arange(ind.size)] = 1.0
    W[dep] = -np.linalg.solve(A[np.ix_(rows, dep)], A[np.ix_(rows, ind)])
    return W, ind


def reduced_torque(state: State, tau: np.ndarray) -> np.ndarray:
    """Minimum-norm motor torques [N m] of the reduced (D'Alembert) form W_a^T tau_a = W^T tau."""
    mech = state.mechanism
    W, _ = reduced_basis(state.A, mech.rtol)
    return pinv(W[mech.active].T, mech.rtol) @ (W.T @ tau)
