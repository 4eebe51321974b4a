"""The sampled-data loop of :func:`projctl.simulation.simulate` in compiled code, for its
common case (see :mod:`projctl.simulation.loop`)."""

from __future__ import annotations

import math

import numpy as np

from ..core.status import CODE_ESTIMATOR_JUMP, CODE_INVALID, CODE_NEAR_SINGULAR, CODE_OK, CODE_UNREACHABLE
from ._jit import jit as _jit
from .layout import (SC_A1, SC_ACTUATION, SC_DEMAND, SC_ERROR, SC_JUMPED, SC_MONITOR, SC_TASK, EstimatorState,
                     LoopState)
from .linalg import _dot, is_exact
from .plant import rk4_period
from .step import update_step


@_jit
def native_simulate(plant, ctrl, state, dt, divergence2, log):
    """The loop for the internal RK4 plant (``plant``, a :class:`~.layout.PlantParams`) and a
    fused projected controller with minimum-norm allocation (``ctrl``, a
    :class:`~.layout.ControllerParams`), from ``state`` (a :class:`~.layout.LoopState`),
    writing the rows of ``log`` (a :class:`~.layout.LogArrays`).

    Step by step the same operations as the Python loop, from the same kernels
    (:func:`~.step.update_step`, :func:`~.plant.rk4_period`): the encoders q_a, q_a_dot of
    the plant's active joints, the control step with the estimator, the log, the RK4 period
    with the torque held. The status of each step is the code of ``"ok"``,
    ``"unreachable"``, ``"near-singular"`` or ``"invalid"`` (a non-finite law output: zero
    torque sent) in :data:`projctl.core.status.STATUSES`, decided as
    ``ProjectedController._finish`` decides it.

    Returns (steps done, diverged, the final LoopState, t of the last step).
    """
    q, v, values = state.q, state.qdot, state.values
    qhat, feedforward = state.estimator.qhat, state.estimator.feedforward
    monitor, jumped = state.estimator.monitor, state.estimator.jumped
    p_active = plant.active
    passive = ctrl.law.passive
    pr, pt0, pt1 = plant.sizes.r, plant.sizes.task_start, plant.sizes.task_stop
    steps = log.t.size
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
            return i, True, LoopState(q, v, values, EstimatorState(qhat, feedforward, monitor, jumped)), t_prev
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
         Za) = update_step(ctrl.ev, ctrl.plan, ctrl.sizes, ctrl.law, ctrl.estimator,
                           EstimatorState(qhat, feedforward, monitor, jumped), ctrl.target, q_a, qdot_a, step_dt,
                           ctrl.estimator.dynamic and step_dt > 0.0, t, i)
        qhat = qe
        feedforward = qdot_p
        monitor, jumped = sc[SC_MONITOR], sc[SC_JUMPED] > 0.5
        err = sc[SC_ERROR]
        status = CODE_OK if is_exact(err, sc[SC_DEMAND]) else CODE_UNREACHABLE
        finite = math.isfinite(sc[SC_DEMAND])
        for j in range(n):
            finite = finite and math.isfinite(tau_a[j])
        if not finite:
            tau_a = np.zeros(n)
            status = CODE_INVALID
            err = np.inf
        elif jumped:
            status = CODE_ESTIMATOR_JUMP
        elif (sc[SC_A1] < ctrl.singular_margin or sc[SC_ACTUATION] < ctrl.singular_margin
              or sc[SC_TASK] < ctrl.singular_margin):
            status = CODE_NEAR_SINGULAR
        log.t[i] = t
        log.q[i] = q
        log.qdot[i] = v
        for j in range(passive.size):
            log.qhat_p[i, j] = qe[passive[j]]
        log.tau_a[i] = tau_a
        log.x[i] = values[pt0:pt1]
        log.phi[i] = values[:pr]
        log.x_d[i] = xd
        log.tau_par_norm[i] = math.sqrt(_dot(tau_par, tau_par))
        log.tangential_error[i] = err
        log.status[i] = status
        log.assumption1_margin[i] = sc[SC_A1]
        log.actuation_margin[i] = sc[SC_ACTUATION]
        log.task_margin[i] = sc[SC_TASK]
        if i < steps - 1:
            q, v, values = rk4_period(plant, q, v, tau_a)
    return steps, False, LoopState(q, v, values, EstimatorState(qhat, feedforward, monitor, jumped)), t_prev
