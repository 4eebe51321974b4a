r"""A controller composed of small objects: a law and an allocation.

``TrackingController(mech, traj, law=Consistent(Kp=480, Kd=45), allocation=Bounded(3.2))``
is the same controller as ``TrackingController(mech, traj, 480, 45, law="consistent",
allocation="bounded", torque_limit=3.2)``; the strings stay accepted. Each object carries
what its law or allocation reads, so that a setting cannot be given to one that would ignore
it.

Laws (docs/theory.md):

* :class:`Consistent`: the constraint-consistent form of (18), gains K_P [1/s^2], K_D [1/s]
  and the damping of its inverse of Lambda P (0: exact);
* :class:`Paper`: eq. (18) as printed.

Allocations (docs/redundancy.md), limits tau_max [N m] per motor or one for all:

* :class:`MinNorm`: eq. (15), tau_a = P1^+ tau_par (clipped, status "clipped", where a limit
  is given and exceeded);
* :class:`Bounded`: eq. (16), min ||tau_a||^2 within the limits;
* :class:`MinMax`: min max_i |tau_a,i| / tau_max,i, then the least norm at that level;
* :class:`Weighted`: min (tau_a - xi)^T W (tau_a - xi), W = diag(w) [1/(N m)^2];
* :class:`Preloaded`: the same with sigma_i tau_a,i >= tau_min,i (backlash avoidance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import InputError


@dataclass(frozen=True)
class Consistent:
    """The constraint-consistent tracking law (exact whenever Lambda P has full row rank)."""

    Kp: Any = 480.0
    Kd: Any = 45.0
    damping: float = 0.0

    name = "consistent"


@dataclass(frozen=True)
class Paper:
    """Eq. (18) as printed, with the xdd_d its bracket omits restored (docs/theory.md)."""

    Kp: Any = 480.0
    Kd: Any = 45.0

    name = "paper"


@dataclass(frozen=True)
class MinNorm:
    """Eq. (15); ``limit`` [N m] clips (None: the mechanism's limits, if any)."""

    limit: Any = None
    internal: Any = None

    name = "min-norm"


@dataclass(frozen=True)
class Bounded:
    """Eq. (16) within ``limit`` [N m] (None: the mechanism's limits)."""

    limit: Any = None
    internal: Any = None

    name = "bounded"


@dataclass(frozen=True)
class MinMax:
    """The least largest load ratio max_i |tau_a,i| / tau_max,i within ``limit`` [N m]."""

    limit: Any = None

    name = "min-max"


@dataclass(frozen=True)
class Weighted:
    """The load shared by the weights w [1/(N m)^2] (one per motor), within ``limit``."""

    weights: Any
    limit: Any = None
    internal: Any = None

    name = "weighted"


@dataclass(frozen=True)
class Preloaded:
    """Every motor keeps the sign ``signs`` (+1 or -1) and a magnitude of at least ``floor``
    [N m] within ``limit`` [N m]; ``weights`` as :class:`Weighted`. ``signs`` may also be a
    :class:`~projctl.control.preload.PreloadSchedule` (``floor`` then None)."""

    signs: Any
    floor: Any = None
    limit: Any = None
    weights: Any = None

    name = "preload"


LAW_TYPES = (Consistent, Paper)
ALLOCATION_TYPES = (MinNorm, Bounded, MinMax, Weighted, Preloaded)


def allocation_keywords(allocation: object) -> dict[str, Any]:
    """The controller's keyword arguments of an allocation object (its name, limit, weights,
    preload and internal preload)."""
    if not isinstance(allocation, ALLOCATION_TYPES):
        raise InputError(f"allocation must be a name or one of MinNorm, Bounded, MinMax, Weighted, Preloaded; got "
                         f"{type(allocation).__name__}")
    out: dict[str, Any] = {"allocation": allocation.name, "torque_limit": allocation.limit}
    if isinstance(allocation, (MinNorm, Bounded, Weighted)):
        out["internal_preload"] = allocation.internal
    if isinstance(allocation, (Weighted, Preloaded)):
        out["weights"] = allocation.weights
    if isinstance(allocation, Preloaded):
        from .preload import PreloadSchedule

        out["preload"] = allocation.signs if isinstance(allocation.signs, PreloadSchedule) else (
            allocation.signs, allocation.floor)
    return out
