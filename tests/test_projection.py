"""The projection core against identities, an independent null-space basis and scipy solvers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

from projctl import InputError, Projection

SETTINGS = settings(max_examples=60, deadline=None)


@st.composite
def constraint_case(draw):
    """A random r x N Jacobian, possibly with dependent rows, and an active set."""
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    N = draw(st.integers(2, 9))
    rank = draw(st.integers(0, N - 1))
    extra = draw(st.integers(0, 3))  # dependent rows on top of the independent ones
    base = rng.standard_normal((rank, N))
    rows = [base] if rank else []
    if extra and rank:
        rows.append(rng.standard_normal((extra, rank)) @ base)
    A = np.vstack(rows) if rows else np.zeros((0, N))
    A = A[rng.permutation(A.shape[0])]
    n = draw(st.integers(1, N))
    active = rng.permutation(N)[:n]
    return A, active, rank


@SETTINGS
@given(constraint_case())
def test_projector_identities(case):
    A, active, rank = case
    p = Projection(A, active)
    N = A.shape[1]
    assert p.rank == rank
    assert p.d == N - rank
    P = p.P
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    np.testing.assert_allclose(P @ P, P, atol=1e-10)
    if A.shape[0]:
        np.testing.assert_allclose(P @ A.T, 0.0, atol=1e-9)
    # Against an independent formula: P = 1 - A^+ A.
    np.testing.assert_allclose(P, np.eye(N) - np.linalg.pinv(A, rcond=1e-9) @ A if A.size else np.eye(N), atol=1e-8)
    rng = np.random.default_rng(0)
    W = scipy.linalg.null_space(A) if A.size else np.eye(N)
    qdot = W @ rng.standard_normal(W.shape[1])
    np.testing.assert_allclose(P @ qdot, qdot, atol=1e-10)
    if A.shape[0]:
        tau_c = A.T @ rng.standard_normal(A.shape[0])
        np.testing.assert_allclose(P @ tau_c, 0.0, atol=1e-9 * max(1, np.abs(tau_c).max()))
    # P1, P2 are the active/passive columns and B selects the actuator space.
    np.testing.assert_allclose(p.P1, P[:, active], atol=0)
    np.testing.assert_allclose(p.P1.T @ qdot, qdot[active], atol=1e-10)  # eq. (13)
    assert np.allclose(p.B @ p.B, p.B) and np.trace(p.B) == len(active)


@SETTINGS
@given(constraint_case())
def test_proposition_2_and_assumption_1(case):
    A, active, _ = case
    p = Projection(A, active)
    W = scipy.linalg.null_space(A) if A.size else np.eye(A.shape[1])
    full_col_rank = p.m == 0 or (A.shape[0] >= p.m and np.linalg.matrix_rank(p.A_p, tol=1e-7) == p.m)
    if p.assumption1_margin > 1e-6 or p.assumption1_margin < 1e-12:
        assert p.assumption1 == full_col_rank
    if p.assumption1:
        # range(P1) = null(A): same dimension and P1's range inside null(A).
        assert np.linalg.matrix_rank(p.P1, tol=1e-8) == W.shape[1]
        np.testing.assert_allclose(W @ (W.T @ p.P1), p.P1, atol=1e-9)
        assert p.proposition2


def test_proposition_2_detected_failure():
    # N = 3, one constraint that only involves the active joint: A_p = 0.
    A = np.array([[1.0, 0.0, 0.0]])
    p = Projection(A, [0, 1])
    assert not p.assumption1
    assert p.assumption1_margin == 0.0
    # The passive direction e3 is in null(A) but not in range(P1).
    assert not p.proposition2
    assert p.actuation_margin < 1e-12
    alloc = p.actuator_torque(np.array([0.0, 0.0, 1.0]))
    assert alloc.status == "unreachable"
    assert alloc.tangential_error == pytest.approx(1.0)


def test_Q_is_left_inverse_solution_when_r_exceeds_m():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((2, 4))
    p = Projection(A, 3)  # n = 3, m = 1, r = 2 > m
    W = scipy.linalg.null_space(A)
    qdot = W @ rng.standard_normal(2)
    np.testing.assert_allclose(p.Q @ qdot[:3], qdot[3:], atol=1e-12)
    A_p = A[:, 3:]
    np.testing.assert_allclose(np.linalg.lstsq(A_p, -A[:, :3], rcond=None)[0], p.Q, atol=1e-12)


@SETTINGS
@given(constraint_case())
def test_min_norm_equals_reduced_dalembert_form(case):
    A, active, _ = case
    p = Projection(A, active)
    if not p.proposition2 or p.d == 0:
        return
    rng = np.random.default_rng(1)
    tau = rng.standard_normal(A.shape[1])
    tau_par = p.P @ tau
    alloc = p.actuator_torque(tau_par)
    # Reduced form with an independent null-space basis W: W_a^T tau_a = W^T tau.
    W = scipy.linalg.null_space(A) if A.size else np.eye(A.shape[1])
    W_a = W[active]
    tau_reduced = np.linalg.pinv(W_a.T) @ (W.T @ tau)
    np.testing.assert_allclose(alloc.tau_a, tau_reduced, atol=1e-8 * max(1, np.abs(tau_reduced).max()))
    # Eq. (15) and P [tau_a; 0] = tau_par.
    full = np.zeros(A.shape[1])
    full[active] = alloc.tau_a
    np.testing.assert_allclose(p.P @ full, tau_par, atol=1e-9)
    np.testing.assert_allclose(alloc.tau_a, np.linalg.pinv(p.P1) @ tau_par, atol=1e-7)
    assert alloc.status == "ok"


def _redundant_case(seed: int):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((2, 5))  # N = 5, n = 4, m = 1, d = 3, redundancy 1
    p = Projection(A, 4)
    tau_par = p.P @ rng.standard_normal(5)
    return p, tau_par


@pytest.mark.parametrize("seed", range(8))
def test_bounded_equals_min_norm_when_no_limit_active(seed):
    p, tau_par = _redundant_case(seed)
    tau0 = p.actuator_torque(tau_par).tau_a
    alloc = p.actuator_torque(tau_par, tau_max=2.0 * np.abs(tau0).max(), method="bounded")
    np.testing.assert_allclose(alloc.tau_a, tau0, atol=1e-9)
    assert alloc.status == "ok"


def _assert_bounded_kkt(Z_a: np.ndarray, b: np.ndarray, lim: float, t: np.ndarray) -> None:
    """KKT conditions of min ||t||^2 s.t. Z_a^T t = b, |t_i| <= lim: feasibility, stationarity,
    complementary slackness (multipliers only on bounds that are reached) and dual signs."""
    np.testing.assert_allclose(Z_a.T @ t, b, atol=1e-8)  # primal feasibility
    assert np.all(np.abs(t) <= lim)
    at_bound = np.abs(t) >= lim * (1 - 1e-8)
    free = ~at_bound
    # Stationarity on the free coordinates fixes nu: 2 t_F + Z_a[F] nu = 0.
    nu = np.linalg.lstsq(Z_a[free], -2 * t[free], rcond=None)[0]
    np.testing.assert_allclose(2 * t[free] + Z_a[free] @ nu, 0, atol=1e-7)
    # On the bounds: mu_i = -sign(t_i) (2 t_i + (Z_a nu)_i) must be >= 0 (pushing outwards).
    mu = -np.sign(t[at_bound]) * (2 * t[at_bound] + Z_a[at_bound] @ nu)
    assert np.all(mu >= -1e-7), mu


@pytest.mark.parametrize("seed", range(8))
def test_bounded_respects_limits_and_is_optimal(seed):
    p, tau_par = _redundant_case(seed)
    tau0 = p.actuator_torque(tau_par).tau_a
    # The smallest achievable max |tau_i| (an LP solved by scipy's HiGHS) is the feasibility edge.
    n = p.n
    c = np.r_[np.zeros(n), 1.0]
    A_ub = np.block([[np.eye(n), -np.ones((n, 1))], [-np.eye(n), -np.ones((n, 1))]])
    A_eq = np.hstack([p.Z_a.T, np.zeros((p.d, 1))])
    lp = scipy.optimize.linprog(c, A_ub=A_ub, b_ub=np.zeros(2 * n), A_eq=A_eq, b_eq=p.Z.T @ tau_par,
                                bounds=[(None, None)] * (n + 1), method="highs")
    smin = lp.x[-1]
    assert smin < np.abs(tau0).max() - 1e-6  # redundancy lets the peak go down
    lim = 0.5 * (smin + np.abs(tau0).max())
    alloc = p.actuator_torque(tau_par, tau_max=lim, method="bounded")
    assert alloc.status == "limited"
    assert np.all(np.abs(alloc.tau_a) <= lim)
    full = np.zeros(p.N)
    full[:n] = alloc.tau_a
    np.testing.assert_allclose(p.P @ full, tau_par, atol=1e-6)
    # Optimality of (16) checked directly (KKT of a convex QP, so sufficient): with the bound
    # multipliers mu >= 0 on the active bounds only, 2 t + Z_a nu + sign(t) mu = 0.
    _assert_bounded_kkt(p.Z_a, p.Z.T @ tau_par, lim, alloc.tau_a)
    # Min-max reaches the LP's level.
    mm = p.actuator_torque(tau_par, method="min-max")
    assert np.abs(mm.tau_a).max() == pytest.approx(smin, rel=1e-6)


@pytest.mark.parametrize("seed", range(8))
def test_infeasible_demand_is_clipped_never_exceeding_limits(seed):
    p, tau_par = _redundant_case(seed)
    tau0 = p.actuator_torque(tau_par).tau_a
    lim = 0.3 * np.abs(tau0).min() + 1e-3
    for method in ("bounded", "min-max", "min-norm"):
        alloc = p.actuator_torque(tau_par, tau_max=lim, method=method)
        assert np.all(np.abs(alloc.tau_a) <= lim)
        assert np.all(np.isfinite(alloc.tau_a))
    alloc = p.actuator_torque(tau_par, tau_max=lim, method="bounded")
    assert alloc.clipped and alloc.tangential_error > 0
    # The smallest tangential error within the box, by scipy's bounded least squares.
    ls = scipy.optimize.lsq_linear(p.Z_a.T, p.Z.T @ tau_par, bounds=(-lim, lim), tol=1e-12)
    best = np.linalg.norm(p.Z_a.T @ ls.x - p.Z.T @ tau_par)
    assert alloc.tangential_error == pytest.approx(best, rel=1e-5, abs=1e-8)


def test_dependent_rows_of_a_planar_weld():
    # Rows duplicated and scaled: rank 2 with r = 4.
    rng = np.random.default_rng(5)
    base = rng.standard_normal((2, 4))
    A = np.vstack([base, 3 * base[0], base[0] - base[1]])
    p = Projection(A, 3)
    assert p.rank == 2 and p.d == 2 and p.redundancy == 1
    assert p.assumption1


@pytest.mark.parametrize(
    "A, active, match",
    [
        (np.ones((2, 3)) * np.nan, 2, "A contains NaN"),
        (np.ones(3), 2, "2-D"),
        (np.ones((2, 3)), 0, "active"),
        (np.ones((2, 3)), 4, "active"),
        (np.ones((2, 3)), [0, 5], "active"),
        (np.ones((2, 3)), [], "active"),
        (np.ones((2, 3)), [1, 1], "repeated"),
    ],
)
def test_bad_input(A, active, match):
    with pytest.raises(InputError, match=match):
        Projection(A, active)


def test_bad_allocation_input():
    p = Projection(np.array([[1.0, 1.0, 1.0]]), 2)
    with pytest.raises(InputError, match="tau_par"):
        p.actuator_torque(np.ones(2))
    with pytest.raises(InputError, match="tau_par"):
        p.actuator_torque(np.array([1.0, np.inf, 0.0]))
    with pytest.raises(InputError, match="tau_max"):
        p.actuator_torque(np.ones(3), tau_max=-1.0)
    with pytest.raises(InputError, match="tau_max"):
        p.actuator_torque(np.ones(3), tau_max=[1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="method"):
        p.actuator_torque(np.ones(3), method="fastest")
