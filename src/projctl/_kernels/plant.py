"""The internal plant's control period in compiled code: RK4 of the constrained dynamics,
the motor torques held (zero-order hold)."""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit as _jit
from .dynamics import rk4_final, rk4_stage
from .evaluator import native_qdd, native_values
from .linalg import _put


@_jit
def native_rk4(plant, q, v, tau_a):
    """``plant.substeps`` classical RK4 steps of length ``plant.h`` [s] of the plant (a
    :class:`~.layout.PlantParams`), the motor torques tau_a held on ``plant.active``.

    Returns [q; q_dot; the values of all frame maps at the final q] in one array (the
    values are what the loop logs next: x and phi, from one placements pass), or an
    empty array if tau_a is not finite."""
    for i in range(plant.active.size):
        if not math.isfinite(tau_a[i]):
            return np.empty(0)
    q, v, values = rk4_period(plant, q, v, tau_a)
    N = q.size
    out = np.empty(2 * N + values.size)
    i = _put(out, 0, q)
    i = _put(out, i, v)
    _put(out, i, values)
    return out


@_jit
def rk4_period(plant, q, v, tau_a):
    """The body of :func:`native_rk4`: (q, q_dot, frame-map values) at the end of the period."""
    ev, plan, sizes, h = plant.ev, plant.plan, plant.sizes, plant.h
    cf, cm, r = sizes.closure_frames, sizes.closure_maps, sizes.r
    alpha, beta, rtol = plant.alpha, plant.beta, plant.rtol
    tau = np.zeros(q.size)
    for i in range(plant.active.size):
        tau[plant.active[i]] = tau_a[i]
    for _ in range(plant.substeps):
        a1 = native_qdd(ev, plan, q, v, cf, cm, r, tau, alpha, beta, rtol)
        q2, v2 = rk4_stage(q, v, v, a1, 0.5 * h)
        a2 = native_qdd(ev, plan, q2, v2, cf, cm, r, tau, alpha, beta, rtol)
        q3, v3 = rk4_stage(q, v, v2, a2, 0.5 * h)
        a3 = native_qdd(ev, plan, q3, v3, cf, cm, r, tau, alpha, beta, rtol)
        q4, v4 = rk4_stage(q, v, v3, a3, h)
        a4 = native_qdd(ev, plan, q4, v4, cf, cm, r, tau, alpha, beta, rtol)
        q, v = rk4_final(q, v, v2, v3, v4, a1, a2, a3, a4, h)
    return q, v, native_values(ev, plan, q, sizes.frames, sizes.maps, sizes.rows)
