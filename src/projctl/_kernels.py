r"""Compiled (numba) kernels of the hot path: the small dense algebra of one control step.

Profiling the first, plain-numpy implementation (docs/performance.md) showed that the
Pinocchio calls of a step cost about 5 us while the numpy around them cost 300 us: a
call to a numpy routine on a 2 x 4 matrix costs 1-6 us of overhead whatever it computes.
These kernels do that algebra in one compiled call each. They hold no rigid-body
dynamics: every kinematic and dynamic quantity still comes from Pinocchio; the SO(3)
logarithm and its Jacobians are those of Pinocchio (log3, Jlog3, Hlog3), re-expressed
here so that they can be called from compiled code, and tested against Pinocchio.

Compiled once per machine (``cache=True``: the machine code is kept beside the sources).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

_jit = nb.njit(cache=True, nogil=True)


# ----------------------------------------------------------------------------- SO(3)
@_jit
def log3(R):
    """The rotation vector theta of R (|theta| <= pi), as pinocchio.log3."""
    s = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    sn = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    t = math.atan2(sn, c)
    if c > -0.99:
        if sn < 1e-300:
            return s
        return s * (t / sn)
    # Near pi the skew part vanishes: take the axis from the symmetric part (1 - c) a a^T.
    B = 0.5 * (R + R.T)
    for i in range(3):
        B[i, i] -= c
    k = 0
    for i in range(1, 3):
        if B[i, i] > B[k, k]:
            k = i
    a = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
    a = a / math.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
    if a[0] * s[0] + a[1] * s[1] + a[2] * s[2] < 0.0:
        a = -a
    return t * a


@_jit
def _jlog_coeffs(t):
    """c(t) = 1/t^2 - (1 + cos t) / (2 t sin t) and its derivative c'(t)."""
    if t < 1e-2:
        t2 = t * t
        return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0, t / 360.0 + t2 * t / 7560.0
    half = 0.5 * t
    cot = math.cos(half) / math.sin(half)
    csc2 = 1.0 / math.sin(half) ** 2
    f = cot / (2.0 * t)
    fp = (-t * csc2 - 2.0 * cot) / (4.0 * t * t)
    return 1.0 / (t * t) - f, -2.0 / (t * t * t) - fp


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


@_jit
def jlog3(theta):
    """Jlog3: d theta / dt = Jlog3 omega for R_dot = R [omega]x (as pinocchio.Jlog3):
    I + K / 2 + c(t) K^2 with K = [theta]x, K^2 = theta theta^T - t^2 I."""
    t2 = theta[0] ** 2 + theta[1] ** 2 + theta[2] ** 2
    c, _ = _jlog_coeffs(math.sqrt(t2))
    J = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            J[i, j] = c * theta[i] * theta[j]
        J[i, i] += 1.0 - c * t2
    J[0, 1] -= 0.5 * theta[2]
    J[0, 2] += 0.5 * theta[1]
    J[1, 0] += 0.5 * theta[2]
    J[1, 2] -= 0.5 * theta[0]
    J[2, 0] -= 0.5 * theta[1]
    J[2, 1] += 0.5 * theta[0]
    return J


@_jit
def hlog3_term(theta, w):
    """(d/dt Jlog3) w along R_dot = R [w]x (pinocchio.Hlog3(R, w) @ w).

    With theta_dot = Jlog3 w and K = [theta]x: d/dt Jlog3 = [theta_dot]x / 2
    + c ([theta_dot]x K + K [theta_dot]x) + c'(t) (theta . theta_dot / t) K^2, applied
    to w with cross products only."""
    t2 = theta[0] ** 2 + theta[1] ** 2 + theta[2] ** 2
    t = math.sqrt(t2)
    c, cp = _jlog_coeffs(t)
    tw = theta[0] * w[0] + theta[1] * w[1] + theta[2] * w[2]
    # theta_dot = J w = w + theta x w / 2 + c (theta (theta . w) - t^2 w)
    txw = np.array([theta[1] * w[2] - theta[2] * w[1], theta[2] * w[0] - theta[0] * w[2],
                    theta[0] * w[1] - theta[1] * w[0]])
    td = np.empty(3)
    for i in range(3):
        td[i] = w[i] + 0.5 * txw[i] + c * (theta[i] * tw - t2 * w[i])
    out = np.empty(3)
    tdxw0 = td[1] * w[2] - td[2] * w[1]
    tdxw1 = td[2] * w[0] - td[0] * w[2]
    tdxw2 = td[0] * w[1] - td[1] * w[0]
    # [td]x K w = td x (theta x w);  K [td]x w = theta x (td x w)
    out[0] = 0.5 * tdxw0 + c * ((td[1] * txw[2] - td[2] * txw[1]) + (theta[1] * tdxw2 - theta[2] * tdxw1))
    out[1] = 0.5 * tdxw1 + c * ((td[2] * txw[0] - td[0] * txw[2]) + (theta[2] * tdxw0 - theta[0] * tdxw2))
    out[2] = 0.5 * tdxw2 + c * ((td[0] * txw[1] - td[1] * txw[0]) + (theta[0] * tdxw1 - theta[1] * tdxw0))
    if t > 0.0:
        f = cp * (theta[0] * td[0] + theta[1] * td[1] + theta[2] * td[2]) / t
        for i in range(3):
            out[i] += f * (theta[i] * tw - t2 * w[i])
    return out


