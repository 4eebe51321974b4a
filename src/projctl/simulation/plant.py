r"""Plants: what the controller drives. The internal plant integrates the constrained
dynamics of a :class:`Mechanism`; MuJoCo lives in :mod:`projctl.simulation.mujoco_plant`.

A plant holds the true state and offers ``reset(q, qdot)``, ``advance(tau_a, dt)``
(zero-order hold of tau_a over dt [s]) and ``state()``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InputError
from ..mechanism import Mechanism, State
from .. import _kernels as _K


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
        self._stage1: State | None = None
        self._values: np.ndarray | None = None  # the frame-map values at (q, qdot), when known

    def reset(self, q: np.ndarray, qdot: np.ndarray) -> None:
        self.q = np.array(q, dtype=float)
        self.qdot = np.array(qdot, dtype=float)
        self._stage1 = None
        self._values = None

    def _f(self, q: np.ndarray, qdot: np.ndarray, state=None) -> np.ndarray:
        """q_dd of the constrained dynamics (Aghili 2005, see dynamics.py), one compiled call."""
        s = self.settings
        if state is None:
            return self.mechanism._constrained_qdd(q, qdot, self._tau, s.alpha, s.beta)
        return _K.constrained_qdd(state.M, state.h, self._tau, state.A, state.Adot_qdot, state.phi, qdot, s.alpha,
                                  s.beta, self.mechanism.rtol)

    def observe(self, task: str) -> tuple[np.ndarray, np.ndarray]:
        """x (of ``task``) and phi at the current state. On the Python path the evaluation
        is reused as the first RK4 stage of the next ``advance``; on the compiled path the
        values come from the placements the last ``advance`` computed at its end."""
        mech = self.mechanism
        ev = mech._native()
        rows = mech._task_rows.get(task)
        if ev is not None and rows is not None:
            val = self._values
            if val is None:
                val = _K.native_values(ev, mech._plan, self.q, len(mech._frames), mech._maps, mech._rows)
                self._values = val
            return val[rows[0] : rows[1]], val[: mech.r]
        st = mech._evaluate(self.q, self.qdot, True)
        self._stage1 = st
        return st.task(task).x, st.phi

    def advance(self, tau_a: np.ndarray, dt: float) -> None:
        mech = self.mechanism
        s = self.settings
        ev = mech._native() if not s.adaptive else None
        if ev is not None and type(tau_a) is np.ndarray and tau_a.dtype == np.float64 and tau_a.shape == (mech.n,):
            # The whole period in one compiled call (4 Pinocchio passes per substep); the
            # kernel places tau_a on the active joints and refuses a non-finite one.
            out = _K.native_rk4(ev, mech._plan, self.q, self.qdot, len(mech._frames), mech._closure_frames,
                                mech._maps, mech._closure_maps, mech._rows, mech.r, tau_a, mech.active, s.alpha,
                                s.beta, mech.rtol, dt / s.substeps, s.substeps)
            if out.size == 0:
                raise InputError("tau_a contains NaN or inf")
            N = mech.N
            self._stage1 = None
            self.q, self.qdot, self._values = out[:N], out[N : 2 * N], out[2 * N :]
            return
        self._tau = np.zeros(mech.N)
        self._tau[mech.active] = tau_a
        if not math.isfinite(self._tau.dot(self._tau)):
            raise InputError("tau_a contains NaN or inf")
        self._values = None
        if s.adaptive:
            N = mech.N

            def rhs(_t, y):
                return np.concatenate([y[N:], self._f(y[:N], y[N:])])

            self._stage1 = None
            sol = solve_ivp(rhs, (0.0, dt), np.concatenate([self.q, self.qdot]), method="RK45",
                            rtol=s.rtol, atol=s.atol)
            self.q, self.qdot = sol.y[:N, -1].copy(), sol.y[N:, -1].copy()
            return
        h = dt / s.substeps
        q, v = self.q, self.qdot
        first = self._stage1
        self._stage1 = None
        for _ in range(s.substeps):
            a1 = self._f(q, v, first)
            first = None
            q2, v2 = _K.rk4_stage(q, v, v, a1, 0.5 * h)
            a2 = self._f(q2, v2)
            q3, v3 = _K.rk4_stage(q, v, v2, a2, 0.5 * h)
            a3 = self._f(q3, v3)
            q4, v4 = _K.rk4_stage(q, v, v3, a3, h)
            a4 = self._f(q4, v4)
            q, v = _K.rk4_final(q, v, v2, v3, v4, a1, a2, a3, a4, h)
        self.q, self.qdot = q, v

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true tree state (q, q_dot)."""
        return self.q.copy(), self.qdot.copy()

    def sensors(self) -> tuple[np.ndarray, np.ndarray]:
        """The active joints' encoders (exact; see Encoder for quantization and noise)."""
        act = self.mechanism.active
        return self.q[act], self.qdot[act]  # (indexing with an array copies)
