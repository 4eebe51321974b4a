"""One whole control step in compiled code: the estimator step, the evaluation at the
estimate and the law, written into the packed result of :class:`~.layout.StepLayout`."""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit as _jit
from .evaluator import native_maps, native_pass
from .frame_maps import frame_maps
from .law import control_step, estimator_step, jump_monitor
from .layout import SC_JUMPED, SC_MONITOR, TARGET_EXPLICIT, TARGET_SINE
from .linalg import _put
from .targets import sinusoid


@_jit
def native_estimate(ev, plan, frames, maps, r, state, est, q_a, qdot_a, dt, correct, active, passive, rtol):
    """One step of the passive-joint estimator (eq. (28)) from one compiled kinematics
    pass: predictor qhat_p + dt Q q_a_dot of the previous sample, phi and A at the new
    reading, corrector -dt A_p^T K_w phi. ``state``: an :class:`~.layout.EstimatorState`,
    ``est`` its :class:`~.layout.EstimatorParams`.

    Returns the estimate q (N), q_dot (N), phi at the predicted point, the new feedforward
    q_p_dot (m), and the jump monitor's value and flag."""
    q = state.qhat.copy()
    for i in range(active.size):
        q[active[i]] = q_a[i]
    for i in range(passive.size):
        q[passive[i]] += dt * state.feedforward[i]
    phi, A = native_maps(ev, plan, q, frames, maps, r, 1)
    step, qdot_p = estimator_step(A, phi, est.Kw, dt, qdot_a, active, passive, correct, rtol)
    monitor, jumped = jump_monitor(state.monitor, state.jumped, step, dt, est.jump_threshold, est.jump_time)
    qdot = np.empty(q.size)
    for i in range(active.size):
        qdot[active[i]] = qdot_a[i]
    for i in range(passive.size):
        q[passive[i]] += step[i]
        qdot[passive[i]] = qdot_p[i]
    return q, qdot, phi, qdot_p, monitor, jumped


@_jit
def target_at(target, t, row):
    """x_d, xd_dot, xdd_d of a :class:`~.layout.Target` at t (``row``: the control step, for a table)."""
    if target.kind == TARGET_EXPLICIT:
        return target.p0, target.p1, target.p2
    if target.kind == TARGET_SINE:
        return sinusoid(target.p0, target.p1, target.p2, target.p3, t)
    i = row if row >= 0 else int(round((t - target.t0) / target.h))
    i = min(max(i, 0), target.table.shape[0] - 1)
    k = target.table.shape[1] // 3
    line = target.table[i]
    return line[:k].copy(), line[k : 2 * k].copy(), line[2 * k :].copy()


@_jit
def native_update(ev, plan, sizes, law, est, state, target, q_a, qdot_a, dt, correct, t, layout):
    """A whole control step (``update``) in one call: :func:`native_estimate`, the full
    evaluation at the estimate and :func:`~.law.control_step`.

    Arguments are the named tuples of :mod:`.layout`. Returns an empty array when q_a or
    qdot_a has the wrong length or is not finite; else one array (one array handed back
    to Python costs about 0.4 us, so the dozen results travel together) laid out by
    ``layout`` (:class:`~.layout.StepLayout`)."""
    n = law.active.size
    if q_a.size != n or qdot_a.size != n:
        return np.empty(0)
    for i in range(n):
        if not (math.isfinite(q_a[i]) and math.isfinite(qdot_a[i])):
            return np.empty(0)
    (q, qdot, qdot_p, phi, x, xd, tau_par, tau_a, tau_perp, qdd, sc, b,
     Za) = update_step(ev, plan, sizes, law, est, state, target, q_a, qdot_a, dt, correct, t, -1)
    out = np.empty(layout.end)
    _put(out, layout.qhat, q)
    _put(out, layout.q, q)
    _put(out, layout.qdot, qdot)
    _put(out, layout.qdot_p, qdot_p)
    _put(out, layout.phi, phi)
    _put(out, layout.x, x)
    _put(out, layout.x_d, xd)
    _put(out, layout.tau_par, tau_par)
    _put(out, layout.tau_a, tau_a)
    _put(out, layout.tau_perp, tau_perp)
    _put(out, layout.qdd, qdd)
    _put(out, layout.scalars, sc)
    _put(out, layout.b, b)
    _put(out, layout.Z_a, Za.ravel())
    return out


@_jit
def update_step(ev, plan, sizes, law, est, state, target, q_a, qdot_a, dt, correct, t, row):
    """The body of :func:`native_update` (readings already checked), results unpacked."""
    xd, vd, ad = target_at(target, t, row)
    q, qdot, _, qdot_p, monitor, jumped = native_estimate(ev, plan, sizes.closure_frames, sizes.closure_maps, sizes.r,
                                                          state, est, q_a, qdot_a, dt, correct, law.active,
                                                          law.passive, law.rtol)
    native_pass(ev, q, qdot, sizes.frames, 2)
    N = q.size
    rows, r, t0, t1 = sizes.rows, sizes.r, sizes.task_start, sizes.task_stop
    val = np.zeros(rows)
    jac = np.zeros((rows, N))
    drift = np.zeros(rows)
    frame_maps(plan.ints[: sizes.maps], plan.S, plan.Rt, plan.pt, ev.H, ev.J, ev.acc, qdot, val, jac, drift, 2)
    # M (both triangles), nle = C qdot + g and g straight from the evaluator's buffers
    x = val[t0:t1].copy()
    tau_par, tau_a, Za, b, sc, tau_perp, qdd = control_step(ev.M, ev.nle, ev.g, jac[:r], drift[:r], qdot,
                                                            jac[t0:t1], drift[t0:t1], x, xd, vd, ad, law)
    sc[SC_MONITOR] = monitor
    sc[SC_JUMPED] = 1.0 if jumped else 0.0
    return q, qdot, qdot_p, val[:r].copy(), x, xd, tau_par, tau_a, tau_perp, qdd, sc, b, Za
