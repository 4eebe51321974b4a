r"""The one tolerance rule of projctl: rank decisions, "exact" allocations, margins.

Rank rule
---------
A singular value ``s`` of a matrix ``B`` counts as nonzero when

    s > rtol * max(1, s_max(B)),

with ``s_max(B)`` the largest singular value of that same matrix and ``rtol = 1e-9`` by
default (:data:`DEFAULT_RTOL`; a mechanism's ``rtol`` overrides it). The ``max(1, .)``
keeps the threshold absolute for matrices whose entries are all small: a constraint
Jacobian whose entries are lever arms of a few millimetres is not rank deficient for
that. The rule decides the rank of A (and so d), the rank of A_p (Assumption 1), of Z_a
(Proposition 2), of Lambda Z (the task), and every pseudo-inverse of the library, on
every path (the compiled kernels compile these same functions).

Margins
-------
Every margin is a singular value, computed from an SVD of the matrix itself, never as the
square root of an eigenvalue of its Gram matrix (that squares the condition number: a
true sigma of 1e-10 reads about 1e-9 through the Gram route).

Exact allocation
----------------
An allocation is "exact" when its tangential error is at most
``EXACT_RTOL * max(1, demand)`` [N m], with demand = ||P tau_par|| finite; the allocation status
``"ok"`` / ``"limited"`` versus ``"unreachable"`` / ``"clipped"`` is decided by it.
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_RTOL = 1e-9
"""The default relative rank tolerance."""

EXACT_RTOL = 1e-9
"""The relative tangential error below which an allocation is exact."""
SINGULAR_MARGIN = 1e-2
"""The margin (Assumption 1, actuation, task: smallest singular values, in the units of their
rows, m or rad) below which a state counts as near singular, by default: the controllers'
``singular_margin`` and the verdicts of ``projctl check``. A controller applies it also to the
product of the actuation and task margins, the task margin the motors see (sigma_min(Z_a) <= 1
is dimensionless). On their default paths the built-ins' margins stay above 0.04 and that
product above 0.018; a mechanism much smaller or larger than a metre should set its own."""


def threshold(s_max: float, rtol: float = DEFAULT_RTOL) -> float:
    """The absolute threshold rtol * max(1, s_max) below which a singular value counts as zero."""
    return rtol * max(1.0, s_max)


def rank(s: np.ndarray, rtol: float = DEFAULT_RTOL) -> int:
    """The numerical rank from singular values ``s`` in decreasing order (see the module docstring)."""
    if s.size == 0:
        return 0
    return int(np.count_nonzero(s > threshold(float(s[0]), rtol)))


def is_exact(error: float, demand: float) -> bool:
    """Whether a tangential error [N m] counts as zero next to the demand ||P tau_par|| [N m]
    (never for a non-finite error or demand)."""
    return error <= EXACT_RTOL * max(1.0, demand) and demand < math.inf


def pinv(B: np.ndarray, rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """The pseudo-inverse of B with the rank rule (numpy's ``pinv`` takes a different one)."""
    B = np.asarray(B, dtype=float)
    if B.size == 0:
        return np.zeros((B.shape[1], B.shape[0]))
    u, s, vt = np.linalg.svd(B, full_matrices=False)
    k = rank(s, rtol)
    return (vt[:k].T / s[:k]) @ u[:, :k].T


def lstsq(B: np.ndarray, y: np.ndarray, rtol: float = DEFAULT_RTOL) -> np.ndarray:
    """The minimum-norm least-squares solution of B x = y, with the rank rule."""
    return pinv(B, rtol) @ np.asarray(y, dtype=float)


def smallest_singular_value(B: np.ndarray, columns: int) -> float:
    """The ``columns``-th singular value of B (its smallest when B is tall): 0 when B has
    fewer rows than ``columns``, inf when ``columns`` is 0."""
    if columns == 0:
        return float("inf")
    if B.shape[0] < columns:
        return 0.0
    return float(np.linalg.svd(B, compute_uv=False)[columns - 1])
