"""The SO(3) logarithm and its derivatives (Pinocchio's log3, Jlog3, Hlog3), re-expressed so that
compiled code can call them; tested against Pinocchio."""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit as _jit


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
