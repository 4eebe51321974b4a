"""Desired motions evaluated in compiled code."""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit as _jit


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
