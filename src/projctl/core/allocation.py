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
  a QP solved by DAQP (a dual active-set solver for small dense QPs; chosen over
  ProxQP after measuring about 3 us against 18 us per solve for n = 3). When the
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

The QPs are solved by DAQP, warm-started from the previous step's multipliers
(:class:`WarmStart`): a controller's problems move little from one sample to the next, so
the previous active set is usually the new one.

With limits the returned torque never exceeds them (a final clip removes the
solver's primal tolerance, about 1e-9 N m) and is never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import daqp
import numpy as np

from ..errors import InputError
from . import status as _status
from .tolerance import EXACT_RTOL, is_exact, rank
from .validation import as_1d, as_number, choice

METHODS = ("min-norm", "bounded", "min-max", "weighted", "preload")
_EQ = 5  # DAQP sense flag for an equality constraint
_LP_REG = 1e-9  # proximal weight that makes the min-max LP a strictly convex QP
_INF = 1e30  # DAQP's "no bound"
_PRIMAL_TOL = 1e-10  # [N m]: DAQP's default 1e-6 would let a torque sit that far outside a floor or a limit


@dataclass(frozen=True)
class Preload:
    r"""The sign pattern and the floor of a preloaded allocation: sigma_i tau_a,i >= tau_min,i.

    Attributes:
        signs: sigma, +1 or -1 per motor.
        floor: tau_min [N m] per motor, >= 0 (the half-width of a backlash band, or more).
    """

    signs: np.ndarray
    floor: np.ndarray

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


@dataclass
class WarmStart:
    """The multipliers of the previous step's QPs, by problem, that start DAQP's next solve
    (its ``dual_start``: the active set of the last solution). One per controller."""

    duals: dict[str, np.ndarray] = field(default_factory=dict)

    def clear(self) -> None:
        self.duals.clear()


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


def min_norm_allocation(tau_a: np.ndarray, error: float, demand: float, normal_norm: float = 0.0) -> Allocation:
    """The Allocation of the minimum-norm torque (15) without limits: ``"ok"`` when exact
    (:func:`projctl.core.tolerance.is_exact`), else ``"unreachable"`` (Proposition 2 fails)."""
    status = _status.OK if is_exact(error, demand) else _status.UNREACHABLE
    return Allocation(tau_a, "min-norm", status, error, demand, normal_norm, float("nan"))


def invalid_allocation(n: int, method: str) -> Allocation:
    """What is sent when a law's torque is not finite: zero torque, status ``"invalid"``."""
    nan = float("nan")
    return Allocation(np.zeros(n), method, _status.INVALID, float("inf"), nan, nan, nan)


def _solve(H: np.ndarray, f: np.ndarray, A: np.ndarray, bu: np.ndarray, bl: np.ndarray, sense: np.ndarray,
           warm: WarmStart | None = None, key: str = ""):
    start = warm.duals.get(key) if warm is not None else None
    if start is not None and start.size != bu.size:
        start = None
    x, _, exitflag, info = daqp.solve(
        np.ascontiguousarray(H), np.ascontiguousarray(f), np.ascontiguousarray(A),
        np.ascontiguousarray(bu), np.ascontiguousarray(bl), sense, primal_tol=_PRIMAL_TOL,
        **({} if start is None else {"dual_start": start}),
    )
    x = np.asarray(x, dtype=float)
    # (a dot product with zeros is NaN exactly when an entry is not finite)
    ok = exitflag in (1, 2) and math.isfinite(x.dot(np.zeros(x.size)))
    if warm is not None:
        if ok:
            warm.duals[key] = np.array(info["lam"], dtype=float)
        else:
            warm.duals.pop(key, None)
    return x, ok


class Reduced(NamedTuple):
    r"""The motion's constraint on tau_a, in two forms built from one thin SVD Z_a = U S V^T:

        U^T tau_a = beq (beq = S^-1 V^T b),   or   tau_a = tau0 + N xi,

    tau0 = U beq the minimum-norm torque (15), N the orthonormal complement of range(U), which
    is null(P1): the internal torques. Every allocation below searches over xi, so the motion
    is produced to rounding whatever the solver's tolerance."""

    U: np.ndarray
    beq: np.ndarray
    tau0: np.ndarray
    N: np.ndarray


def _internal_qp(red: Reduced, base: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray | None = None,
                 ref: np.ndarray | None = None, warm: WarmStart | None = None, key: str = "box"):
    """min (t - ref)^T W (t - ref) over t = base + N xi with lo <= t <= hi. Returns (t, feasible).

    ``base`` produces the motion (U^T base = beq); so does every t. H = N^T W N is positive
    definite (N has orthonormal columns, W > 0)."""
    N = red.N
    if N.shape[1] == 0:
        return base.copy(), bool(np.all(base >= lo) and np.all(base <= hi))
    if N.shape[1] == 1:
        return _internal_line(N[:, 0], base, lo, hi, w, ref)
    wv = np.ones(base.size) if w is None else w
    WN = N * wv[:, None]
    H = N.T @ WN
    f = WN.T @ (base if ref is None else base - ref)
    sense = np.zeros(base.size, dtype=np.int32)
    xi, ok = _solve(H, f, N, hi - base, lo - base, sense, warm, key)
    # (the bounds hold to DAQP's primal tolerance, 1e-10: the clip costs the motion no more)
    return (np.clip(base + N @ xi, lo, hi) if ok else base.copy()), ok


def _internal_line(v: np.ndarray, base: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray | None,
                   ref: np.ndarray | None) -> tuple[np.ndarray, bool]:
    """:func:`_internal_qp` for one internal direction v (redundancy one), in closed form: the
    bounds cut the line base + v xi to an interval [xi_lo, xi_hi] (empty: infeasible), and the
    convex quadratic in xi is minimised there at its clamped stationary point
    xi* = -v^T W (base - ref) / (v^T W v). DAQP solves the same problem (tested equal)."""
    if not np.all(v):  # a motor the internal torque does not move: its torque must already fit
        moving = v != 0.0
        fixed = ~moving
        if np.any(base[fixed] < lo[fixed]) or np.any(base[fixed] > hi[fixed]):
            return base.copy(), False
        v_m, lo_m, hi_m, base_m = v[moving], lo[moving], hi[moving], base[moving]
    else:
        v_m, lo_m, hi_m, base_m = v, lo, hi, base
    a = (lo_m - base_m) / v_m
    c = (hi_m - base_m) / v_m
    xi_lo = float(np.minimum(a, c).max())
    xi_hi = float(np.maximum(a, c).min())
    if xi_lo > xi_hi:
        return base.copy(), False
    wv = v if w is None else w * v
    d = base if ref is None else base - ref
    xi = min(max(-float(wv.dot(d)) / float(wv.dot(v)), xi_lo), xi_hi)
    return np.clip(base + v * xi, lo, hi), True


def _bounded_min_norm(red: Reduced, base: np.ndarray, lim: np.ndarray, w: np.ndarray | None = None,
                      ref: np.ndarray | None = None, warm: WarmStart | None = None):
    """min ||t - ref||_W^2 over the torques of base's motion with |t| <= lim. Returns (t, feasible)."""
    return _internal_qp(red, base, -lim, lim, w, ref, warm, "bounded")


def _closest(red: Reduced, w: np.ndarray | None, ref: np.ndarray | None) -> np.ndarray:
    """argmin (t - ref)^T W (t - ref) over t = tau0 + N xi, closed form:
    xi = -(N^T W N)^-1 N^T W (tau0 - ref)."""
    N, tau0 = red.N, red.tau0
    if N.shape[1] == 0 or (w is None and ref is None):
        return tau0.copy()
    if w is None:
        assert ref is not None
        return tau0 + N @ (N.T @ ref)  # N^T tau0 = 0
    WN = N * w[:, None]
    d = tau0 if ref is None else tau0 - ref
    return tau0 - N @ np.linalg.solve(N.T @ WN, WN.T @ d)


def _soft_preload(red: Reduced, pre: Preload, lim: np.ndarray, w: np.ndarray | None,
                  ref: np.ndarray | None, warm: WarmStart | None) -> tuple[np.ndarray, bool]:
    """The torque that produces the motion within the limits with the smallest total floor
    violation sum_i max(0, tau_min,i - sigma_i t_i) (an LP: it leaves as few motors as it can
    inside their floors), and among those the closest to ref in W: two solves."""
    N, tau0 = red.N, red.tau0
    n, p = N.shape
    if p == 0:
        return tau0.copy(), bool(np.all(np.abs(tau0) <= lim))
    # Stage 1, variables (xi, s): min 1^T s (+ a proximal eps for a strictly convex QP),
    # -lim <= tau0 + N xi <= lim, sigma (tau0 + N xi) + s >= floor, s >= 0.
    H = _LP_REG * np.eye(p + n)
    f = np.concatenate([np.zeros(p), np.ones(n)])
    A = np.vstack([np.hstack([np.zeros((n, p)), np.eye(n)]),
                   np.hstack([N, np.zeros((n, n))]),
                   np.hstack([pre.signs[:, None] * N, np.eye(n)])])
    bu = np.concatenate([np.full(n, _INF), lim - tau0, np.full(n, _INF)])
    bl = np.concatenate([np.zeros(n), -lim - tau0, pre.floor - pre.signs * tau0])
    x, ok = _solve(H, f, A, bu, bl, np.zeros(3 * n, dtype=np.int32), warm, "soft")
    if not ok:
        return tau0.copy(), False
    t1 = np.clip(tau0 + N @ x[:p], -lim, lim)
    # Stage 2: the floors met as far as stage 1 met them (less a hair, for a feasible problem;
    # a reached floor may be negative: a motor that had to take the other sign), closest to ref.
    reached = np.minimum(pre.floor, pre.signs * t1) - 1e-9 * np.maximum(1.0, pre.floor)
    lo, hi = Preload(pre.signs, reached).bounds(lim)
    t, ok2 = _internal_qp(red, tau0, lo, hi, w, ref, warm, "polish")
    return (t if ok2 else t1), True


def _bounded_least_squares(Z_a: np.ndarray, b: np.ndarray, lim: np.ndarray) -> np.ndarray:
    """min ||Z_a^T t - b||^2 s.t. |t| <= lim (tiny regularisation for uniqueness)."""
    n = lim.size
    H = Z_a @ Z_a.T + 1e-10 * np.eye(n)
    f = -Z_a @ b
    A = np.eye(n)
    sense = np.zeros(n, dtype=np.int32)
    t, ok = _solve(H, f, A, lim, -lim, sense)
    if not ok:
        # Projected-gradient fallback cannot fail: start from 0, which is feasible.
        t = np.zeros(n)
        step = 1.0 / max(float(np.linalg.norm(H, 2)), 1e-12)
        for _ in range(500):
            t = np.clip(t - step * (H @ t + f), -lim, lim)
    return t


def _min_max(red: Reduced, w: np.ndarray) -> tuple[float, np.ndarray, bool]:
    """min s s.t. |t_i| <= s w_i, U^T t = beq. Returns (s, t, ok)."""
    Aeq, beq = red.U.T, red.beq
    n = w.size
    k = beq.size
    H = _LP_REG * np.eye(n + 1)
    f = np.zeros(n + 1)
    f[-1] = 1.0
    eye = np.eye(n)
    A = np.vstack([
        np.hstack([eye, -w[:, None]]),
        np.hstack([-eye, -w[:, None]]),
        np.hstack([Aeq, np.zeros((k, 1))]),
    ])
    bu = np.concatenate([np.zeros(2 * n), beq])
    bl = np.concatenate([np.full(2 * n, -1e30), beq])
    sense = np.array([0] * (2 * n) + [_EQ] * k, dtype=np.int32)
    x, ok = _solve(H, f, A, bu, bl, sense)
    if not ok:
        return float("inf"), np.zeros(n), False
    # Polish: the smallest-norm torque at (just above) the optimal level.
    s = float(np.max(np.abs(x[:n]) / np.asarray(w, dtype=float)))
    t, ok2 = _bounded_min_norm(red, red.tau0, w * s * (1.0 + 1e-9) + 1e-12)
    return s, (t if ok2 else x[:n]), True


def reduced_problem(Z_a: np.ndarray, b: np.ndarray, rtol: float,
                    svd: ThinSVD | None = None) -> tuple[Reduced, np.ndarray, float]:
    r"""The :class:`Reduced` form of Z_a^T tau_a = b, with the producible part V V^T b of b and
    ||b - V V^T b|| (the rank of Z_a by the rank rule)."""
    u, s, vt = svd if svd is not None else np.linalg.svd(Z_a, full_matrices=False)
    k = rank(s, rtol)
    if k < s.size:
        u, s, vt = u[:, :k], s[:k], vt[:k]
    vb = vt @ b
    produced = vt.T @ vb
    beq = vb / s
    n = Z_a.shape[0]
    # N spans the range of the projector 1 - U U^T (= N N^T): for one internal direction its
    # largest column, normalised; for more, its eigenvectors of eigenvalue one.
    if k == 0:
        N = np.eye(n)
    elif k == n:
        N = np.zeros((n, 0))
    else:
        if k == n - 1:
            j = int(np.argmin(np.einsum("ij,ij->i", u, u)))  # the largest diagonal entry of 1 - U U^T
            col = -(u @ u[j])
            col[j] += 1.0
            N = (col / math.sqrt(col[j]))[:, None]
        else:
            N = np.ascontiguousarray(np.linalg.eigh(np.eye(n) - u @ u.T)[1][:, k:])
    r = b - produced
    return Reduced(u, beq, u @ beq, N), produced, math.sqrt(r.dot(r))


def preload_feasible(red: Reduced, preload: Preload, lim: np.ndarray | None) -> tuple[bool, np.ndarray]:
    """Whether some torque of the motion ``red`` keeps every sign and floor of ``preload``
    within ``lim``, and the smallest such torque [N m] (the minimum-norm one if none)."""
    lo, hi = preload.bounds(lim)
    t, ok = _internal_qp(red, red.tau0, lo, hi)
    return ok, t


def allocate_reduced(Z_a: np.ndarray, b: np.ndarray, rtol: float, lim: np.ndarray | None, method: str,
                     normal_norm: float = 0.0, svd: ThinSVD | None = None, options: AllocationOptions | None = None,
                     warm: WarmStart | None = None) -> Allocation:
    r"""Allocation in the reduced form Z_a^T tau_a = b (b = Z^T tau_par), limits ``lim`` validated.

    ``rtol``: the rank tolerance (:mod:`projctl.core.tolerance`); ``svd``: the thin SVD of
    Z_a when already known; ``options``: weights, preload and internal preload (see the
    module docstring); ``warm``: the previous step's multipliers. See
    :meth:`projctl.core.projection.Projection.actuator_torque`.
    """
    choice("method", method, (*METHODS, "auto"))
    if method == "auto":
        method = "min-norm" if lim is None else "bounded"
    if method == "bounded" and lim is None:
        raise InputError("method='bounded' needs torque limits: pass tau_max (or use method='min-norm')")
    opts = options if options is not None else AllocationOptions()
    if method == "preload" and lim is None:
        raise InputError("method='preload' needs torque limits: pass tau_max (a floor without a limit can ask "
                         "for an unbounded internal torque where a motor barely moves the internal motion)")
    if method == "preload" and opts.preload is None:
        raise InputError("method='preload' needs a preload (signs and floor): pass options=AllocationOptions("
                         "preload=Preload.checked(signs, floor, n))")
    n = Z_a.shape[0]
    demand = math.sqrt(b.dot(b))
    red, produced, reach_err = reduced_problem(Z_a, b, rtol, svd)
    unreachable = not is_exact(reach_err, demand)
    if unreachable:
        b = produced  # the producible part of the demand

    tau0 = red.tau0  # eq. (15)
    status = _status.UNREACHABLE if unreachable else _status.OK
    exact = _status.UNREACHABLE if unreachable else None  # the status of an exact torque, if not its own
    w = opts.weights if method in ("weighted", "preload") else None
    ref = opts.internal if method != "min-max" else None
    # The closest torque to xi in W that produces the motion (eq. (15) when W = 1, xi = 0).
    tau_c = tau0 if w is None and ref is None else _closest(red, w, ref)

    def fallback() -> np.ndarray:
        # Bounded, and the motion does not fit the limits: the bounded torque of smallest
        # tangential error, and among those the smallest norm (same tangential torque as t1).
        assert lim is not None
        t1 = _bounded_least_squares(Z_a, b, lim)
        t, ok = _bounded_min_norm(red, red.U @ (red.U.T @ t1), lim)
        return t if ok else t1

    if method == "min-norm":
        tau = tau_c
        if lim is not None and np.any(np.abs(tau) > lim):
            tau = np.clip(tau, -lim, lim)
            status = _status.CLIPPED
    elif method in ("bounded", "weighted"):
        if lim is None or bool(np.all(np.abs(tau_c) <= lim)):
            tau = tau_c
        else:
            tau, feasible = _bounded_min_norm(red, tau0, lim, w, ref, warm)
            if feasible:
                status = exact or _status.LIMITED
            else:
                status, tau = _status.CLIPPED, fallback()
    elif method == "preload":
        assert opts.preload is not None and lim is not None  # both refused above when absent
        lo, hi = opts.preload.bounds(lim)
        if (tau_c - lo).min() >= 0.0 and (hi - tau_c).min() >= 0.0:
            tau = tau_c
        else:
            tau, feasible = _internal_qp(red, tau0, lo, hi, w, ref, warm, "preload")
            if not feasible:
                tau, feasible = _soft_preload(red, opts.preload, lim, w, ref, warm)
                if feasible:
                    status = exact or _status.PRELOAD_UNMET
                else:
                    status, tau = _status.CLIPPED, fallback()
        if status in (_status.OK, _status.UNREACHABLE) and bool(np.any(np.abs(tau) >= lim * (1.0 - EXACT_RTOL))):
            status = exact or _status.LIMITED
    else:  # min-max
        wl = np.ones(n) if lim is None else lim
        level, tau, ok = _min_max(red, wl)
        if not ok:
            tau = tau0
        if lim is not None and level > 1.0 + EXACT_RTOL:
            status, tau = _status.CLIPPED, fallback()
        elif lim is not None and level > 1.0 - EXACT_RTOL:
            status = exact or _status.LIMITED

    if not (math.isfinite(tau.dot(np.zeros(n))) and math.isfinite(demand)):
        # A non-finite torque, or a demand whose norm overflows: nothing sensible to send.
        # Within limits, the clipped finite part of (15); without, zero torque, "invalid".
        if lim is None:
            tau, status = np.zeros(n), _status.INVALID
        else:
            tau, status = np.clip(np.nan_to_num(tau0, posinf=0.0, neginf=0.0), -lim, lim), _status.CLIPPED
    if lim is not None:
        tau = np.clip(tau, -lim, lim)
    # The produced error and the unproducible part are orthogonal (range(Z_a^T) and its complement).
    # (BLAS dot products raise no floating-point warnings: an overflow reads inf)
    r = Z_a.T @ tau - b
    err = math.hypot(math.sqrt(r.dot(r)), reach_err if unreachable else 0.0)
    ratio = float((np.abs(tau) / lim).max()) if lim is not None else float("nan")
    return Allocation(tau, method, status, err, demand, normal_norm, ratio)