# ------------------------------------------------------------------------ frame maps
@_jit
def _terms(ints, S, Rt, pt, H, J, acc, qdot, count, rows, M_upper):
    """The symmetric M from Pinocchio's upper triangle and the first ``count`` frame maps
    (``rows`` rows) with their Jacobians and drifts."""
    n = M_upper.shape[0]
    M = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            M[i, j] = M_upper[i, j] if j >= i else M_upper[j, i]
    val = np.zeros(rows)
    jac = np.zeros((rows, n))
    drift = np.zeros(rows)
    frame_maps(ints[:count], S, Rt, pt, H, J, acc, qdot, val, jac, drift, 2)
    return M, val, jac, drift


@_jit
def evaluate_terms(ints, S, Rt, pt, H, J, acc, qdot, count, rows, M_upper, nle, g):
    """One call per evaluation: :func:`_terms`, C qdot = nle - g and a copy of g."""
    M, val, jac, drift = _terms(ints, S, Rt, pt, H, J, acc, qdot, count, rows, M_upper)
    return M, nle - g, g.copy(), val, jac, drift


@_jit
def frame_maps(ints, S, Rt, pt, H, J, acc, qdot, out_val, out_jac, out_drift, derivatives):
    r"""Selected components of relative frame poses, their Jacobians and drifts.

    Per map k, ``ints[k] = (ia, ib, nt, nr, row, rc0, rc1, rc2)``: frame indices (ib = -1:
    the fixed target Rt[k], pt[k]), numbers of translation / rotation components, first
    output row, rotation components; S[k] holds the nt translation selection rows
    (R_ref^T rows). Per frame f: H[f] its 4 x 4 world placement, J[f] its LOCAL 6 x N
    Jacobian and acc[f] its LOCAL spatial acceleration at zero q_dd (Pinocchio's
    getFrameAcceleration). Outputs: values, rows of dx/dq, drifts d/dt(dx/dq) q_dot.
    ``derivatives``: 0 values only, 1 values and Jacobians (J needed), 2 also the drifts
    (acc and q_dot needed).

    Written with explicit loops and scalars: BLAS calls on 3 x N blocks cost more than
    they compute, and so does allocating a 3-vector per product.
    """
    N = qdot.size
    E = np.empty((3, 3))
    Jrel = np.empty((3, N))
    for k in range(ints.shape[0]):
        ia, ib, nt, nr, row = ints[k, 0], ints[k, 1], ints[k, 2], ints[k, 3], ints[k, 4]
        Ra = H[ia, :3, :3]
        if ib >= 0:
            Rb = H[ib, :3, :3]
            pb = H[ib, :3, 3]
        else:
            Rb = Rt[k]
            pb = pt[k]
        d0 = H[ia, 0, 3] - pb[0]
        d1 = H[ia, 1, 3] - pb[1]
        d2 = H[ia, 2, 3] - pb[2]
        for i in range(nt):
            out_val[row + i] = S[k, i, 0] * d0 + S[k, i, 1] * d1 + S[k, i, 2] * d2
        theta = np.zeros(3)
        if nr > 0:
            for i in range(3):
                for j in range(3):
                    E[i, j] = Rb[0, i] * Ra[0, j] + Rb[1, i] * Ra[1, j] + Rb[2, i] * Ra[2, j]
            theta = log3(E)
            for i in range(nr):
                out_val[row + nt + i] = theta[ints[k, 5 + i]]
        if derivatives == 0:
            continue
        if nt > 0:
            if derivatives == 2:
                # classical accelerations of the origins: a_lin + omega x v (LOCAL quantities)
                va0 = va1 = va2 = oa0 = oa1 = oa2 = 0.0
                vb0 = vb1 = vb2 = ob0 = ob1 = ob2 = 0.0
                for c in range(N):
                    qc = qdot[c]
                    va0 += J[ia, 0, c] * qc
                    va1 += J[ia, 1, c] * qc
                    va2 += J[ia, 2, c] * qc
                    oa0 += J[ia, 3, c] * qc
                    oa1 += J[ia, 4, c] * qc
                    oa2 += J[ia, 5, c] * qc
                    if ib >= 0:
                        vb0 += J[ib, 0, c] * qc
                        vb1 += J[ib, 1, c] * qc
                        vb2 += J[ib, 2, c] * qc
                        ob0 += J[ib, 3, c] * qc
                        ob1 += J[ib, 4, c] * qc
                        ob2 += J[ib, 5, c] * qc
                ca0 = acc[ia, 0] + oa1 * va2 - oa2 * va1
                ca1 = acc[ia, 1] + oa2 * va0 - oa0 * va2
                ca2 = acc[ia, 2] + oa0 * va1 - oa1 * va0
                cb0 = cb1 = cb2 = 0.0
                if ib >= 0:
                    cb0 = acc[ib, 0] + ob1 * vb2 - ob2 * vb1
                    cb1 = acc[ib, 1] + ob2 * vb0 - ob0 * vb2
                    cb2 = acc[ib, 2] + ob0 * vb1 - ob1 * vb0
            for i in range(nt):
                # row S_i (R_a J_a,lin - R_b J_b,lin) = w_a . J_a,lin - w_b . J_b,lin, w = R^T S_i
                s0, s1, s2 = S[k, i, 0], S[k, i, 1], S[k, i, 2]
                wa0 = Ra[0, 0] * s0 + Ra[1, 0] * s1 + Ra[2, 0] * s2
                wa1 = Ra[0, 1] * s0 + Ra[1, 1] * s1 + Ra[2, 1] * s2
                wa2 = Ra[0, 2] * s0 + Ra[1, 2] * s1 + Ra[2, 2] * s2
                wb0 = Rb[0, 0] * s0 + Rb[1, 0] * s1 + Rb[2, 0] * s2
                wb1 = Rb[0, 1] * s0 + Rb[1, 1] * s1 + Rb[2, 1] * s2
                wb2 = Rb[0, 2] * s0 + Rb[1, 2] * s1 + Rb[2, 2] * s2
                for c in range(N):
                    val = wa0 * J[ia, 0, c] + wa1 * J[ia, 1, c] + wa2 * J[ia, 2, c]
                    if ib >= 0:
                        val -= wb0 * J[ib, 0, c] + wb1 * J[ib, 1, c] + wb2 * J[ib, 2, c]
                    out_jac[row + i, c] = val
                if derivatives == 2:
                    out_drift[row + i] = wa0 * ca0 + wa1 * ca1 + wa2 * ca2 - (wb0 * cb0 + wb1 * cb1 + wb2 * cb2)
        if nr > 0:
            Jl = jlog3(theta)
            # Jrel = J_a,ang - E^T J_b,ang (3 x N), then rows of Jl Jrel
            for i in range(3):
                for c in range(N):
                    val = J[ia, 3 + i, c]
                    if ib >= 0:
                        val -= E[0, i] * J[ib, 3, c] + E[1, i] * J[ib, 4, c] + E[2, i] * J[ib, 5, c]
                    Jrel[i, c] = val
            for i in range(nr):
                rc = ints[k, 5 + i]
                for c in range(N):
                    out_jac[row + nt + i, c] = Jl[rc, 0] * Jrel[0, c] + Jl[rc, 1] * Jrel[1, c] + Jl[rc, 2] * Jrel[2, c]
            if derivatives == 2:
                w = np.zeros(3)
                ob = np.zeros(3)
                for i in range(3):
                    for c in range(N):
                        w[i] += Jrel[i, c] * qdot[c]
                        if ib >= 0:
                            ob[i] += J[ib, 3 + i, c] * qdot[c]
                # relative angular acceleration in frame a: alpha_a - E^T alpha_b + w x (E^T omega_b)
                al = np.empty(3)
                eo = np.empty(3)
                for i in range(3):
                    al[i] = acc[ia, 3 + i]
                    eo[i] = 0.0
                    if ib >= 0:
                        al[i] -= E[0, i] * acc[ib, 3] + E[1, i] * acc[ib, 4] + E[2, i] * acc[ib, 5]
                        eo[i] = E[0, i] * ob[0] + E[1, i] * ob[1] + E[2, i] * ob[2]
                al[0] += w[1] * eo[2] - w[2] * eo[1]
                al[1] += w[2] * eo[0] - w[0] * eo[2]
                al[2] += w[0] * eo[1] - w[1] * eo[0]
                ht = hlog3_term(theta, w)
                for i in range(nr):
                    rc = ints[k, 5 + i]
                    out_drift[row + nt + i] = Jl[rc, 0] * al[0] + Jl[rc, 1] * al[1] + Jl[rc, 2] * al[2] + ht[rc]


