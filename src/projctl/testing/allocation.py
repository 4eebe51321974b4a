r"""The numpy reference of the allocation (the oracle; the product is the compiled one).

The same problems as :mod:`projctl.core.allocation` (see its docstring), written with numpy
and solved by DAQP (a dual active-set QP solver), kept so that the tests compare the
compiled allocation (ProxQP, then an exact KKT solve on its active set) with an independent
implementation and solver: their torques agree to 1e-9 N m, and each satisfies the problem's
optimality conditions, checked directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import daqp
import numpy as np

from ..core import status as _status
from ..core.allocation import METHODS, Allocation, AllocationOptions, Preload, ThinSVD
from ..core.tolerance import EXACT_RTOL, is_exact, rank
from ..core.validation import choice
from ..errors import InputError

_EQ = 5  # DAQP sense flag for an equality constraint
_LP_REG = 1e-9  # proximal weight that makes the min-max LP a strictly convex QP
_INF = 1e30  # DAQP's "no bound"
_PRIMAL_TOL = 1e-10  # [N m]: DAQP's default 1e-6 would let a torque sit that far outside a floor or a limit


@dataclass
class DualStart:
    """DAQP's multipliers of the previous solve, by problem (its ``dual_start``)."""

    duals: dict[str, np.ndarray] = field(default_factory=dict)

    def clear(self) -> None:
        self.duals.clear()


def _solve(H: np.ndarray, f: np.ndarray, A: np.ndarray, bu: np.ndarray, bl: np.ndarray, sense: np.ndarray,
           warm: DualStart | None = None, key: str = ""):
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
                 ref: np.ndarray | None = None, warm: DualStart | None = None, key: str = "box"):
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
                      ref: np.ndarray | None = None, warm: DualStart | None = None):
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
                  ref: np.ndarray | None, warm: DualStart | None) -> tuple[np.ndarray, bool]:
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
    pos = pre.signs > 0
    lo, hi = np.where(pos, reached, -lim), np.where(pos, lim, -reached)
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


def reference_reduced_problem(Z_a: np.ndarray, b: np.ndarray, rtol: float,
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


def reference_preload_feasible(red: Reduced, preload: Preload, lim: np.ndarray | None) -> tuple[bool, np.ndarray]:
    """Whether some torque of the motion ``red`` keeps every sign and floor of ``preload``
    within ``lim``, and the smallest such torque [N m] (the minimum-norm one if none)."""
    lo, hi = preload.bounds(lim)
    t, ok = _internal_qp(red, red.tau0, lo, hi)
    return ok, t


def reference_allocation(Z_a: np.ndarray, b: np.ndarray, rtol: float, lim: np.ndarray | None, method: str,
                     normal_norm: float = 0.0, svd: ThinSVD | None = None, options: AllocationOptions | None = None,
                     warm: DualStart | None = None) -> Allocation:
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
    red, produced, reach_err = reference_reduced_problem(Z_a, b, rtol, svd)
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
