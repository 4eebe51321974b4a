"""The small dense kernels against numpy/scipy: the Jacobi SVD, the null space from A^T,
the truncated SVD solve, and the multiplier form of the constrained acceleration."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from projctl._kernels import dynamics, linalg

SHAPES = [(1, 1), (3, 1), (1, 4), (2, 4), (4, 2), (6, 9), (9, 6), (5, 5), (15, 21)]


@pytest.mark.parametrize("shape", SHAPES)
def test_jacobi_svd_matches_lapack(shape):
    rng = np.random.default_rng(sum(shape))
    B = rng.standard_normal(shape)
    s, U, V = linalg.jacobi_svd(B)
    kk = min(shape)
    np.testing.assert_allclose(s[:kk], np.linalg.svd(B, compute_uv=False), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(B @ V, U * s, atol=1e-12)
    np.testing.assert_allclose(V.T @ V, np.eye(shape[1]), atol=1e-13)


@pytest.mark.parametrize("shape", [(2, 4), (6, 9), (15, 21), (3, 3), (4, 2)])
def test_null_space_spans_scipy_null_space_and_gives_the_pseudoinverse(shape):
    rng = np.random.default_rng(7)
    A = rng.standard_normal(shape)
    if shape[0] >= 3:
        A[-1] = A[0] + A[1]  # a dependent row: rank deficiency
    Z, rank, tol, Ur, sr, Vtr = linalg.null_space(A, shape[1], 1e-9)
    W = scipy.linalg.null_space(A, rcond=1e-9)
    assert rank == np.linalg.matrix_rank(A) and Z.shape[1] == W.shape[1]
    np.testing.assert_allclose(Z @ Z.T, W @ W.T, atol=1e-12)  # the same projector
    np.testing.assert_allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=1e-13)
    b = rng.standard_normal(shape[0])
    np.testing.assert_allclose(linalg.pinv_apply(Ur, sr, Vtr, b), np.linalg.pinv(A, rcond=1e-9) @ b, atol=1e-11)


@pytest.mark.parametrize("shape", [(3, 1), (2, 1), (3, 2), (6, 3), (1, 3)])
def test_svd_solve_truncates_like_pinv(shape):
    rng = np.random.default_rng(3)
    B = rng.standard_normal(shape)
    U, s, Vt, s_all = linalg.svd_truncated(B, 1e-9)
    np.testing.assert_allclose(s_all, np.linalg.svd(B, compute_uv=False), rtol=1e-12)
    np.testing.assert_allclose(Vt.T @ np.diag(1.0 / s) @ U.T, np.linalg.pinv(B), atol=1e-12)


def test_constrained_qdd_multipliers_against_kkt_solve():
    rng = np.random.default_rng(11)
    N, r = 6, 3
    X = rng.standard_normal((N, N))
    M = X @ X.T + N * np.eye(N)
    A = rng.standard_normal((r, N))
    h, tau, Adot, phi, qdot = (rng.standard_normal(k) for k in (N, N, r, r, N))
    alpha, beta = 2.0, 3.0
    K = np.block([[M, -A.T], [A, np.zeros((r, r))]])
    rhs = np.concatenate([tau - h, -Adot - 2 * alpha * A @ qdot - beta**2 * phi])
    expected = np.linalg.solve(K, rhs)[:N]
    np.testing.assert_allclose(dynamics.constrained_qdd(M, h, tau, A, Adot, phi, qdot, alpha, beta, 1e-9), expected,
                               rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(dynamics.constrained_qdd(M, h, tau, np.zeros((0, N)), np.zeros(0), np.zeros(0), qdot,
                                                  alpha, beta, 1e-9), np.linalg.solve(M, tau - h), rtol=1e-12)
