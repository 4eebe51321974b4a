r"""The preload's sign pattern over time: which sign each motor keeps, from when.

The ``preload`` allocation (:mod:`projctl.core.allocation`) keeps sigma_i tau_a,i >= tau_min,i.
On a path where one pattern sigma cannot be kept throughout (a motor whose torque the
internal motion cannot move crosses zero), the pattern changes at chosen instants: each
change of sigma_i is one planned zero crossing of motor i, made in one control step (the
internal torque is free, so the torque jumps across the band instead of drifting through
it). :func:`projctl.simulation.backlash.plan_preload` chooses the instants.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from ..core.allocation import Preload
from ..core.validation import as_1d
from ..errors import InputError


@dataclass(frozen=True)
class PreloadSchedule:
    """Sign patterns by time.

    Attributes:
        starts: the time [s] from which each pattern applies, increasing; the first pattern
            also applies before its start.
        preloads: one :class:`~projctl.core.allocation.Preload` per start (signs and floor).
    """

    starts: tuple[float, ...]
    preloads: tuple[Preload, ...]

    @classmethod
    def checked(cls, starts: object, signs: object, floor: object, n: int,
                limit: np.ndarray | None = None) -> PreloadSchedule:
        """A validated schedule: ``starts`` (K times [s]), ``signs`` (K x n of +1 / -1), ``floor``
        [N m] (a scalar or one per motor, the same for every pattern)."""
        t = as_1d("preload schedule starts", starts)
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError(f"preload schedule starts must be finite, increasing times [s], got {t.tolist()}")
        S = np.asarray(signs, dtype=float) if not isinstance(signs, str) else np.zeros(0)
        if S.ndim != 2 or S.shape != (t.size, n):
            raise InputError(f"preload schedule signs must be {t.size} x {n} (one pattern per start), got shape "
                             f"{S.shape}")
        return cls(tuple(float(v) for v in t), tuple(Preload.checked(row, floor, n, limit) for row in S))

    @classmethod
    def constant(cls, preload: Preload) -> PreloadSchedule:
        """One pattern for all time."""
        return cls((0.0,), (preload,))

    def at(self, t: float) -> Preload:
        """The pattern in force at time t [s]."""
        return self.preloads[max(bisect.bisect_right(self.starts, t) - 1, 0)]

    @property
    def signs(self) -> np.ndarray:
        """The patterns, K x n."""
        return np.array([p.signs for p in self.preloads])

    @property
    def switches(self) -> np.ndarray:
        """The planned zero crossings of each motor: its sign changes between patterns."""
        S = self.signs
        return np.count_nonzero(S[1:] != S[:-1], axis=0)
