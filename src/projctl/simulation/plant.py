r"""Plants: what the controller drives. The internal plant integrates the constrained
dynamics of a :class:`Mechanism`; MuJoCo lives in :mod:`projctl.simulation.mujoco_plant`.

A plant holds the true state and offers ``reset(q, qdot)``, ``advance(tau_a, dt)``
(zero-order hold of tau_a over dt [s]) and ``state()``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InputError
from ..mechanism import Mechanism
from .dynamics import constrained_acceleration


@dataclass
class PlantSettings:
    """Integration settings of the internal plant.

    Attributes:
        substeps: RK4 steps per control period.
        adaptive: integrate each period with scipy's RK45 (rtol, atol) instead of RK4.
        alpha, beta: Baumgarte drift stabilisation gains [1/s].
    """

    substeps: int = 1
    adaptive: bool = False
    rtol: float = 1e-8
    atol: float = 1e-10
    alpha: float = 20.0
    beta: float = 20.0


class InternalPlant:
    """The constrained tree of ``mechanism``, integrated with RK4 (or adaptively) between samples."""

    name = "internal"

    def __init__(self, mechanism: Mechanism, settings: PlantSettings | None = None) -> None:
        self.mechanism = mechanism
        self.settings = settings or PlantSettings()
        if self.settings.substeps < 1:
            raise InputError(f"substeps must be >= 1, got {self.settings.substeps}")
        self.q = mechanism.home.copy()
        self.qdot = np.zeros(mechanism.N)
        self._tau = np.zeros(mechanism.N)

    def reset(self, q: np.ndarray, qdot: np.ndarray) -> None:
        self.q = np.array(q, dtype=float)
        self.qdot = np.array(qdot, dtype=float)

    def _f(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        st = self.mechanism.evaluate(q, qdot, tasks=False)
        return constrained_acceleration(st, self._tau, self.settings.alpha, self.settings.beta)

    def advance(self, tau_a: np.ndarray, dt: float) -> None:
        mech = self.mechanism
        self._tau = np.zeros(mech.N)
        self._tau[mech.active] = tau_a
        s = self.settings
        if s.adaptive:
            N = mech.N

            def rhs(_t, y):
                return np.concatenate([y[N:], self._f(y[:N], y[N:])])

            sol = solve_ivp(rhs, (0.0, dt), np.concatenate([self.q, self.qdot]), method="RK45",
                            rtol=s.rtol, atol=s.atol)
            self.q, self.qdot = sol.y[:N, -1].copy(), sol.y[N:, -1].copy()
            return
        h = dt / s.substeps
        q, v = self.q, self.qdot
        for _ in range(s.substeps):
            a1 = self._f(q, v)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = self._f(q2, v2)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = self._f(q3, v3)
            q4, v4 = q + h * v3, v + h * a3
            a4 = self._f(q4, v4)
            q = q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        self.q, self.qdot = q, v

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true tree state (q, q_dot)."""
        return self.q.copy(), self.qdot.copy()

    def sensors(self) -> tuple[np.ndarray, np.ndarray]:
        """The active joints' encoders (exact; see Encoder for quantization and noise)."""
        act = self.mechanism.active
        return self.q[act].copy(), self.qdot[act].copy()
