"""Small dense linear algebra for the kernels: products, a one-sided Jacobi SVD, null spaces,
pseudo-inverses, Cholesky; the rank rule compiled from :mod:`projctl.core.tolerance`."""

from __future__ import annotations

import math

import numpy as np

from ..core import tolerance as _tolerance
from ._jit import jit as _jit

threshold = _jit(_tolerance.threshold)
is_exact = _jit(_tolerance.is_exact)


@_jit
def mm(A, B):
    """A @ B with loops: for the small matrices here a BLAS call costs more than the product."""
    m, k = A.shape
    n = B.shape[1]
    out = np.zeros((m, n))
    for i in range(m):
        for p in range(k):
            a = A[i, p]
            if a != 0.0:
                for j in range(n):
                    out[i, j] += a * B[p, j]
    return out


@_jit
def mv(A, x):
    m, k = A.shape
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for p in range(k):
            acc += A[i, p] * x[p]
        out[i] = acc
    return out


@_jit
def _dot(x, y):
    acc = 0.0
    for i in range(x.size):
        acc += x[i] * y[i]
    return acc


@_jit
def mtv(A, x):
    """A^T @ x."""
    m, k = A.shape
    out = np.zeros(k)
    for i in range(m):
        xi = x[i]
        for p in range(k):
            out[p] += A[i, p] * xi
    return out


JACOBI_MAX_COLS = 10  # above this, LAPACK's SVD is faster than the Jacobi sweeps (measured: 11 x 11 even, 15 x 15 1.5x)


@_jit
def _order_descending(x):
    """Indices sorting x in decreasing order (insertion sort: np.argsort costs 0.3 us here)."""
    n = x.size
    idx = np.empty(n, dtype=np.int64)
    for i in range(n):
        idx[i] = i
    for i in range(1, n):
        j = i
        while j > 0 and x[idx[j - 1]] < x[idx[j]]:
            idx[j - 1], idx[j] = idx[j], idx[j - 1]
            j -= 1
    return idx


@_jit
def _complement(U, k):
    """An orthonormal basis (N x (N - k)) of the complement of the first k columns of U
    (orthonormal), from the Householder QR of U[:, :k]: the last N - k columns of Q."""
    N = U.shape[0]
    Q = np.eye(N)
    R = U[:, :k].copy()  # (ascontiguousarray would not copy a full slice)
    for j in range(k):
        # Householder vector v of column j below the diagonal: H = I - 2 v v^T / (v^T v)
        norm = 0.0
        for i in range(j, N):
            norm += R[i, j] * R[i, j]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue
        v = np.zeros(N)
        alpha = -norm if R[j, j] >= 0.0 else norm
        for i in range(j, N):
            v[i] = R[i, j]
        v[j] -= alpha
        vv = 0.0
        for i in range(j, N):
            vv += v[i] * v[i]
        if vv == 0.0:
            continue
        for c in range(j, k):  # R <- H R
            t = 0.0
            for i in range(j, N):
                t += v[i] * R[i, c]
            t *= 2.0 / vv
            for i in range(j, N):
                R[i, c] -= t * v[i]
        for row in range(N):  # Q <- Q H
            t = 0.0
            for i in range(j, N):
                t += Q[row, i] * v[i]
            t *= 2.0 / vv
            for i in range(j, N):
                Q[row, i] -= t * v[i]
    return np.ascontiguousarray(Q[:, k:])


