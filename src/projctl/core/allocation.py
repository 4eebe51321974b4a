r"""Actuator-torque allocation: from a tangential torque tau_par to motor torques tau_a.

Every tau_a with P1 tau_a = P tau_par produces the same motion; in the null-space
basis Z of A (P = Z Z^T, P1 = Z Z_a^T) that equality reads

    Z_a^T tau_a = b,   b = Z^T tau_par   (d equations in n unknowns),

which this module writes, with the thin SVD Z_a = U S V^T, as the well-conditioned
``U^T tau_a = S^-1 V^T b``. The set of solutions is tau_a(min-norm) + null(P1), of
dimension n - d (the actuation redundancy).

Methods
-------
* ``min-norm``: eq. (15), tau_a = P1^+ tau_par. With limits it is saturated
  element-wise (status ``"clipped"`` when that happens): the naive baseline.
* ``bounded``: eq. (16), min ||tau_a||^2 s.t. P1 tau_a = tau_par, |tau_a| <= tau_max,
  a QP. When the
  demand is infeasible, a second stage finds the bounded torque with the smallest
  tangential error ||P1 tau_a - P tau_par|| and, among those, the smallest norm.
* ``min-max``: min max_i |tau_a,i| / tau_max,i s.t. P1 tau_a = tau_par (weights 1
  without limits), then the smallest norm at that level. It spreads the load
  evenly, which keeps headroom on every motor near the limits.

* ``weighted``: min (tau_a - xi)^T W (tau_a - xi) s.t. P1 tau_a = tau_par (and
  |tau_a| <= tau_max with limits), W = diag(w) > 0: the load shared by motor size
  (w_i = 1 / tau_max,i^2 spreads it in proportion to the limits). Without a binding
  limit it is the closed form tau_a = xi + W^-1 U (U^T W^-1 U)^-1 (U^T S^-1 V^T b - U^T xi).
* ``preload``: the same objective s.t. P1 tau_a = tau_par, sigma_i tau_a,i >= tau_min,i
  and |tau_a,i| <= tau_max,i: every motor keeps the sign sigma_i with a magnitude of at
  least tau_min,i (A. Mueller's internal preload, for backlash avoidance: a geared motor
  whose torque never enters (-tau_min, tau_min) never crosses its backlash). When no torque
  within the limits keeps every floor, the motion and the limits come first: the torque
  that produces P tau_par within the limits with the smallest total floor violation
  sum_i max(0, tau_min,i - sigma_i tau_a,i) is sent, status ``"preload-unmet"``; when not even the
  motion fits the limits, the ``bounded`` fallback (status ``"clipped"``).

Every method but min-max accepts a motor torque xi [N m] (:attr:`AllocationOptions.internal`):
only its internal part, its component in null(P1), is added, so the motion is unchanged
(with W = 1 and no binding bound: tau_a = P1^+ tau_par + (1 - U U^T) xi). The solutions
differ from eq. (15) only by internal torques tau_a - P1^+ tau_par in null(P1) = null(U^T),
the n - d dimensional family of the redundancy.

Every allocation runs in the compiled core (``projctl._core.Allocator``, C++:
``cpp/src/allocation.cpp``), the one implementation that the controllers, the compiled loop
and C++ control loops share. Its QPs and LPs are solved by eiquadprog's dual active-set
method, and one KKT solve on its final active set gives the exact solution; nothing carries
from one solve to the next (:class:`WarmStart` keeps a controller's allocator, so that a step
builds none). :mod:`projctl.testing.allocation` is an independent numpy implementation on
DAQP, the tests' oracle.

With limits the returned torque never exceeds them (a final clip removes the
solver's primal tolerance, about 1e-9 N m) and is never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from .. import _core
from ..errors import InputError
from . import status as _status
from .validation import as_1d, as_number, choice

METHODS = ("min-norm", "bounded", "min-max", "weighted", "preload")
_INF = 1e30  # "no bound"


@dataclass(frozen=True)
class Preload:
    r"""The sign pattern and the floor of a preloaded allocation: sigma_i tau_a,i >= tau_min,i.

    Attributes:
        signs: sigma, +1 or -1 per motor.
        floor: tau_min [N m] per motor, >= 0 (the half-width of a backlash band, or more).
    """

    signs: np.ndarray
    floor: np.ndarray

    def __post_init__(self) -> None:
        # checked where it is made: +-1 signs, a finite floor >= 0, one per motor
        try:
            s = np.asarray(self.signs, dtype=float)
            f = np.asarray(self.floor, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"Preload signs and floor must be numbers, got {self.signs!r} and {self.floor!r}") from None
        if s.ndim != 1 or not np.all((s == 1.0) | (s == -1.0)):
            raise InputError(f"Preload signs must be a list of +1 or -1, one per motor, got {np.asarray(s).tolist()}")
        if f.ndim == 0:
            f = np.full(s.size, float(f))
        if f.shape != s.shape or not np.all(np.isfinite(f)) or np.any(f < 0):
            raise InputError(f"Preload floor must be finite and >= 0 [N m], a number or one per motor ({s.size}), "
                             f"got {np.asarray(self.floor).tolist()}")
        object.__setattr__(self, "signs", s)
        object.__setattr__(self, "floor", f)

    @classmethod
    def checked(cls, signs: object, floor: object, n: int, limit: np.ndarray | None = None) -> Preload:
        """A validated Preload for n motors (floors below the limits ``limit`` [N m], if any)."""
        s = as_1d("preload signs", signs, n)
        if not np.all((s == 1.0) | (s == -1.0)):
            raise InputError(f"preload signs must be +1 or -1, one per motor, got {s.tolist()}")
        f = (np.full(n, as_number("preload floor", floor, nonnegative=True)) if np.ndim(floor) == 0  # type: ignore[arg-type]
             else as_1d("preload floor", floor, n))
        if not np.all(np.isfinite(f)) or np.any(f < 0):
            raise InputError(f"preload floor must be finite and >= 0 [N m], got {np.asarray(f).tolist()}")
        if limit is not None and np.any(f >= limit):
            raise InputError(f"preload floor {np.asarray(f).tolist()} must lie below the torque limits "
                             f"{limit.tolist()} [N m]: lower the floor or raise torque_limit")
        return cls(s.copy(), np.array(f, dtype=float))

    def bounds(self, lim: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) [N m] of each motor torque: [tau_min, tau_max] or [-tau_max, -tau_min]."""
        top = np.full(self.signs.size, _INF) if lim is None else lim
        pos = self.signs > 0
        return np.where(pos, self.floor, -top), np.where(pos, top, -self.floor)