# ------------------------------------------------------------------------ projection
JACOBI_MAX_COLS = 16  # above this, LAPACK's SVD is faster than the Jacobi sweeps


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
        tol = rtol * max(1.0, s[0])
        rank = 0
        for i in range(r):
            if s[i] > tol:
                rank += 1
        return (_complement(W, rank), rank, tol, np.ascontiguousarray(Ut[:, :rank]), s[:rank].copy(),
                np.ascontiguousarray(W[:, :rank].T))
    if N <= JACOBI_MAX_COLS:
        s, U, V = jacobi_svd(A)
        tol = rtol * max(1.0, s[0])
        rank = 0
        for i in range(min(r, N)):
            if s[i] > tol:
                rank += 1
        return (np.ascontiguousarray(V[:, rank:]), rank, tol, np.ascontiguousarray(U[:, :rank]),
                s[:rank].copy(), np.ascontiguousarray(V[:, :rank].T))
    u, s, vt = np.linalg.svd(A)  # full matrices
    tol = rtol * max(1.0, s[0])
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
def thin_svd(B, tol):
    """(U_k, s_k, Vt_k) of the singular values above tol."""
    if B.shape[0] * B.shape[1] == 0:
        return np.zeros((B.shape[0], 0)), np.zeros(0), np.zeros((0, B.shape[1]))
    u, s, vt = _small_svd(B)
    k = 0
    for i in range(s.size):
        if s[i] > tol:
            k += 1
    return np.ascontiguousarray(u[:, :k]), s[:k].copy(), np.ascontiguousarray(vt[:k])


