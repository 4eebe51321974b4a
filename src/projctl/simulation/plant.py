r"""Plants: what the controller drives. The internal plant integrates the constrained
dynamics of a :class:`Mechanism`; MuJoCo lives in :mod:`projctl.simulation.mujoco_plant`.

A plant holds the true state and offers ``reset(q, qdot)``, ``advance(tau_a, dt)``
(zero-order hold of tau_a over dt [s]) and ``state()``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .. import _core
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
        viscous: joint viscous friction b [N m s/rad] (N m s per m for a prismatic joint), a
            scalar for every joint or one per coordinate; plant-only (the controller's model has none).
        coulomb: joint Coulomb friction c [N m] (N), a scalar or one per coordinate, smoothed:
            tau_f = -b q_dot - c tanh(q_dot / coulomb_velocity), added at every integration stage.
        coulomb_velocity: the smoothing velocity of the Coulomb law [rad/s].
    """

    substeps: int = 1
    adaptive: bool = False
    rtol: float = 1e-8
    atol: float = 1e-10
    alpha: float = 20.0
    beta: float = 20.0
    viscous: float | tuple[float, ...] = 0.0
    coulomb: float | tuple[float, ...] = 0.0
    coulomb_velocity: float = 1e-2

    def __post_init__(self) -> None:
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, numbers.Integral) or self.substeps < 1:
            raise InputError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        for name in ("rtol", "atol"):
            as_number(name, getattr(self, name), positive=True)
        for name in ("alpha", "beta"):
            as_number(name, getattr(self, name), nonnegative=True)
        as_number("coulomb_velocity", self.coulomb_velocity, positive=True)
        for name in ("viscous", "coulomb"):
            values = np.atleast_1d(np.asarray(getattr(self, name), dtype=float)) if not isinstance(
                getattr(self, name), str) else np.array([np.nan])
            if values.ndim != 1 or not np.all(np.isfinite(values)) or np.any(values < 0):
                raise InputError(f"{name} friction must be finite and >= 0 (a scalar or one per coordinate), got "
                                 f"{getattr(self, name)!r}")

    def friction(self, N: int) -> tuple[np.ndarray, np.ndarray]:
        """(viscous, coulomb) per coordinate for a tree of N coordinates."""
        out = []
        for name in ("viscous", "coulomb"):
            v = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if v.size not in (1, N):
                raise InputError(f"{name} friction has {v.size} entries for {N} coordinates: give one or {N}")
            out.append(np.broadcast_to(v, (N,)).copy())
        return out[0], out[1]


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
        self.values: np.ndarray | None = None
        """The frame-map values at (q, q_dot) when the compiled period computed them, else None."""
        self._core: _core.Plant | None = None
        self._core_key: tuple = ()
        self._friction_key: tuple | None = None
        self._friction: tuple[np.ndarray, np.ndarray] | None = None
        self._motor_friction = None  # the mechanism's motor friction that _friction holds

    def reset(self, q: np.ndarray, qdot: np.ndarray) -> None:
        self.set_state(np.array(q, dtype=float), np.array(qdot, dtype=float), None)

    def set_state(self, q: np.ndarray, qdot: np.ndarray, values: np.ndarray | None) -> None:
        """Take (q, q_dot) [rad], [rad/s] and, when known, the frame-map values there."""
        self.q, self.qdot, self.values = q, qdot, values

    def compiled(self, dt: float) -> _core.Plant | None:
        """The compiled RK4 period for a control period dt [s] (``projctl._core.Plant``), or
        None with adaptive integration."""
        s = self.settings
        if s.adaptive:
            return None
        friction = self.friction()
        key = (dt, s.alpha, s.beta, s.substeps, self._friction_key)
        if self._core is None or self._core_key != key:
            mech = self.mechanism
            self._core = _core.Plant(mech.evaluator.core, mech.active.tolist(), float(s.alpha), float(s.beta),
                                     mech.rtol, dt / s.substeps, int(s.substeps))
            if friction is not None:
                self._core.set_friction(friction[0], friction[1], float(s.coulomb_velocity))
            self._core_key = key
        return self._core

    def qdd(self, q: np.ndarray, qdot: np.ndarray, state: State | None = None) -> np.ndarray:
        """q_dd of the constrained dynamics (:mod:`.dynamics`) under the held torque, one compiled call."""
        s = self.settings
        tau = self._tau
        friction = self.friction()
        if friction is not None:
            tau = tau - friction[0] * qdot - friction[1] * np.tanh(qdot / s.coulomb_velocity)
        if state is None:
            return self.mechanism.evaluator.qdd(q, qdot, tau, s.alpha, s.beta)
        return _core.constrained_qdd(state.M, state.h, tau, state.A, state.Adot_qdot, state.phi, qdot,
                                     float(s.alpha), float(s.beta), self.mechanism.rtol)

    def friction(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The (viscous, coulomb) friction per coordinate: the settings', plus the mechanism's
        motor friction (``mechanism.friction``, the robot as it is) on the motors' coordinates
        (with the settings' smoothing velocity); None without friction. Remade only when the
        settings' values change (this is read at every period)."""
        s = self.settings
        key = (s.viscous, s.coulomb, s.coulomb_velocity)
        try:
            same = key == self._friction_key and self.mechanism.friction is self._motor_friction
        except ValueError:  # arrays set in place of the documented floats or tuples
            same = False
        if not same:
            self._motor_friction = self.mechanism.friction
            viscous, coulomb = s.friction(self.mechanism.N)
            motors = self.mechanism.friction
            if motors is not None:
                viscous[self.mechanism.active] += motors.viscous
                coulomb[self.mechanism.active] += motors.coulomb
            self._friction = (viscous, coulomb) if (viscous.any() or coulomb.any()) else None
            self._friction_key = tuple(tuple(np.ravel(v).tolist()) if np.ndim(v) else v for v in key)
        return self._friction

    def hold(self, tau_a: np.ndarray) -> None:
        """Hold the motor torques tau_a [N m] (placed on the active joints)."""
        self._tau = np.zeros(self.mechanism.N)
        self._tau[self.mechanism.active] = tau_a

    def observe(self, task: str) -> tuple[np.ndarray, np.ndarray]:
        """x (of ``task``) and phi at the current state: from the placements the last compiled
        ``advance`` computed at its end where it did, for a task of the plant's mechanism; else
        from an evaluation."""
        mech = self.mechanism
        slot = mech.plan.tasks.get(task)
        if slot is not None:
            val = self.values
            if val is None:
                val = mech.evaluator.values(self.q)
                self.values = val
            return val[slot.start : slot.stop], val[: mech.r]
        st = mech.evaluate(self.q, self.qdot, True)
        return st.task(task).x, st.phi

    def advance(self, tau_a: np.ndarray, dt: float) -> None:
        mech = self.mechanism
        s = self.settings
        tau_a = np.asarray(tau_a, dtype=float)
        if tau_a.shape != (mech.n,):
            raise InputError(f"tau_a must have the motors' length {mech.n}, got shape {tau_a.shape}")
        if not math.isfinite(tau_a.dot(tau_a)):
            raise InputError("tau_a contains NaN or inf")
        plant = self.compiled(dt)
        if plant is not None:
            # The whole period in one compiled call (4 Pinocchio passes per substep).
            out = plant.period(self.q, self.qdot, tau_a)
            N = mech.N
            self.set_state(out[:N], out[N : 2 * N], out[2 * N :])
            return
        self.hold(tau_a)
        self.values = None
        N = mech.N

        def rhs(_t, y):
            return np.concatenate([y[N:], self.qdd(y[:N], y[N:])])

        sol = solve_ivp(rhs, (0.0, dt), np.concatenate([self.q, self.qdot]), method="RK45", rtol=s.rtol, atol=s.atol)
        self.q, self.qdot = sol.y[:N, -1].copy(), sol.y[N:, -1].copy()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true tree state (q, q_dot)."""
        return self.q.copy(), self.qdot.copy()

    def sensors(self) -> tuple[np.ndarray, np.ndarray]:
        """The active joints' encoders (exact; see Encoder for quantization and noise)."""
        act = self.mechanism.active
        return self.q[act], self.qdot[act]  # (indexing with an array copies)
