"""Constrained forward dynamics (multipliers, or the projection form for any rank of A) and RK4 stages."""

from __future__ import annotations


import math

import numpy as np

from ._jit import jit as _jit
from .frame_maps import _terms
from .linalg import _cholesky, _cholesky_solve, mm, mv, null_space, pinv_apply


@_jit
def constrained_qdd(M, h, tau, A, Adot, phi, qdot, alpha, beta, rtol):
    r"""q_dd of the constrained dynamics with Baumgarte terms, b = -Adot qdot - 2 alpha A qdot - beta^2 phi.

    Where A has full row rank, by the Lagrange multipliers (two Cholesky factorizations,
    of M and of the r x r matrix A M^-1 A^T):

        q_dd = M^-1 (tau - h + A^T lambda),   (A M^-1 A^T) lambda = b - A M^-1 (tau - h);

    otherwise (redundant or nearly dependent closures) by the projection form of Aghili
    (2005), valid for any rank: M_c qdd = P (tau - h) + M A^+ b, M_c = M + P M - (P M)^T.
    The two agree wherever both apply (tested)."""
    N = qdot.size
    r = A.shape[0]
    LM, ok = _cholesky(M, 1e-14)
    if ok:
        # W = M^-1 [A^T, tau - h], one pair of triangular solves per column
        W = np.empty((N, r + 1))
        for i in range(N):
            for j in range(r):
                W[i, j] = A[j, i]
            W[i, r] = tau[i] - h[i]
        W = _cholesky_solve(LM, W)
        if r == 0:
            return W[:, 0].copy()
        S = np.empty((r, r))
        rhs = np.empty((r, 1))
        for i in range(r):
            for j in range(r):
                acc = 0.0
                for c in range(N):
                    acc += A[i, c] * W[c, j]
                S[i, j] = acc
            acc = -Adot[i] - beta * beta * phi[i]
            for c in range(N):
                acc -= A[i, c] * (2.0 * alpha * qdot[c] + W[c, r])
            rhs[i, 0] = acc
        LS, ok = _cholesky(S, 1e-10)
        if ok:
            lam = _cholesky_solve(LS, rhs)
            qdd = np.empty(N)
            for i in range(N):
                acc = W[i, r]
                for j in range(r):
                    acc += W[i, j] * lam[j, 0]
                qdd[i] = acc
            return qdd
    return constrained_qdd_projected(M, h, tau, A, Adot, phi, qdot, alpha, beta, rtol)


@_jit
def constrained_qdd_projected(M, h, tau, A, Adot, phi, qdot, alpha, beta, rtol):
    r"""Aghili (2005): M_c qdd = P (tau - h) + M A^+ b, M_c = M + P M - (P M)^T,
    b = -Adot qdot - 2 alpha A qdot - beta^2 phi (any rank of A)."""
    N = qdot.size
    Z, rank, tol, Ur, sr, Vtr = null_space(A, N, rtol)
    P = mm(Z, Z.T.copy())
    PM = mm(P, M)
    Mc = M + PM - PM.T
    rhs = mv(P, tau - h)
    if rank > 0:
        b = -Adot - 2.0 * alpha * mv(A, qdot) - beta * beta * phi
        rhs += mv(M, pinv_apply(Ur, sr, Vtr, b))
    for i in range(N):
        if not math.isfinite(rhs[i]):
            # A state gone non-finite (a diverging run): say so with NaN, which the loop
            # reports as divergence, instead of failing inside LAPACK.
            return np.full(N, np.nan)
        for j in range(N):
            if not math.isfinite(Mc[i, j]):
                return np.full(N, np.nan)
    return np.linalg.solve(Mc, rhs)


@_jit
def rk4_stage(q, v, v_stage, a_stage, h):
    """The next RK4 stage point (q + h v_stage, v + h a_stage)."""
    return q + h * v_stage, v + h * a_stage


@_jit
def rk4_final(q, v, v2, v3, v4, a1, a2, a3, a4, h):
    """q + h/6 (v + 2 v2 + 2 v3 + v4), v + h/6 (a1 + 2 a2 + 2 a3 + a4)."""
    return q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4), v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


@_jit
def plant_qdd(ints, S, Rt, pt, H, J, acc, qdot, count, rows, M_upper, nle, tau, alpha, beta, rtol):
    """:func:`_terms` and :func:`constrained_qdd` in one call: the plant's right-hand side."""
    M, phi, A, drift = _terms(ints, S, Rt, pt, H, J, acc, qdot, count, rows, M_upper)
    return constrained_qdd(M, nle, tau, A, drift, phi, qdot, alpha, beta, rtol)


# ``ev`` = (address of projctl_evaluate, handle, M, nle, g, H, J, acc): the C function
# of projctl.native, its model handle and the buffers it writes (M both triangles).
# The function is called through its address (an integer argument), not a ctypes object:
# numba re-types a ctypes object on every call (about 2 us), and a constant address
# could not be cached on disk.