@dataclass(frozen=True)
class AllocationOptions:
    """What the ``weighted`` and ``preload`` allocations read, and the internal preload.

    Attributes:
        weights: w [1/(N m)^2], one positive weight per motor (None: all 1); read by
            ``weighted`` and ``preload``.
        preload: the sign pattern and floor of ``preload``.
        internal: xi [N m], a motor torque whose internal part (in null(P1)) is added; None: 0.
    """

    weights: np.ndarray | None = None
    preload: Preload | None = None
    internal: np.ndarray | None = None

    def __post_init__(self) -> None:
        # checked where it is made (the sizes against the motors where it is used)
        if self.weights is not None:
            w = as_1d("AllocationOptions weights", self.weights)
            if not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise InputError(f"AllocationOptions weights must be finite and > 0 [1/(N m)^2], one per motor, got "
                                 f"{w.tolist()}")
            object.__setattr__(self, "weights", w)
        if self.preload is not None and not isinstance(self.preload, Preload):
            raise InputError(f"AllocationOptions preload must be a projctl Preload or None, got "
                             f"{type(self.preload).__name__}")
        if self.internal is not None:
            xi = as_1d("AllocationOptions internal", self.internal)
            if not np.all(np.isfinite(xi)):
                raise InputError(f"AllocationOptions internal must be finite [N m], one per motor, got {xi.tolist()}")
            object.__setattr__(self, "internal", xi)


class WarmStart:
    """The compiled allocator of one controller (``projctl._core.Allocator``) and the settings
    it holds, kept between steps so that a step builds no allocator and sets nothing that did
    not change. (The name is the earlier design's, whose solver started from the last
    multipliers; the dual active-set solves keep nothing.)"""

    __slots__ = ("allocator", "key")

    def __init__(self) -> None:
        self.allocator: _core.Allocator | None = None
        self.key: tuple | None = None


@dataclass(slots=True)
class Allocation:
    """Result of an allocation.

    Attributes:
        tau_a: actuator torque [N m], length n; finite and within the limits when limits are given.
        method: the method used.
        status: one of :data:`projctl.core.status.STATUSES`: ``"ok"``, ``"limited"``,
            ``"clipped"``, ``"unreachable"`` or ``"invalid"`` (the demand or its torque is not
            finite: zero torque).
        tangential_error: ||P1 tau_a - P tau_par|| [N m], the part of the demand not produced.
        demand: ||P tau_par|| [N m].
        normal_norm: ||tau_par - P tau_par|| [N m], a normal part that no torque can produce.
        limit_ratio: max_i |tau_a,i| / tau_max,i (nan without limits).
    """

    tau_a: np.ndarray
    method: str
    status: str
    tangential_error: float
    demand: float
    normal_norm: float
    limit_ratio: float

    @property
    def clipped(self) -> bool:
        """True when the demand could not be met within the limits."""
        return self.status == _status.CLIPPED

    @property
    def relative_error(self) -> float:
        """tangential_error / demand (0 when the demand is 0)."""
        return self.tangential_error / self.demand if self.demand > 0 else 0.0