@_jit
def pinv(B, tol):
    U, s, Vt = thin_svd(B, tol)
    return mm(np.ascontiguousarray(Vt.T), np.ascontiguousarray(U.T) / s.reshape(-1, 1))


# ------------------------------------------------------------------ forward dynamics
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
    return np.linalg.solve(Mc, rhs)


# ------------------------------------------------------------------------ estimator
@_jit
def _rows(A, rows):
    """A[rows] as a new C-ordered array."""
    out = np.empty((rows.size, A.shape[1]))
    for i in range(rows.size):
        for j in range(A.shape[1]):
            out[i, j] = A[rows[i], j]
    return out


@_jit
def _absmax(A):
    """max |A_ij| (0 for an empty A)."""
    m = 0.0
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            m = max(m, abs(A[i, j]))
    return m


@_jit
def _columns(A, cols):
    """A[:, cols] as a new C-ordered array."""
    out = np.empty((A.shape[0], cols.size))
    for i in range(A.shape[0]):
        for j in range(cols.size):
            out[i, j] = A[i, cols[j]]
    return out


@_jit
def passive_velocity(A, qdot_a, active, passive):
    """q_p_dot = -A_p^+ A_a q_a_dot, eq. (3) (least squares when r > m).

    Normal equations (a Cholesky factorization of the m x m Gram matrix) when A_p is well
    conditioned (Assumption 1), an SVD-based least squares otherwise."""
    m = passive.size
    if m == 0:
        return np.zeros(0)
    Ap = _columns(A, passive)
    rhs = np.empty((m, 1))
    Aq = mv(_columns(A, active), qdot_a)
    atb = mtv(Ap, Aq)
    for i in range(m):
        rhs[i, 0] = -atb[i]
    G = mm(Ap.T.copy(), Ap)
    L, ok = _cholesky(G, 1e-10)
    if ok and G.shape[0] > 0:
        return _cholesky_solve(L, rhs)[:, 0].copy()
    return np.linalg.lstsq(Ap, -Aq)[0]


@_jit
def estimator_step(A, phi, Kw, dt, qdot_a, active, passive, correct):
    """Eq. (28) at one sample: the feedback step -dt A_p^T K_w phi (when ``correct``) and the
    feedforward q_p_dot = -A_p^+ A_a q_a_dot of eq. (3)."""
    if correct:
        step = -dt * mtv(_columns(A, passive), mv(Kw, phi))
    else:
        step = np.zeros(passive.size)
    return step, passive_velocity(A, qdot_a, active, passive)


@_jit
def smallest_sv_gram(B):
    """Smallest singular value of a tall B (r x m, r >= m) from its m x m Gram matrix."""
    m = B.shape[1]
    if m == 0:
        return np.inf
    if B.shape[0] < m:
        return 0.0
    G = mm(B.T.copy(), B)
    if m == 1:
        return math.sqrt(G[0, 0])
    ev = np.linalg.eigvalsh(G)
    return math.sqrt(max(ev[0], 0.0))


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
def _svd_solve(B, tol):
    """(U_k, s_k, Vt_k, s_all) of B: thin SVD truncated at tol, and every singular value."""
    m, n = B.shape
    if m * n == 0:
        return np.zeros((m, 0)), np.zeros(0), np.zeros((0, n)), np.zeros(0)
    if n <= JACOBI_MAX_COLS:
        # Straight from the Jacobi factors, without the intermediate thin copies.
        s, U, V = jacobi_svd(B)
        kk = min(m, n)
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
    k = 0
    for i in range(s.size):
        if s[i] > tol:
            k += 1
    return np.ascontiguousarray(u[:, :k]), s[:k].copy(), np.ascontiguousarray(vt[:k]), s


