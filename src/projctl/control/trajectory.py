"""Desired task trajectories: any callable t -> (x_d, xd_dot, xdd_d) works; these are conveniences."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .. import _kernels as _K
from .._validation import as_vector


class Trajectory(Protocol):
    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class Sinusoid:
    """x_d(t) = center + amplitude * sin(omega t + phase), per component ([m], [rad/s], [rad])."""

    center: npt.ArrayLike
    amplitude: npt.ArrayLike
    omega: npt.ArrayLike
    phase: npt.ArrayLike

    def __post_init__(self) -> None:
        c = as_vector("center", np.atleast_1d(self.center))
        k = c.size
        for name in ("amplitude", "omega", "phase"):
            v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (k,)).copy()
            object.__setattr__(self, name, as_vector(name, v, k))
        object.__setattr__(self, "center", c)

    def __call__(self, t: float):
        return _K.sinusoid(self.center, self.amplitude, self.omega, self.phase, float(t))


@dataclass(frozen=True)
class Constant:
    """A set point x_d, with zero velocity and acceleration."""

    x: npt.ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", as_vector("x", np.atleast_1d(self.x)))

    def __call__(self, t: float):
        x = np.asarray(self.x)
        z = np.zeros_like(x)
        return x.copy(), z, z.copy()


@dataclass(frozen=True)
class MinimumJerk:
    """A rest-to-rest minimum-jerk move from x0 to x1 in ``duration`` [s], then holding x1."""

    x0: npt.ArrayLike
    x1: npt.ArrayLike
    duration: float

    def __call__(self, t: float):
        x0, x1 = np.asarray(self.x0, float), np.asarray(self.x1, float)
        s = min(max(t / self.duration, 0.0), 1.0)
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.duration if 0 < s < 1 else 0.0
        ddp = (60 * s - 180 * s**2 + 120 * s**3) / self.duration**2 if 0 < s < 1 else 0.0
        d = x1 - x0
        return x0 + p * d, dp * d, ddp * d
