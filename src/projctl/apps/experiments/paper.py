"""The setup of the paper's experiment (section VI), shared by its runs and its figures:
the path, the set point, the gains and the limits of the reconstruction (docs/reproduction.md)."""

from __future__ import annotations

import numpy as np

from ...control.trajectory import Sinusoid

TORQUE_LIMIT = 3.2  # [N m], docs/reproduction.md
SETPOINT = (-0.10, 0.12)  # [m]
ESTIMATOR_OFFSET = np.deg2rad(5.0)
KP, KD = 480.0, 45.0
SETPOINT_KP, SETPOINT_KD = 150.0, 60.0  # [N/m], [N s/m]: well damped, peak torque under 3.2 N m
SETTLE_THRESHOLD = 1e-4  # [rad]


def desired_path() -> Sinusoid:
    """x_d(t) = (-0.075 + 0.225 sin(pi t + pi/9), 0.12) [m]."""
    return Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)


def nonredundant_instants(duration: float) -> np.ndarray:
    """Times [s] where the path reaches x_A = 0.15 m, i.e. q1 = q4 = 0 (t = 7/18 + 2 k)."""
    ts = 7.0 / 18.0 + 2.0 * np.arange(0, int(duration // 2) + 2)
    return ts[ts <= duration]