@_jit
def control_step(M, h, g, A, Adot, qdot, L, Ldot, x, xd, vd, ad, Kp, Kd, active, passive, law, rtol, damping):
    r"""The tangential torque of a law and its minimum-norm allocation, from one SVD of A.

    law: 0 = eq. (18) as printed, 1 = the constraint-consistent form (notes.md),
    2 = the set-point regulator (23) (xd is the set point). ``damping`` > 0 replaces
    (Lambda Z)^+ of law 1 by the damped inverse V diag(s / (s^2 + damping^2)) U^T.

    Returns tau_par (N), tau_a (n, eq. (15)), Z_a (n x d), b = Z^T tau_par (d),
    scalars [tol, rank, assumption1_margin, actuation_margin, task_margin,
    tangential_error of tau_a, ||P tau_par||], tau_perp = [tau_a; 0] - tau_par and the
    commanded acceleration qdd (zero for the set-point law, which commands none). Three small SVDs in all: of A, of
    Lambda Z (the law and the task margin) and of Z_a (the allocation and its margin).
    """
    N = qdot.size
    Z, rank, tol, Ur, sr, Vtr = null_space(A, N, rtol)
    d = Z.shape[1]
    k = L.shape[0]
    xdot = mv(L, qdot)
    LZ = mm(L, Z)
    Ul, sl, Vtl, sl_all = _svd_solve(LZ, rtol * max(1.0, _absmax(LZ)))
    if sl.size == 0:
        sl = np.ones(0)
    task_margin = sl_all[k - 1] if sl_all.size >= k else 0.0
    if law == 0:
        bracket = ad - Ldot + mv(Kd, vd - xdot) + mv(Kp, xd - x)
        qdd = mv(pinv(L, rtol * max(1.0, np.abs(L).max())), bracket)
        tau = h + mv(M, qdd)
    elif law == 1:
        if rank > 0:
            drift = pinv_apply(Ur, sr, Vtr, Adot)
        else:
            drift = np.zeros(N)
        # w = a* - Lambdadot q_dot + Lambda A^+ Adot q_dot, a* = xdd_d + K_D (xd_dot - x_dot) + K_P (x_d - x)
        w = mv(L, drift)
        for i in range(k):
            acc = ad[i] - Ldot[i]
            for j in range(k):
                acc += Kd[i, j] * (vd[j] - xdot[j]) + Kp[i, j] * (xd[j] - x[j])
            w[i] += acc
        u = mtv(Ul, w)
        for i in range(u.size):
            u[i] *= sl[i] / (sl[i] * sl[i] + damping * damping) if damping > 0.0 else 1.0 / sl[i]
        qdd = mv(Z, mtv(Vtl, u))  # Z (Lambda Z)^+ w
        for i in range(N):
            qdd[i] -= drift[i]
        tau = mv(M, qdd)
        for i in range(N):
            tau[i] += h[i]
    else:
        qdd = np.zeros(N)
        tau = g - mtv(L, mv(Kd, xdot) + mv(Kp, x - xd))
    b = mtv(Z, tau)
    tau_par = mv(Z, b)
    Za = _rows(Z, active)
    Uk, sk, Vtk, sk_all = _svd_solve(Za, tol)
    tau_a = mv(Uk, mv(Vtk, b) / sk)
    err = mtv(Za, tau_a) - b
    tau_perp = -tau_par
    for i in range(active.size):
        tau_perp[active[i]] += tau_a[i]
    sc = np.empty(7)
    sc[0] = tol
    sc[1] = rank
    sc[2] = smallest_sv_gram(_columns(A, passive))
    sc[3] = (sk_all[d - 1] if sk_all.size >= d else 0.0) if d > 0 else np.inf
    sc[4] = task_margin
    sc[5] = math.sqrt(_dot(err, err))
    sc[6] = math.sqrt(_dot(b, b))
    return tau_par, tau_a, Za, b, sc, tau_perp, qdd


@_jit
def sinusoid(center, amplitude, omega, phase, t):
    """x_d, xd_dot, xdd_d of center + amplitude sin(omega t + phase)."""
    k = center.size
    x = np.empty(k)
    v = np.empty(k)
    a = np.empty(k)
    for i in range(k):
        arg = omega[i] * t + phase[i]
        s = math.sin(arg)
        c = math.cos(arg)
        x[i] = center[i] + amplitude[i] * s
        v[i] = amplitude[i] * omega[i] * c
        a[i] = -amplitude[i] * omega[i] * omega[i] * s
    return x, v, a


# ------------------------------------------------------------------------ RK4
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