@_jit
def jacobi_svd(B):
    r"""One-sided (Hestenes) Jacobi SVD of a small m x n matrix: B V = U diag(s).

    Returns s (n values, decreasing), U (m x n; zero columns for zero values) and V
    (n x n, orthogonal): the columns of V after the first rank(B) span null(B).
    For the 2 x 4 to 12 x 12 matrices of a control step it costs well under a
    microsecond, where LAPACK's call overhead alone is 2 us; it also has high relative
    accuracy, which makes the rank decision on tiny singular values reliable.
    """
    m, n = B.shape
    if n == 1:  # one column: s = ||b||, U = b / s, V = [1]
        nrm = 0.0
        for i in range(m):
            nrm += B[i, 0] * B[i, 0]
        nrm = math.sqrt(nrm)
        U1 = np.zeros((m, 1))
        if nrm > 0.0:
            for i in range(m):
                U1[i, 0] = B[i, 0] / nrm
        return np.array([nrm]), U1, np.ones((1, 1))
    W = B.copy()
    V = np.eye(n)
    fro2 = 0.0
    for i in range(m):
        for j in range(n):
            fro2 += W[i, j] * W[i, j]
    tiny = 1e-32 * fro2  # columns below 1e-16 ||B|| are numerically zero: leave them
    for _sweep in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(m):
                    alpha += W[i, p] * W[i, p]
                    beta += W[i, q] * W[i, q]
                    gamma += W[i, p] * W[i, q]
                if alpha <= tiny or beta <= tiny or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(m):
                    wp = W[i, p]
                    wq = W[i, q]
                    W[i, p] = c * wp - s * wq
                    W[i, q] = s * wp + c * wq
                for i in range(n):
                    vp = V[i, p]
                    vq = V[i, q]
                    V[i, p] = c * vp - s * vq
                    V[i, q] = s * vp + c * vq
        if not rotated:
            break
    sv = np.empty(n)
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += W[i, j] * W[i, j]
        sv[j] = math.sqrt(acc)
    order = _order_descending(sv)
    s_out = sv[order]
    U = np.zeros((m, n))
    V_out = np.empty((n, n))
    for jj in range(n):
        j = order[jj]
        for i in range(n):
            V_out[i, jj] = V[i, j]
        if sv[j] > 0.0:
            for i in range(m):
                U[i, jj] = W[i, j] / sv[j]
    return s_out, U, V_out


@_jit
def null_space(A, N, rtol):
    """(Z, rank, tol, U_r, s_r, Vt_r) from one SVD of A (r x N): Z spans null(A)."""
    r = A.shape[0]
    if r == 0:
        return np.eye(N), 0, rtol, np.zeros((0, 0)), np.zeros(0), np.zeros((0, N))
    if r < N and r <= JACOBI_MAX_COLS:
        # Wide A: the Jacobi sweeps on the r columns of A^T = V S U^T are cheaper than on
        # the N columns of A; the null space is the complement of the row space V_r.
        s, W, Ut = jacobi_svd(np.ascontiguousarray(A.T))
        tol = threshold(s[0], rtol)
        rank = 0
        for i in range(r):
            if s[i] > tol:
                rank += 1
        return (_complement(W, rank), rank, tol, np.ascontiguousarray(Ut[:, :rank]), s[:rank].copy(),
                np.ascontiguousarray(W[:, :rank].T))
    if N <= JACOBI_MAX_COLS:
        s, U, V = jacobi_svd(A)
        tol = threshold(s[0], rtol)
        rank = 0
        for i in range(min(r, N)):
            if s[i] > tol:
                rank += 1
        return (np.ascontiguousarray(V[:, rank:]), rank, tol, np.ascontiguousarray(U[:, :rank]),
                s[:rank].copy(), np.ascontiguousarray(V[:, :rank].T))
    u, s, vt = np.linalg.svd(A)  # full matrices
    tol = threshold(s[0], rtol)
    rank = 0
    for i in range(s.size):
        if s[i] > tol:
            rank += 1
    Z = np.ascontiguousarray(vt[rank:].T)
    return Z, rank, tol, np.ascontiguousarray(u[:, :rank]), s[:rank].copy(), np.ascontiguousarray(vt[:rank])


@_jit
def pinv_apply(U, s, Vt, b):
    """A^+ b from the thin SVD parts of A."""
    return mtv(Vt, mtv(U, b) / s)


@_jit
def thin_svd(B, rtol):
    """(U_k, s_k, Vt_k): the thin SVD of B truncated by the rank rule (:mod:`projctl.core.tolerance`)."""
    Uk, sk, Vtk, _ = svd_truncated(B, rtol)
    return Uk, sk, Vtk


@_jit
def pinv(B, rtol):
    """B^+ with the rank rule."""
    U, s, Vt = thin_svd(B, rtol)
    return mm(np.ascontiguousarray(Vt.T), np.ascontiguousarray(U.T) / s.reshape(-1, 1))


