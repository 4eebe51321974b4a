r"""Plants: what the controller drives. The internal plant integrates the constrained
dynamics of a :class:`Mechanism`; MuJoCo lives in :mod:`projctl.simulation.mujoco_plant`.

A plant holds the true state and offers ``reset(q, qdot)``, ``advance(tau_a, dt)``
(zero-order hold of tau_a over dt [s]) and ``state()``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .._kernels import dynamics as _dynamics
from .._kernels import plant as _plant
from .._kernels._jit import contiguous as _c
from .._kernels._jit import entry_point
from .._kernels.layout import PlantParams
from ..core.validation import as_number
from ..errors import InputError
from ..model.mechanism import Mechanism
from ..model.state import State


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

    def __post_init__(self) -> None:
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, numbers.Integral) or self.substeps < 1:
            raise InputError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        for name in ("rtol", "atol"):
            as_number(name, getattr(self, name), positive=True)
        for name in ("alpha", "beta"):
            as_number(name, getattr(self, name), nonnegative=True)


class InternalPlant:
    """The constrained tree of ``mechanism``, integrated with RK4 (or adaptively) between samples."""

    name = "internal"

    def __init__(self, mechanism: Mechanism, settings: PlantSettings | None = None) -> None:
        self.mechanism = mechanism
        if settings is not None and not isinstance(settings, PlantSettings):
            raise InputError(f"settings must be a PlantSettings, got {type(settings).__name__}")
        self.settings = settings or PlantSettings()
        self.settings.__post_init__()  # (its fields may have been changed since it was made)
        self.q = mechanism.home.copy()
        self.qdot = np.zeros(mechanism.N)
        self._tau = np.zeros(mechanism.N)
        self._stage1: State | None = None
        self.values: np.ndarray | None = None
        """The frame-map values at (q, q_dot) when the compiled period computed them, else None."""
        self._params: PlantParams | None = None
        self._params_key: tuple = ()
        self._rk4: Callable[..., np.ndarray] | None = None

    def reset(self, q: np.ndarray, qdot: np.ndarray) -> None:
        self.set_state(np.array(q, dtype=float), np.array(qdot, dtype=float), None)

    def set_state(self, q: np.ndarray, qdot: np.ndarray, values: np.ndarray | None) -> None:
        """Take (q, q_dot) [rad], [rad/s] and, when known, the frame-map values there."""
        self.q, self.qdot, self.values = q, qdot, values
        self._stage1 = None

    def params(self, dt: float, task: str | None = None) -> PlantParams | None:
        """The plant as the compiled kernels take it, for a control period dt [s] (and the rows
        of ``task`` in its frame-map values); None where the compiled period does not apply
        (adaptive integration, or the bindings evaluator)."""
        key = (dt, task, self.settings.alpha, self.settings.beta, self.settings.substeps)
        if self._params is None or self._params_key != key:
            mech, s = self.mechanism, self.settings
            handle = mech.evaluator.handle
            if s.adaptive or handle is None:
                return None
            self._params = PlantParams(handle, mech.plan.kernel, mech.plan.sizes(task), mech.active, float(s.alpha),
                                       float(s.beta), mech.rtol, dt / s.substeps, int(s.substeps))
            self._params_key = key
        return self._params

    def qdd(self, q: np.ndarray, qdot: np.ndarray, state: State | None = None) -> np.ndarray:
        """q_dd of the constrained dynamics (:mod:`.dynamics`) under the held torque, one compiled call."""
        s = self.settings
        if state is None:
            return self.mechanism.evaluator.qdd(q, qdot, self._tau, s.alpha, s.beta)
        return _dynamics.constrained_qdd(state.M, state.h, self._tau, state.A, state.Adot_qdot, state.phi, qdot,
                                         s.alpha, s.beta, self.mechanism.rtol)

    def hold(self, tau_a: np.ndarray) -> None:
        """Hold the motor torques tau_a [N m] (placed on the active joints)."""
        self._tau = np.zeros(self.mechanism.N)
        self._tau[self.mechanism.active] = tau_a

    def observe(self, task: str) -> tuple[np.ndarray, np.ndarray]:
        """x (of ``task``) and phi at the current state. On the Python path the evaluation
        is reused as the first RK4 stage of the next ``advance``; on the compiled path the
        values come from the placements the last ``advance`` computed at its end."""
        mech = self.mechanism
        ev = mech.evaluator
        slot = mech.plan.tasks.get(task)
        if ev.handle is not None and slot is not None:
            val = self.values
            if val is None:
                val = ev.values(self.q)
                self.values = val
            return val[slot.start : slot.stop], val[: mech.r]
        st = mech.evaluate(self.q, self.qdot, True)
        self._stage1 = st
        return st.task(task).x, st.phi

    def advance(self, tau_a: np.ndarray, dt: float) -> None:
        mech = self.mechanism
        s = self.settings
        params = self.params(dt)
        if params is not None and type(tau_a) is np.ndarray and tau_a.dtype == np.float64 and tau_a.shape == (mech.n,):
            # The whole period in one compiled call (4 Pinocchio passes per substep); the
            # kernel places tau_a on the active joints and refuses a non-finite one.
            if self._rk4 is None:  # (the entry depends on the arguments' types only)
                self._rk4 = entry_point(_plant.native_rk4, params, _c(self.q), _c(self.qdot), _c(tau_a))
            out = self._rk4(params, _c(self.q), _c(self.qdot), _c(tau_a))
            if out.size == 0:
                raise InputError("tau_a contains NaN or inf")
            N = mech.N
            self.set_state(out[:N], out[N : 2 * N], out[2 * N :])
            return
        self.hold(tau_a)
        if not math.isfinite(self._tau.dot(self._tau)):
            raise InputError("tau_a contains NaN or inf")
        self.values = None
        if s.adaptive:
            N = mech.N

            def rhs(_t, y):
                return np.concatenate([y[N:], self.qdd(y[:N], y[N:])])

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
            a1 = self.qdd(q, v, first)
            first = None
            q2, v2 = _dynamics.rk4_stage(q, v, v, a1, 0.5 * h)
            a2 = self.qdd(q2, v2)
            q3, v3 = _dynamics.rk4_stage(q, v, v2, a2, 0.5 * h)
            a3 = self.qdd(q3, v3)
            q4, v4 = _dynamics.rk4_stage(q, v, v3, a3, h)
            a4 = self.qdd(q4, v4)
            q, v = _dynamics.rk4_final(q, v, v2, v3, v4, a1, a2, a3, a4, h)
        self.q, self.qdot = q, v

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true tree state (q, q_dot)."""
        return self.q.copy(), self.qdot.copy()

    def sensors(self) -> tuple[np.ndarray, np.ndarray]:
        """The active joints' encoders (exact; see Encoder for quantization and noise)."""
        act = self.mechanism.active
        return self.q[act], self.qdot[act]  # (indexing with an array copies)