# ------------------------------------------------------------ compiled evaluator
# ``ev`` = (address of projctl_evaluate, handle, M, nle, g, H, J, acc): the C function
# of projctl.native, its model handle and the buffers it writes (M both triangles).
# The function is called through its address (an integer argument), not a ctypes object:
# numba re-types a ctypes object on every call (about 2 us), and a constant address
# could not be cached on disk.
@intrinsic
def _evaluate_call(typingctx, address, handle, q, v, count, mode, M, nle, g, H, J, acc):
    sig = types.int64(address, handle, q, v, count, mode, M, nle, g, H, J, acc)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        dptr = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(i64, [ir.IntType(8).as_pointer(), dptr, dptr, i64, i64] + [dptr] * 6)

        def data(ty, value):
            return builder.bitcast(context.make_array(ty)(context, builder, value).data, dptr)

        tys = signature.args
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        arrays = [data(tys[i], args[i]) for i in (2, 3)]
        buffers = [data(tys[i], args[i]) for i in range(6, 12)]
        return builder.call(fn, [builder.inttoptr(args[1], ir.IntType(8).as_pointer()), *arrays, args[4], args[5],
                                 *buffers])

    return sig, codegen


@_jit
def native_pass(ev, q, qdot, count, mode):
    """One Pinocchio pass of the compiled evaluator at (q, q_dot) for the first ``count``
    frames; mode 0 placements, 1 and Jacobians, 2 and M, nle, g, accelerations."""
    address, handle, M, nle, g, H, J, acc = ev
    qc = np.ascontiguousarray(q)
    vc = np.ascontiguousarray(qdot)
    return _evaluate_call(address, handle, qc, vc, np.int64(count), np.int64(mode), M, nle, g, H, J, acc)


@_jit
def native_terms(ev, plan, q, qdot, frames, maps, rows):
    """:func:`evaluate_terms` from one compiled Pinocchio pass."""
    native_pass(ev, q, qdot, frames, 2)
    ints, S, Rt, pt = plan
    M, val, jac, drift = _terms(ints, S, Rt, pt, ev[5], ev[6], ev[7], qdot, maps, rows, ev[2])
    return M, ev[3] - ev[4], ev[4].copy(), val, jac, drift


@_jit
def native_values(ev, plan, q, frames, maps, rows):
    """The values of the first ``maps`` frame maps at q (placements only): :func:`native_maps`
    mode 0, handing one array back to Python instead of two."""
    return native_maps(ev, plan, q, frames, maps, rows, 0)[0]


@_jit
def native_maps(ev, plan, q, frames, maps, rows, mode):
    """Values (mode 0) or values and Jacobians (mode 1) of the first ``maps`` frame maps at q."""
    N = q.size
    zero = np.zeros(N)
    native_pass(ev, q, zero, frames, mode)
    ints, S, Rt, pt = plan
    val = np.zeros(rows)
    jac = np.zeros((rows, N))
    frame_maps(ints[:maps], S, Rt, pt, ev[5], ev[6], ev[7], zero, val, jac, val, mode)
    return val, jac


@_jit
def native_qdd(ev, plan, q, qdot, frames, maps, rows, tau, alpha, beta, rtol):
    """:func:`plant_qdd` from one compiled Pinocchio pass (whose M has both triangles)."""
    native_pass(ev, q, qdot, frames, 2)
    ints, S, Rt, pt = plan
    phi = np.zeros(rows)
    A = np.zeros((rows, qdot.size))
    drift = np.zeros(rows)
    frame_maps(ints[:maps], S, Rt, pt, ev[5], ev[6], ev[7], qdot, phi, A, drift, 2)
    return constrained_qdd(ev[2], ev[3], tau, A, drift, phi, qdot, alpha, beta, rtol)


@_jit
def native_rk4(ev, plan, q, v, frames, closure_frames, maps, closure_maps, rows, r, tau_a, active, alpha, beta,
               rtol, h, substeps):
    """``substeps`` classical RK4 steps of length h [s] of the plant, the motor torques
    tau_a held on the ``active`` coordinates.

    Returns [q; q_dot; the values of all frame maps at the final q] in one array (the
    values are what the loop logs next: x and phi, from one placements pass), or an
    empty array if tau_a is not finite."""
    for i in range(active.size):
        if not math.isfinite(tau_a[i]):
            return np.empty(0)
    q, v, values = _rk4_period(ev, plan, q, v, frames, closure_frames, maps, closure_maps, rows, r, tau_a, active,
                               alpha, beta, rtol, h, substeps)
    N = q.size
    out = np.empty(2 * N + rows)
    i = _put(out, 0, q)
    i = _put(out, i, v)
    _put(out, i, values)
    return out


@_jit
def _rk4_period(ev, plan, q, v, frames, closure_frames, maps, closure_maps, rows, r, tau_a, active, alpha, beta,
                rtol, h, substeps):
    """The body of :func:`native_rk4`: (q, q_dot, frame-map values) at the end of the period."""
    tau = np.zeros(q.size)
    for i in range(active.size):
        tau[active[i]] = tau_a[i]
    for _ in range(substeps):
        a1 = native_qdd(ev, plan, q, v, closure_frames, closure_maps, r, tau, alpha, beta, rtol)
        q2, v2 = rk4_stage(q, v, v, a1, 0.5 * h)
        a2 = native_qdd(ev, plan, q2, v2, closure_frames, closure_maps, r, tau, alpha, beta, rtol)
        q3, v3 = rk4_stage(q, v, v2, a2, 0.5 * h)
        a3 = native_qdd(ev, plan, q3, v3, closure_frames, closure_maps, r, tau, alpha, beta, rtol)
        q4, v4 = rk4_stage(q, v, v3, a3, h)
        a4 = native_qdd(ev, plan, q4, v4, closure_frames, closure_maps, r, tau, alpha, beta, rtol)
        q, v = rk4_final(q, v, v2, v3, v4, a1, a2, a3, a4, h)
    return q, v, native_values(ev, plan, q, frames, maps, rows)


