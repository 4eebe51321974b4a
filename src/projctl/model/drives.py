r"""What a robot's drives add to its rigid-body model: motor friction and encoder zero offsets.

Both are properties of the real robot, read from its file (``friction:``,
``encoder_offset:``, docs/robot-files.md) and found by identification
(:mod:`projctl.identification`):

* :class:`MotorFriction`: the torque a motor loses in its own bearing and gearbox, per motor,

      tau_f,i(qdot_a) = b_i qdot_a,i + c_i tanh(qdot_a,i / v_s)   [N m] (N for a prismatic motor),

  b_i the viscous coefficient [N m s/rad], c_i the Coulomb level [N m], v_s the smoothing
  velocity [rad/s] (the same law as the internal plant's joint friction). A controller adds
  tau_f to the torque it sends, so that the joint receives the torque the law asked for.
* the encoder offsets o [rad] (m): an encoder reads ``reading = q_a + o``; a controller
  subtracts o from every reading before it uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.validation import as_number
from ..errors import InputError

DEFAULT_SMOOTHING = 1e-2
"""The smoothing velocity v_s of the Coulomb law [rad/s] (the internal plant's default)."""


@dataclass(frozen=True)
class MotorFriction:
    """Viscous and Coulomb friction of each motor: tau_f = b qdot + c tanh(qdot / v_s).

    Attributes:
        viscous: b, one per motor [N m s/rad], >= 0.
        coulomb: c, one per motor [N m], >= 0.
        velocity: v_s, the smoothing velocity [rad/s], > 0.
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    velocity: float = DEFAULT_SMOOTHING

    @classmethod
    def checked(cls, viscous, coulomb, n: int, velocity: float = DEFAULT_SMOOTHING) -> MotorFriction:
        """The friction of n motors; each of ``viscous`` and ``coulomb`` a scalar or n values, finite and >= 0."""
        out = []
        for name, value in (("viscous", viscous), ("coulomb", coulomb)):
            try:
                v = np.atleast_1d(np.asarray(value, dtype=float))
            except (TypeError, ValueError) as exc:
                raise InputError(f"friction {name} must be numbers, got {value!r}") from exc
            if v.ndim != 1 or v.size not in (1, n):
                raise InputError(f"friction {name} must be a scalar or one value per motor ({n}), got {v.size}")
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise InputError(f"friction {name} must be finite and >= 0, got {v.tolist()}")
            out.append(np.broadcast_to(v, (n,)).copy())
        velocity = as_number("friction velocity", velocity, positive=True)
        return cls(out[0], out[1], velocity)

    @property
    def n(self) -> int:
        return int(self.viscous.size)

    def torque(self, qdot_a: np.ndarray) -> np.ndarray:
        """tau_f(qdot_a) [N m]: what the motors lose at these velocities [rad/s]."""
        return self.viscous * qdot_a + self.coulomb * np.tanh(qdot_a / self.velocity)

    def columns(self, qdot_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The friction law's regressor: (qdot_a, tanh(qdot_a / v_s)), so that tau_f,i = b_i
        col_v,i + c_i col_c,i (each of qdot_a's shape)."""
        return np.asarray(qdot_a, dtype=float), np.tanh(np.asarray(qdot_a, dtype=float) / self.velocity)
