"""The estimator's step (eq. (28)) and the control laws (18), the consistent law and (23), in compiled form.

See ``docs/theory.md`` for the equations; every rank decision uses the rule of
:mod:`projctl.core.tolerance`.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit as _jit
from .layout import LAW_CONSISTENT, LAW_PAPER, SC_A1, SC_ACTUATION, SC_DEMAND, SC_ERROR, SC_RANK, SC_TASK, SCALARS
from .linalg import (_cholesky, _cholesky_solve, _columns, _dot, _rows, mm, mtv, mv, null_space, pinv, pinv_apply,
                     singular_value, svd_truncated)

_N_SCALARS = len(SCALARS)


@_jit
def passive_velocity(A, qdot_a, active, passive, rtol):
    """q_p_dot = -A_p^+ A_a q_a_dot, eq. (3) (least squares when r > m).

    Where A_p is well conditioned (the Cholesky factor of A_p^T A_p has no pivot below 1e-8
    of the largest, so cond(A_p) < 1e4 and the normal equations lose at most 1e-8 relative),
    from the normal equations, which cost a fraction of an SVD; otherwise A_p^+ by the rank
    rule (an SVD), so that near rank deficiency the decision is the one of
    :attr:`projctl.core.projection.Projection.Q`."""
    m = passive.size
    if m == 0:
        return np.zeros(0)
    Ap = _columns(A, passive)
    Aq = mv(_columns(A, active), qdot_a)
    G = mm(Ap.T.copy(), Ap)
    L, ok = _cholesky(G, 1e-8)
    if ok:
        atb = mtv(Ap, Aq)
        rhs = np.empty((m, 1))
        for i in range(m):
            rhs[i, 0] = -atb[i]
        return _cholesky_solve(L, rhs)[:, 0].copy()
    U, s, Vt, _ = svd_truncated(Ap, rtol)
    return -mtv(Vt, mtv(U, Aq) / s)


@_jit
def estimator_step(A, phi, Kw, dt, qdot_a, active, passive, correct, rtol):
    """Eq. (28) at one sample: the feedback step -dt A_p^T K_w phi (when ``correct``) and the
    feedforward q_p_dot = -A_p^+ A_a q_a_dot of eq. (3)."""
    if correct:
        step = -dt * mtv(_columns(A, passive), mv(Kw, phi))
    else:
        step = np.zeros(passive.size)
    return step, passive_velocity(A, qdot_a, active, passive, rtol)


@_jit
def jump_monitor(monitor, jumped, step, dt, threshold, time):
    """The estimator's jump monitor after a feedback ``step`` (m): max |step_i| [rad] added to
    the previous value forgotten at the rate 1/time [1/s]; ``jumped`` once it exceeds
    ``threshold`` (sticky until a reset). A genuine motion moves the estimate through the
    feedforward Q q_a_dot, not the feedback: a large feedback move means the estimate was far
    off, possibly converging onto another assembly branch."""
    size = 0.0
    for i in range(step.size):
        size = max(size, abs(step[i]))
    monitor = monitor * math.exp(-dt / time) + size
    return monitor, jumped or monitor > threshold


@_jit
def control_step(M, h, g, A, Adot, qdot, L, Ldot, x, xd, vd, ad, law):
    r"""The tangential torque of a law and its minimum-norm allocation, from one SVD of A.

    ``law``: a :class:`~projctl._kernels.layout.LawParams`; its code LAW_PAPER is eq. (18)
    as printed, LAW_CONSISTENT the constraint-consistent form (docs/theory.md), LAW_SETPOINT
    the set-point regulator (23) (xd is the set point). A ``damping`` > 0 replaces
    (Lambda Z)^+ of the consistent law by the damped inverse V diag(s / (s^2 + damping^2)) U^T.

    Returns tau_par (N), tau_a (n, eq. (15)), Z_a (n x d), b = Z^T tau_par (d), the
    scalars of :data:`~projctl._kernels.layout.SCALARS`, tau_perp = [tau_a; 0] - tau_par
    and the commanded acceleration qdd (zero for the set-point law, which commands none).
    Four small SVDs in all: of A, of Lambda Z (the law and the task margin), of Z_a (the
    allocation and its margin) and of A_p (the Assumption 1 margin).
    """
    active, passive, rtol, damping, Kp, Kd = law.active, law.passive, law.rtol, law.damping, law.Kp, law.Kd
    N = qdot.size
    Z, rank, _, Ur, sr, Vtr = null_space(A, N, rtol)
    d = Z.shape[1]
    k = L.shape[0]
    xdot = mv(L, qdot)
    LZ = mm(L, Z)
    Ul, sl, Vtl, sl_all = svd_truncated(LZ, rtol)
    task_margin = sl_all[k - 1] if sl_all.size >= k else 0.0
    if law.law == LAW_PAPER:
        bracket = ad - Ldot + mv(Kd, vd - xdot) + mv(Kp, xd - x)
        qdd = mv(pinv(L, rtol), bracket)
        tau = h + mv(M, qdd)
    elif law.law == LAW_CONSISTENT:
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
    Uk, sk, Vtk, sk_all = svd_truncated(Za, rtol)
    tau_a = mv(Uk, mv(Vtk, b) / sk)
    err = mtv(Za, tau_a) - b
    tau_perp = -tau_par
    for i in range(active.size):
        tau_perp[active[i]] += tau_a[i]
    sc = np.empty(_N_SCALARS)
    sc[SC_RANK] = rank
    sc[SC_A1] = singular_value(_columns(A, passive), passive.size)
    sc[SC_ACTUATION] = (sk_all[d - 1] if sk_all.size >= d else 0.0) if d > 0 else np.inf
    sc[SC_TASK] = task_margin
    sc[SC_ERROR] = math.sqrt(_dot(err, err))
    sc[SC_DEMAND] = math.sqrt(_dot(b, b))
    return tau_par, tau_a, Za, b, sc, tau_perp, qdd