@_jit
def native_estimate(ev, plan, frames, maps, r, qhat, feedforward, q_a, qdot_a, dt, Kw, active, passive, correct):
    """One step of the passive-joint estimator (eq. (28), see control/estimator.py) from one
    compiled kinematics pass: predictor qhat_p + dt Q q_a_dot of the previous sample,
    phi and A at the new reading, corrector -dt A_p^T K_w phi.

    Returns the estimate q (N), q_dot (N), phi at the predicted point, and the new
    feedforward q_p_dot (m)."""
    q = qhat.copy()
    for i in range(active.size):
        q[active[i]] = q_a[i]
    for i in range(passive.size):
        q[passive[i]] += dt * feedforward[i]
    phi, A = native_maps(ev, plan, q, frames, maps, r, 1)
    step, qdot_p = estimator_step(A, phi, Kw, dt, qdot_a, active, passive, correct)
    qdot = np.empty(q.size)
    for i in range(active.size):
        qdot[active[i]] = qdot_a[i]
    for i in range(passive.size):
        q[passive[i]] += step[i]
        qdot[passive[i]] = qdot_p[i]
    return q, qdot, phi, qdot_p


@_jit
def native_update(ev, plan, sizes, qhat, feedforward, q_a, qdot_a, dt, Kw, correct, targets, sine, t, Kp, Kd, active,
                  passive, law, rtol, damping):
    """A whole control step (``update``) in one call: :func:`native_estimate`, the full
    evaluation at the estimate and :func:`control_step`.

    ``sizes`` = (closure frames, all frames, closure maps, all maps, r, all rows, first
    and last row of the task). ``targets`` = (x_d, xd_dot, xdd_d), or with ``sine`` the
    (center, amplitude, omega, phase) of a :func:`sinusoid` evaluated here at t.
    Returns an empty array when q_a or qdot_a has the wrong length or is not finite; else
    one array (one array handed back to Python costs about 0.4 us, so the dozen results
    travel together), in this order: q (N, the estimator's), q (N), q_dot (N),
    q_p_dot feedforward (m), phi at q (r), x (k), x_d (k), tau_par (N), tau_a (n),
    tau_perp (N), qdd (N), the 7 scalars of :func:`control_step`, then b (d) and Z_a
    (n x d, row-major)."""
    cf, nf, cm, nm, r, rows, t0, t1 = sizes
    if q_a.size != active.size or qdot_a.size != active.size:
        return np.empty(0)
    for i in range(q_a.size):
        if not (math.isfinite(q_a[i]) and math.isfinite(qdot_a[i])):
            return np.empty(0)
    (q, qdot, qdot_p, phi, x, xd, tau_par, tau_a, tau_perp, qdd, sc, b,
     Za) = _update_step(ev, plan, sizes, qhat, feedforward, q_a, qdot_a, dt, Kw, correct, targets, sine, t, Kp, Kd,
                        active, passive, law, rtol, damping)
    N = q.size
    out = np.empty(6 * N + qdot_p.size + r + 2 * x.size + tau_a.size + sc.size + b.size + Za.size)
    i = _put(out, 0, q)
    i = _put(out, i, q)
    i = _put(out, i, qdot)
    i = _put(out, i, qdot_p)
    i = _put(out, i, phi)
    i = _put(out, i, x)
    i = _put(out, i, xd)
    i = _put(out, i, tau_par)
    i = _put(out, i, tau_a)
    i = _put(out, i, tau_perp)
    i = _put(out, i, qdd)
    i = _put(out, i, sc)
    i = _put(out, i, b)
    _put(out, i, Za.ravel())
    return out


