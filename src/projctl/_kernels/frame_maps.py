"""Closure and task residuals, their Jacobians and drifts, from Pinocchio's frame placements,
LOCAL Jacobians and accelerations (see :mod:`projctl.model.frames` for the maps)."""

from __future__ import annotations


import numpy as np

from ._jit import jit as _jit
from .so3 import hlog3_term, jlog3, log3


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