class ThinSVD(NamedTuple):
    """A thin SVD B = U diag(s) Vt, s in decreasing order."""

    U: np.ndarray
    s: np.ndarray
    Vt: np.ndarray


def settings(method: str, n: int, lim: np.ndarray | None, options: AllocationOptions | None,
             rtol: float) -> _core.AllocationSettings:
    """The compiled allocation's settings for n motors, checked there (an :class:`InputError`
    names the field). A setting the method does not read is refused, never ignored: weights
    outside ``weighted`` and ``preload``, an internal preload with ``min-max``, a preload
    outside ``preload``."""
    from .. import _core  # (imported on use: describing a mechanism loads no compiled code)

    opts = options if options is not None else AllocationOptions()
    if not isinstance(opts, AllocationOptions):
        raise InputError(f"options must be a projctl AllocationOptions or None, got {type(opts).__name__}")
    pre = opts.preload
    if pre is not None and not isinstance(pre, Preload):
        raise InputError(f"options.preload must be a projctl Preload or None, got {type(pre).__name__}")
    try:
        return _core.AllocationSettings(
            method, None if lim is None else np.asarray(lim, dtype=float),
            None if opts.weights is None else np.asarray(opts.weights, dtype=float).ravel(),
            None if pre is None else np.asarray(pre.signs, dtype=float).ravel(),
            None if pre is None else np.asarray(pre.floor, dtype=float).ravel(),
            None if opts.internal is None else np.asarray(opts.internal, dtype=float).ravel(), float(rtol))
    except (TypeError, ValueError) as exc:
        raise InputError(str(exc)) from None


def _allocator(s: _core.AllocationSettings, n: int, warm: WarmStart | None, key: tuple) -> _core.Allocator:
    from .. import _core

    try:
        if warm is None:
            return _core.Allocator(s, n)
        if warm.allocator is None:
            warm.allocator = _core.Allocator(s, n)
        elif warm.key != key:
            warm.allocator.set(s, n)
        warm.key = key
        return warm.allocator
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _options_key(options: AllocationOptions | None) -> tuple:
    if options is None:
        return ()
    arrays = (options.weights, None if options.preload is None else options.preload.signs,
              None if options.preload is None else options.preload.floor, options.internal)
    return tuple(None if a is None else np.asarray(a, dtype=float).tobytes() for a in arrays)


def from_result(result: _core.AllocationResult, method: str, normal_norm: float = 0.0) -> Allocation:
    """The :class:`Allocation` of a compiled result."""
    return Allocation(np.array(result.tau_a), method, result.status, result.tangential_error,
                      result.demand, normal_norm, result.limit_ratio)


class Reduced(NamedTuple):
    """One motion's allocation problem Z_a^T tau_a = b (Z_a n x d, b = Z^T tau_par [N m])."""

    Z_a: np.ndarray
    b: np.ndarray
    rtol: float


def preload_feasible(red: Reduced, preload: Preload, lim: np.ndarray | None) -> tuple[bool, np.ndarray]:
    """Whether some torque of the motion ``red`` keeps every sign and floor of ``preload``
    within ``lim``, and the smallest such torque [N m] (the minimum-norm one if none)."""
    from .. import _core

    n = red.Z_a.shape[0]
    alloc = _core.Allocator(_core.AllocationSettings("min-norm", rtol=red.rtol), n)
    ok, tau = alloc.preload_feasible(red.Z_a, red.b, preload.signs, preload.floor, lim)
    return bool(ok), np.asarray(tau)


def allocate_reduced(Z_a: np.ndarray, b: np.ndarray, rtol: float, lim: np.ndarray | None, method: str,
                     normal_norm: float = 0.0, options: AllocationOptions | None = None,
                     warm: WarmStart | None = None) -> Allocation:
    r"""Allocation in the reduced form Z_a^T tau_a = b (b = Z^T tau_par), limits ``lim`` validated.

    ``rtol``: the rank tolerance (:mod:`projctl.core.tolerance`); ``options``: weights,
    preload and internal preload (see the module docstring); ``warm``: the controller's
    allocator, kept between steps. See
    :meth:`projctl.core.projection.Projection.actuator_torque`.
    """
    choice("method", method, (*METHODS, "auto"))
    if method == "auto":
        method = "min-norm" if lim is None else "bounded"
    if method in ("bounded", "preload") and lim is None:
        raise InputError(f"method={method!r} needs torque limits: pass tau_max (or use method='min-norm')")
    n = Z_a.shape[0]
    s = settings(method, n, lim, options, rtol)
    key = (method, None if lim is None else lim.tobytes(), _options_key(options), rtol, n)
    result = _allocator(s, n, warm, key).solve(np.asarray(Z_a, dtype=float), np.asarray(b, dtype=float))
    return from_result(result, method, normal_norm)
