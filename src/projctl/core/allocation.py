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

With limits the returned torque never exceeds them (a final clip removes the
solver's primal tolerance, about 1e-9 N m) and is never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import daqp
import numpy as np

from ..errors import InputError
from . import status as _status
from .tolerance import EXACT_RTOL, is_exact, rank
from .validation import choice

METHODS = ("min-norm", "bounded", "min-max")
_EQ = 5  # DAQP sense flag for an equality constraint
_LP_REG = 1e-9  # proximal weight that makes the min-max LP a strictly convex QP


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


def _solve(H: np.ndarray, f: np.ndarray, A: np.ndarray, bu: np.ndarray, bl: np.ndarray, sense: np.ndarray):
    x, _, exitflag, _ = daqp.solve(
        np.ascontiguousarray(H), np.ascontiguousarray(f), np.ascontiguousarray(A),
        np.ascontiguousarray(bu), np.ascontiguousarray(bl), sense,
    )
    ok = exitflag in (1, 2) and np.all(np.isfinite(x))
    return np.asarray(x, dtype=float), ok


def _bounded_min_norm(Aeq: np.ndarray, beq: np.ndarray, lim: np.ndarray):
    """min ||t||^2 s.t. Aeq t = beq, |t| <= lim. Returns (t, feasible)."""
    n = lim.size
    k = beq.size
    H = np.eye(n)
    A = np.vstack([np.eye(n), Aeq])
    bu = np.concatenate([lim, beq])
    bl = np.concatenate([-lim, beq])
    sense = np.array([0] * n + [_EQ] * k, dtype=np.int32)
    return _solve(H, np.zeros(n), A, bu, bl, sense)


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


def _min_max(Aeq: np.ndarray, beq: np.ndarray, w: np.ndarray) -> tuple[float, np.ndarray, bool]:
    """min s s.t. |t_i| <= s w_i, Aeq t = beq. Returns (s, t, ok)."""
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
    t, ok2 = _bounded_min_norm(Aeq, beq, w * s * (1.0 + 1e-9) + 1e-12)
    return s, (t if ok2 else x[:n]), True


def allocate_reduced(Z_a: np.ndarray, b: np.ndarray, rtol: float, lim: np.ndarray | None, method: str,
                     normal_norm: float = 0.0, svd: ThinSVD | None = None) -> Allocation:
    r"""Allocation in the reduced form Z_a^T tau_a = b (b = Z^T tau_par), limits ``lim`` validated.

    ``rtol``: the rank tolerance (:mod:`projctl.core.tolerance`); ``svd``: the thin SVD of
    Z_a when already known. See :meth:`projctl.core.projection.Projection.actuator_torque`.
    """
    choice("method", method, (*METHODS, "auto"))
    if method == "auto":
        method = "min-norm" if lim is None else "bounded"
    if method == "bounded" and lim is None:
        raise InputError("method='bounded' needs torque limits: pass tau_max (or use method='min-norm')")
    n = Z_a.shape[0]
    demand = float(np.linalg.norm(b))
    u, s, vt = svd if svd is not None else np.linalg.svd(Z_a, full_matrices=False)
    k = rank(s, rtol)
    u, s, vt = u[:, :k], s[:k], vt[:k]
    Aeq = np.ascontiguousarray(u.T)
    beq = (vt @ b) / s
    reach_err = float(np.linalg.norm(b - vt.T @ (vt @ b)))
    unreachable = not is_exact(reach_err, demand)
    if unreachable:
        b = vt.T @ (vt @ b)  # the producible part of the demand

    tau0 = u @ beq  # eq. (15)
    status = _status.UNREACHABLE if unreachable else _status.OK

    if method == "min-norm" or (lim is not None and np.all(np.abs(tau0) <= lim) and method == "bounded"):
        tau = tau0
        if lim is not None and np.any(np.abs(tau) > lim):
            tau = np.clip(tau, -lim, lim)
            status = _status.CLIPPED
    elif method == "bounded":
        assert lim is not None  # "bounded" without limits is refused above
        tau, feasible = _bounded_min_norm(Aeq, beq, lim)
        if feasible:
            status = _status.UNREACHABLE if unreachable else _status.LIMITED
        else:
            status = _status.CLIPPED
            t1 = _bounded_least_squares(Z_a, b, lim)
            # Same tangential torque as t1 (U^T t1 fixes Z_a^T t1), smallest norm.
            tau, ok = _bounded_min_norm(Aeq, Aeq @ t1, lim)
            if not ok:
                tau = t1
    else:  # min-max
        w = np.ones(n) if lim is None else lim
        level, tau, ok = _min_max(Aeq, beq, w)
        if not ok:
            tau = tau0
        if lim is not None and level > 1.0 + EXACT_RTOL:
            status = _status.CLIPPED
            t1 = _bounded_least_squares(Z_a, b, lim)
            tau, ok = _bounded_min_norm(Aeq, Aeq @ t1, lim)
            if not ok:
                tau = t1
        elif lim is not None and level > 1.0 - EXACT_RTOL:
            status = _status.UNREACHABLE if unreachable else _status.LIMITED

    if not np.all(np.isfinite(tau)) or not np.isfinite(demand):
        # A non-finite torque, or a demand whose norm overflows: nothing sensible to send.
        # Within limits, the clipped finite part of (15); without, zero torque, "invalid".
        if lim is None:
            tau, status = np.zeros(n), _status.INVALID
        else:
            tau, status = np.clip(np.nan_to_num(tau0, posinf=0.0, neginf=0.0), -lim, lim), _status.CLIPPED
    if lim is not None:
        tau = np.clip(tau, -lim, lim)
    # The produced error and the unproducible part are orthogonal (range(Z_a^T) and its complement).
    with np.errstate(over="ignore", invalid="ignore"):
        err = float(np.hypot(np.linalg.norm(Z_a.T @ tau - b), reach_err if unreachable else 0.0))
    ratio = float(np.max(np.abs(tau) / lim)) if lim is not None else float("nan")
    return Allocation(tau, method, status, err, demand, normal_norm, ratio)
