r"""The projection core: the algebra of section II of the paper, model-agnostic.

Given the r x N constraint Jacobian ``A`` of the cut tree (A q_dot = 0, eq. (2))
and which coordinates are actuated, :class:`Projection` factorizes A once (an SVD)
and derives from that single factorization everything the control law needs:

* ``Z``: an orthonormal basis of null(A) (N x d), so that ``P = Z Z^T`` (eq. (5));
* ``P1``, ``P2``: the columns of P for the active and passive coordinates (eq. (12));
* ``B``: the orthogonal projector onto the actuator space (eq. (11));
* ``Q = -A_p^+ A_a`` of eq. (3) (a left inverse when r > m, docs/theory.md);
* the minimum-norm actuator torque ``tau_a = P1^+ tau_par`` of eq. (15), computed as
  ``Z_a^+T (Z^T tau_par)`` with ``Z_a`` the active rows of Z (docs/theory.md), and the
  bounded allocations of eq. (16) (see :mod:`projctl.core.allocation`).

Every rank decision (of A, A_p for Assumption 1, Z_a for Proposition 2) follows the rule
of :mod:`projctl.core.tolerance`: a singular value counts when it exceeds
``rtol * max(1, s_max)`` of its own matrix. Dependent constraint rows, as produced by a
6-D weld of a planar loop, are thus handled: ``rank`` may be smaller than ``r``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import numpy as np

from ..errors import InputError
from .allocation import Allocation, AllocationOptions, ThinSVD, WarmStart, allocate_reduced
from .tolerance import DEFAULT_RTOL, pinv, rank, threshold
from .validation import as_matrix, as_vector, index_set, positive_limits


class Projection:
    r"""Null-space projector of a constraint Jacobian, split into active and passive parts.

    Args:
        A: r x N constraint Jacobian, ``A = dphi/dq`` (eq. (2)). r = 0 is allowed (no constraint).
        active: the indices of the actuated coordinates in q (any order; the order of
            ``tau_a``), or an int n meaning the leading n coordinates.
        rtol: relative rank tolerance (see the module docstring).

    All matrices are computed lazily from one SVD of A and cached.
    """

    def __init__(self, A: np.ndarray, active: int | Sequence[int] | np.ndarray, *, rtol: float = DEFAULT_RTOL):
        if isinstance(A, np.ndarray) and A.ndim == 1 and A.size == 0:
            raise InputError("A must be a 2-D r x N matrix; for no constraint pass np.zeros((0, N))")
        self.A = as_matrix("A", A)
        self.r, self.N = self.A.shape
        if self.N == 0:
            raise InputError("A must have at least one column (N >= 1)")
        if not (0.0 < rtol < 1.0):
            raise InputError(f"rtol must lie in (0, 1), got {rtol}")
        self.rtol = float(rtol)
        self.active = index_set("active", active, self.N)
        mask = np.ones(self.N, dtype=bool)
        mask[self.active] = False
        self.passive = np.flatnonzero(mask)
        self.n = self.active.size
        self.m = self.passive.size
        if self.r:
            _, s, vt = np.linalg.svd(self.A, full_matrices=True)
        else:
            s, vt = np.zeros(0), np.eye(self.N)
        self.singular_values: np.ndarray = s
        """Singular values of A, in decreasing order."""
        self.tol: float = threshold(float(s[0]) if s.size else 0.0, self.rtol)
        """Absolute threshold below which a singular value of A counts as zero."""
        self.rank: int = rank(s, self.rtol)
        """Number r' of independent constraints (rank of A)."""
        self.Z: np.ndarray = vt[self.rank :].T.copy()
        """Orthonormal basis of null(A), N x d."""

    # ------------------------------------------------------------------ sizes
    @property
    def d(self) -> int:
        """Degrees of freedom d = N - rank(A)."""
        return self.N - self.rank

    @property
    def redundancy(self) -> int:
        """Degree of actuation redundancy n - d (negative: underactuated)."""
        return self.n - self.d

    # ------------------------------------------------------------- projectors
    @cached_property
    def P(self) -> np.ndarray:
        """Eq. (5): P = 1 - A^+ A = Z Z^T, the orthogonal projector onto null(A), N x N."""
        return self.Z @ self.Z.T

    @cached_property
    def P1(self) -> np.ndarray:
        """Eq. (12): the columns of P for the active coordinates, N x n."""
        return self.P[:, self.active]

    @cached_property
    def P2(self) -> np.ndarray:
        """Eq. (12): the columns of P for the passive coordinates, N x m."""
        return self.P[:, self.passive]

    @cached_property
    def B(self) -> np.ndarray:
        """Eq. (11): orthogonal projector onto the actuator space, N x N (ones on the active diagonal)."""
        b = np.zeros((self.N, self.N))
        b[self.active, self.active] = 1.0
        return b

    @cached_property
    def A_a(self) -> np.ndarray:
        """Eq. (1): the active columns of A, r x n."""
        return self.A[:, self.active]

    @cached_property
    def A_p(self) -> np.ndarray:
        """Eq. (1): the passive columns of A, r x m."""
        return self.A[:, self.passive]

    @cached_property
    def Z_a(self) -> np.ndarray:
        """Active rows of the null-space basis Z, n x d; P1 = Z Z_a^T."""
        return self.Z[self.active]

    # ---------------------------------------------------------- Assumption 1
    @cached_property
    def A_p_svd(self) -> ThinSVD:
        """The thin SVD of A_p (singular values in decreasing order)."""
        if self.m == 0 or self.r == 0:
            return ThinSVD(np.zeros((self.r, 0)), np.zeros(0), np.zeros((0, self.m)))
        return ThinSVD(*np.linalg.svd(self.A_p, full_matrices=False))

    @cached_property
    def assumption1_margin(self) -> float:
        """Smallest singular value of A_p (its m-th); Assumption 1 holds when it exceeds ``tol``.

        ``inf`` when there is no passive joint (m = 0), 0 when r < m (A_p cannot have
        full column rank).
        """
        if self.m == 0:
            return float("inf")
        s = self.A_p_svd.s
        if s.size < self.m:
            return 0.0
        return float(s[-1])

    @property
    def assumption1(self) -> bool:
        """Assumption 1: A_p has full column rank, so q_p_dot is determined by q_a_dot (eq. (3))."""
        if self.m == 0:
            return True
        return self.assumption1_margin > threshold(float(self.A_p_svd.s[0]) if self.A_p_svd.s.size else 0.0,
                                                   self.rtol)

    @cached_property
    def Z_a_svd(self) -> ThinSVD:
        """The thin SVD of Z_a (singular values in decreasing order, all in [0, 1])."""
        if self.d == 0:
            return ThinSVD(np.zeros((self.n, 0)), np.zeros(0), np.zeros((0, 0)))
        return ThinSVD(*np.linalg.svd(self.Z_a, full_matrices=False))

    @cached_property
    def actuation_margin(self) -> float:
        """Smallest singular value of Z_a (n x d); range(P1) = null(A) iff it exceeds ``tol``.

        It equals the cosine of the largest principal angle between null(A) and the
        actuator space, so it lies in [0, 1]; ``inf`` when d = 0.
        """
        s = self.Z_a_svd.s
        if self.d == 0:
            return float("inf")
        if s.size < self.d:
            return 0.0
        return float(s[-1])

    @property
    def proposition2(self) -> bool:
        """Proposition 2, eq. (32): range(P1) = null(A), i.e. every tangential torque is producible."""
        if self.d == 0:
            return True
        return self.actuation_margin > threshold(float(self.Z_a_svd.s[0]), self.rtol)

    @cached_property
    def Q(self) -> np.ndarray:
        """Eq. (3): Q = -A_p^+ A_a, m x n, so that q_p_dot = Q q_a_dot on the manifold.

        A_p^+ is the pseudo-inverse (a left inverse when r > m and Assumption 1 holds),
        with the module's rank tolerance.
        """
        u, s, vt = self.A_p_svd
        if s.size == 0:
            return np.zeros((self.m, self.n))
        k = rank(s, self.rtol)
        pinv = (vt[:k].T / s[:k]) @ u[:, :k].T
        return -pinv @ self.A_a

    # ------------------------------------------------------- redundancy
    @cached_property
    def internal_basis(self) -> np.ndarray:
        r"""N: an orthonormal basis of null(P1), n x (n - rank Z_a), the internal motor torques.

        Every motor torque that produces tau_par is tau_a = P1^+ tau_par + N xi (the paper's
        eq. (15) plus an internal torque, "preload", that moves nothing). Since P1 = Z Z_a^T
        with Z orthonormal, null(P1) = null(Z_a^T): N is the trailing left singular vectors of
        the full SVD of Z_a, the same factorization (of A, then Z_a) that gives P1 and eq. (15).
        n - d columns when Proposition 2 holds; none when n = d. The basis is unique only up
        to an orthogonal change (for one column: its sign); N N^T is unique.
        """
        if self.d == 0:
            return np.eye(self.n)
        u, s, _ = np.linalg.svd(self.Z_a, full_matrices=True)
        k = rank(s, self.rtol)
        return u[:, k:].copy()

    @cached_property
    def internal_forces(self) -> np.ndarray:
        r"""The constraint forces of each internal torque, r x (columns of N), in the units of
        the closure rows ([N] for a translation row, [N m] for a rotation row).

        An internal torque N xi is a generalized force [N xi; 0] (active entries) with no
        tangential part, so the closures balance it: A^T lambda = [N xi; 0] has an exact
        solution, lambda = (A^T)^+ [N; 0] xi (eq. (2)'s multipliers). Its columns say which
        loops carry the preload and how much, per unit of xi.
        """
        E = np.zeros((self.N, self.internal_basis.shape[1]))
        E[self.active] = self.internal_basis
        if self.r == 0:
            return np.zeros((0, E.shape[1]))
        return pinv(self.A.T, self.rtol) @ E

    # ------------------------------------------------------------ allocation
    def tangential(self, tau: np.ndarray) -> np.ndarray:
        """tau_par = P tau, the tangential component of a generalized force (eq. (8))."""
        return self.Z @ (self.Z.T @ tau)

    def min_norm_torque(self, tau_par: np.ndarray) -> np.ndarray:
        r"""Eq. (15): tau_a = P1^+ tau_par, the minimum-norm actuator torque [N m], length n.

        Computed as ``Z_a^{+T} Z^T tau_par`` (docs/theory.md), which equals P1^+ tau_par for
        any tau_par. When Proposition 2 fails it is the least-squares torque.
        """
        return self.actuator_torque(tau_par, method="min-norm").tau_a

    def actuator_torque(
        self,
        tau_par: np.ndarray,
        tau_max: float | np.ndarray | None = None,
        method: str = "auto",
        options: AllocationOptions | None = None,
        warm: WarmStart | None = None,
    ) -> Allocation:
        r"""Actuator torque that produces the tangential torque ``tau_par``.

        Args:
            tau_par: tangential generalized force, length N [N m]. Only its tangential
                part P tau_par can be produced; any normal part is reported in
                ``Allocation.normal_norm``.
            tau_max: torque limits [N m], a positive scalar or one per active joint;
                None for no limit.
            method: ``"min-norm"`` (eq. (15), ignores limits but reports a violation),
                ``"bounded"`` (eq. (16): min ||tau_a|| s.t. P1 tau_a = tau_par, |tau_a| <= tau_max),
                ``"min-max"`` (min max_i |tau_a,i| / tau_max,i s.t. P1 tau_a = tau_par),
                ``"weighted"`` (min (tau_a - xi)^T W (tau_a - xi) s.t. P1 tau_a = tau_par, within the
                limits), ``"preload"`` (the same, every motor keeping a sign and a floor),
                or ``"auto"``: min-norm without limits, bounded with them.
            options: the weights, the preload and the internal preload xi of
                :class:`~projctl.core.allocation.AllocationOptions`.
            warm: the allocator kept from the previous solve (a :class:`WarmStart`), or None.

        Returns:
            An :class:`Allocation`. With limits, the torque never exceeds them: when
            no torque within the limits produces tau_par, it is the bounded torque of
            smallest tangential error, status ``"clipped"``.
        """
        tau_par = as_vector("tau_par", tau_par, self.N)
        lim = None if tau_max is None else positive_limits("tau_max", tau_max, self.n)
        b = self.Z.T @ tau_par
        normal_norm = float(np.linalg.norm(tau_par - self.Z @ b))
        return allocate_reduced(self.Z_a, b, self.rtol, lim, method, normal_norm, options=options, warm=warm)

    # --------------------------------------------------------------- summary
    def summary(self) -> dict[str, float | int | bool]:
        """The sizes and margins as a plain dict (for tables and logs)."""
        return {
            "N": self.N,
            "n": self.n,
            "m": self.m,
            "r": self.r,
            "rank": self.rank,
            "d": self.d,
            "redundancy": self.redundancy,
            "assumption1": self.assumption1,
            "assumption1_margin": self.assumption1_margin,
            "actuation_margin": self.actuation_margin,
        }

    def __repr__(self) -> str:
        return (
            f"Projection(N={self.N}, n={self.n}, m={self.m}, r={self.r}, rank={self.rank}, d={self.d}, "
            f"assumption1_margin={self.assumption1_margin:.3g})"
        )