@_jit
def _update_step(ev, plan, sizes, qhat, feedforward, q_a, qdot_a, dt, Kw, correct, targets, sine, t, Kp, Kd, active,
                 passive, law, rtol, damping):
    """The body of :func:`native_update` (readings already checked), results unpacked."""
    cf, nf, cm, nm, r, rows, t0, t1 = sizes
    if sine:
        xd, vd, ad = sinusoid(targets[0], targets[1], targets[2], targets[3], t)
    else:
        xd, vd, ad = targets[0], targets[1], targets[2]
    q, qdot, _, qdot_p = native_estimate(ev, plan, cf, cm, r, qhat, feedforward, q_a, qdot_a, dt, Kw, active,
                                         passive, correct)
    native_pass(ev, q, qdot, nf, 2)
    ints, S, Rt, pt = plan
    N = q.size
    val = np.zeros(rows)
    jac = np.zeros((rows, N))
    drift = np.zeros(rows)
    frame_maps(ints[:nm], S, Rt, pt, ev[5], ev[6], ev[7], qdot, val, jac, drift, 2)
    # M (both triangles), nle = C qdot + g and g straight from the evaluator's buffers
    x = val[t0:t1].copy()
    tau_par, tau_a, Za, b, sc, tau_perp, qdd = control_step(ev[2], ev[3], ev[4], jac[:r], drift[:r], qdot,
                                                            jac[t0:t1], drift[t0:t1], x, xd, vd, ad, Kp, Kd,
                                                            active, passive, law, rtol, damping)
    return q, qdot, qdot_p, val[:r].copy(), x, xd, tau_par, tau_a, tau_perp, qdd, sc, b, Za


@_jit
def _put(out, i, x):
    """Copy x into out from index i; the index after it."""
    for j in range(x.size):
        out[i + j] = x[j]
    return i + x.size


# ------------------------------------------------------------ compiled sampled-data loop
@_jit
def native_simulate(evp, planp, psizes, p_active, alpha, beta, prtol, h, substeps, ev, plan, sizes, qhat,
                    feedforward, dynamic, Kw, targets, sine, Kp, Kd, active, passive, law, rtol, damping, q, v,
                    values, dt, divergence2, log_t, log_q, log_qdot, log_qhat, log_tau, log_x, log_xd, log_phi,
                    log_norm, log_err, log_status, log_a1, log_act, log_task):
    """The loop of :func:`projctl.simulation.simulate` for the internal RK4 plant and a fused
    projected controller with minimum-norm allocation, every step in compiled code.

    Step by step the same operations as the Python loop, from the same kernels
    (:func:`_update_step`, :func:`_rk4_period`): the encoders q_a, q_a_dot of the plant's
    active joints, the control step with the estimator, the log, the RK4 period with the
    torque held. ``psizes`` = (all frames, closure frames, all maps, closure maps, rows, r,
    first and last task row) of the plant's mechanism. Status codes: 0 "ok",
    1 "unreachable", 2 "invalid" (a non-finite law output: zero torque sent).

    Returns (steps done, diverged, q, q_dot, values, qhat, feedforward, t of the last step).
    """
    pf, pcf, pm, pcm, prows, pr, pt0, pt1 = psizes
    steps = log_t.size
    n = p_active.size
    t_prev = 0.0
    for i in range(steps):
        t = i * dt
        speed2 = 0.0
        size2 = 0.0
        for j in range(q.size):
            speed2 += v[j] * v[j]
            size2 += q[j] * q[j]
        if not math.isfinite(size2 + speed2) or speed2 > divergence2:
            return i, True, q, v, values, qhat, feedforward, t_prev
        q_a = np.empty(n)
        qdot_a = np.empty(n)
        for j in range(n):
            q_a[j] = q[p_active[j]]
            qdot_a[j] = v[p_active[j]]
        if i == 0:
            feedforward = np.zeros(feedforward.size)
            step_dt = 0.0
        else:
            step_dt = t - t_prev
        t_prev = t
        (qe, qdote, qdot_p, phi_c, x_c, xd, tau_par, tau_a, tau_perp, qdd, sc, b,
         Za) = _update_step(ev, plan, sizes, qhat, feedforward, q_a, qdot_a, step_dt, Kw, dynamic and step_dt > 0.0,
                            targets, sine, t, Kp, Kd, active, passive, law, rtol, damping)
        qhat = qe
        feedforward = qdot_p
        err, demand = sc[5], sc[6]
        status = 0 if err <= 1e-9 * max(1.0, demand) else 1
        finite = True
        for j in range(n):
            finite = finite and math.isfinite(tau_a[j])
        if not finite:
            tau_a = np.zeros(n)
            status = 2
            err = np.inf
        log_t[i] = t
        log_q[i] = q
        log_qdot[i] = v
        for j in range(passive.size):
            log_qhat[i, j] = qe[passive[j]]
        log_tau[i] = tau_a
        log_x[i] = values[pt0:pt1]
        log_phi[i] = values[:pr]
        log_xd[i] = xd
        log_norm[i] = math.sqrt(_dot(tau_par, tau_par))
        log_err[i] = err
        log_status[i] = status
        log_a1[i] = sc[2]
        log_act[i] = sc[3]
        log_task[i] = sc[4]
        if i < steps - 1:
            q, v, values = _rk4_period(evp, planp, q, v, pf, pcf, pm, pcm, prows, pr, tau_a, p_active, alpha, beta,
                                       prtol, h, substeps)
    return steps, False, q, v, values, qhat, feedforward, t_prev