@_jit
def singular_value(B, index):
    """The index-th singular value of B (counting from 1: its smallest when index = columns):
    inf for index 0, 0 when B has fewer than ``index`` singular values. From an SVD, never
    from the Gram matrix (see :mod:`projctl.core.tolerance`)."""
    if index == 0:
        return np.inf
    if min(B.shape[0], B.shape[1]) < index:
        return 0.0
    _, _, _, s = svd_truncated(B, 1.0)
    return s[index - 1]


@_jit
def _cholesky(S, rel):
    """Lower Cholesky factor L of a symmetric S; ok = False when a squared pivot falls below
    ``rel`` times the largest diagonal entry (S singular or nearly so at that scale)."""
    n = S.shape[0]
    L = np.zeros((n, n))
    dmax = 0.0
    for i in range(n):
        dmax = max(dmax, S[i, i])
    for j in range(n):
        p = S[j, j]
        for k in range(j):
            p -= L[j, k] * L[j, k]
        if not p > rel * dmax:
            return L, False
        d = math.sqrt(p)
        L[j, j] = d
        for i in range(j + 1, n):
            t = S[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return L, True


@_jit
def _cholesky_solve(L, B):
    """X = (L L^T)^-1 B for a matrix B (n x c), by forward and back substitution."""
    n, c = B.shape
    X = B.copy()
    for col in range(c):
        for i in range(n):
            t = X[i, col]
            for k in range(i):
                t -= L[i, k] * X[k, col]
            X[i, col] = t / L[i, i]
        for i in range(n - 1, -1, -1):
            t = X[i, col]
            for k in range(i + 1, n):
                t -= L[k, i] * X[k, col]
            X[i, col] = t / L[i, i]
    return X


@_jit
def _rows(A, rows):
    """A[rows] as a new C-ordered array."""
    out = np.empty((rows.size, A.shape[1]))
    for i in range(rows.size):
        for j in range(A.shape[1]):
            out[i, j] = A[rows[i], j]
    return out


@_jit
def _columns(A, cols):
    """A[:, cols] as a new C-ordered array."""
    out = np.empty((A.shape[0], cols.size))
    for i in range(A.shape[0]):
        for j in range(cols.size):
            out[i, j] = A[i, cols[j]]
    return out


@_jit
def _small_svd(B):
    """Thin SVD (u, s, vt) of B: Jacobi for small matrices, LAPACK otherwise."""
    m, n = B.shape
    if n <= JACOBI_MAX_COLS:
        s, U, V = jacobi_svd(B)
        kk = min(m, n)
        return np.ascontiguousarray(U[:, :kk]), s[:kk].copy(), np.ascontiguousarray(V[:, :kk].T)
    return np.linalg.svd(B, full_matrices=False)


@_jit
def svd_truncated(B, rtol):
    """(U_k, s_k, Vt_k, s_all) of B: its thin SVD truncated by the rank rule of
    :mod:`projctl.core.tolerance` (s > rtol max(1, s_max(B))), and every singular value."""
    m, n = B.shape
    if m * n == 0:
        return np.zeros((m, 0)), np.zeros(0), np.zeros((0, n)), np.zeros(0)
    if n <= JACOBI_MAX_COLS:
        # Straight from the Jacobi factors, without the intermediate thin copies.
        s, U, V = jacobi_svd(B)
        kk = min(m, n)
        tol = threshold(s[0], rtol)
        k = 0
        for i in range(kk):
            if s[i] > tol:
                k += 1
        Uk = np.empty((m, k))
        Vtk = np.empty((k, n))
        for j in range(k):
            for i in range(m):
                Uk[i, j] = U[i, j]
            for i in range(n):
                Vtk[j, i] = V[i, j]
        return Uk, s[:k].copy(), Vtk, s[:kk].copy()
    u, s, vt = _small_svd(B)
    tol = threshold(s[0], rtol)
    k = 0
    for i in range(s.size):
        if s[i] > tol:
            k += 1
    return np.ascontiguousarray(u[:, :k]), s[:k].copy(), np.ascontiguousarray(vt[:k]), s


@_jit
def _put(out, i, x):
    """Copy x into out from index i; the index after it."""
    for j in range(x.size):
        out[i + j] = x[j]
    return i + x.size
