"""Desired task motions: the :class:`Trajectory` protocol and the library's trajectories.

Any callable ``t -> (x_d, xd_dot, xdd_d)`` is a trajectory. One that also has a method
``compiled()`` returning a :class:`~projctl._kernels.layout.Target` (or None) is evaluated
inside the compiled step and the compiled loop; :func:`sine_target` and
:func:`explicit_target` build the forms the kernels know. A trajectory without a compiled
form still reaches the compiled loop of :func:`projctl.simulation.simulate`: it is sampled
once at the control instants before the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from .._kernels import targets as _targets
from .._kernels.layout import Target, explicit_target, sine_target
from ..core.validation import as_1d, as_number, as_vector

__all__ = ["Constant", "MinimumJerk", "Sinusoid", "Target", "Trajectory", "explicit_target", "sine_target"]


@runtime_checkable
class Trajectory(Protocol):
    """x_d, xd_dot, xdd_d [m or rad, /s, /s^2] at time t [s]; optionally ``compiled() -> Target | None``."""

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class Sinusoid:
    """x_d(t) = center + amplitude * sin(omega t + phase), per component ([m], [rad/s], [rad])."""

    center: npt.ArrayLike
    amplitude: npt.ArrayLike
    omega: npt.ArrayLike
    phase: npt.ArrayLike

    def __post_init__(self) -> None:
        c = as_1d("center", self.center)
        k = c.size
        for name in ("amplitude", "omega", "phase"):
            try:
                v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (k,)).copy()
            except (TypeError, ValueError) as exc:
                raise_input(name, k, exc)
            object.__setattr__(self, name, as_vector(name, v, k))
        object.__setattr__(self, "center", c)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # The kernel the compiled step evaluates: the same numbers on every path.
        return _targets.sinusoid(self.center, self.amplitude, self.omega, self.phase, float(t))

    def compiled(self) -> Target:
        return sine_target(self.center, self.amplitude, self.omega, self.phase)  # type: ignore[arg-type]


def raise_input(name: str, k: int, exc: Exception) -> None:
    from ..errors import InputError

    raise InputError(f"{name} must be a number or a vector of length {k}") from exc


@dataclass(frozen=True)
class Constant:
    """A set point x_d, with zero velocity and acceleration."""

    x: npt.ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", as_1d("x", self.x))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(self.x)
        z = np.zeros_like(x)
        return x.copy(), z, z.copy()

    def compiled(self) -> Target:
        x = np.asarray(self.x, dtype=float)
        return explicit_target(x, np.zeros_like(x), np.zeros_like(x))


@dataclass(frozen=True)
class MinimumJerk:
    """A rest-to-rest minimum-jerk move from x0 to x1 in ``duration`` [s], then holding x1."""

    x0: npt.ArrayLike
    x1: npt.ArrayLike
    duration: float

    def __post_init__(self) -> None:
        x0 = as_1d("x0", self.x0)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "x1", as_1d("x1", self.x1, x0.size))
        object.__setattr__(self, "duration", as_number("duration", self.duration, positive=True))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = as_number("t", t)
        x0, x1 = np.asarray(self.x0, float), np.asarray(self.x1, float)
        s = min(max(t / self.duration, 0.0), 1.0)
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.duration if 0 < s < 1 else 0.0
        ddp = (60 * s - 180 * s**2 + 120 * s**3) / self.duration**2 if 0 < s < 1 else 0.0
        d = x1 - x0
        return x0 + p * d, dp * d, ddp * d
