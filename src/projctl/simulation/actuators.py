r"""The motors and drives between a controller and its plant: what a real actuator adds.

:class:`Actuators` is a transmission for :func:`projctl.simulation.loop.simulate`
(``transmission=``): the plant receives, for the command tau_k of step k,

    tau_applied,k = (1 + kappa) .* tau_{k - delay} + w_k,     w_k ~ N(0, sigma^2) per motor,

kappa the relative error of each motor's torque constant, ``delay`` whole control periods
of latency (zero torque before the first command arrives), w_k white torque noise [N m].
The controller knows none of it.
"""

from __future__ import annotations

import collections
import numbers
from dataclasses import dataclass, field

import numpy as np

from ..core.validation import as_number
from ..errors import InputError


@dataclass
class Actuators:
    """Torque-constant error, latency and torque noise of the motors (see the module docstring).

    Attributes:
        torque_constant_error: kappa, relative, a scalar or one per motor (0.05: 5 % too strong).
        delay: whole control periods between a command and its application (an integer >= 0).
        torque_noise: sigma [N m], white noise added to each applied torque.
        seed: the noise's seed (each run restarts it).
    """

    torque_constant_error: float | tuple[float, ...] = 0.0
    delay: int = 0
    torque_noise: float = 0.0
    seed: int = 0
    _queue: collections.deque = field(init=False, repr=False, default_factory=collections.deque)

    def __post_init__(self) -> None:
        if isinstance(self.delay, bool) or not isinstance(self.delay, numbers.Integral) or self.delay < 0:
            raise InputError(f"actuator delay must be a whole number of control periods >= 0, got {self.delay!r}")
        self.torque_noise = as_number("actuator torque_noise", self.torque_noise, nonnegative=True)
        kappa = np.atleast_1d(np.asarray(self.torque_constant_error, dtype=float)) if not isinstance(
            self.torque_constant_error, str) else np.array([np.nan])
        if kappa.ndim != 1 or not np.all(np.isfinite(kappa)) or np.any(kappa <= -1.0):
            raise InputError(f"torque_constant_error must be finite and > -1 (a scalar or one per motor), got "
                             f"{self.torque_constant_error!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral):
            raise InputError(f"actuator seed must be an integer, got {self.seed!r}")
        self._rng: np.random.Generator = np.random.default_rng(self.seed)
        self._gain: np.ndarray = 1.0 + kappa

    def reset(self, n: int) -> None:
        """Start a run of n motors: an empty delay line, the noise restarted."""
        if self._gain.size not in (1, n):
            raise InputError(f"torque_constant_error has {self._gain.size} entries for {n} motors: give one or {n}")
        self._queue = collections.deque(np.zeros(n) for _ in range(self.delay))
        self._rng = np.random.default_rng(self.seed)

    def apply(self, tau: np.ndarray) -> np.ndarray:
        """The torque [N m] the plant receives this period for the command ``tau`` [N m]."""
        self._queue.append(np.array(tau, dtype=float))
        out = self._gain * self._queue.popleft()
        if self.torque_noise:
            out = out + self._rng.normal(0.0, self.torque_noise, out.size)
        return out
