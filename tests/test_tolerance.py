"""The one tolerance rule (projctl.core.tolerance), and the compiled kernels deciding exactly as
the projection core does at the decision boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from projctl import Projection
from projctl import _core
from projctl._kernels.layout import SC_A1, SC_ACTUATION, SC_RANK
from projctl.core import tolerance

RTOL = tolerance.DEFAULT_RTOL
FACTORS = [0.5, 0.8, 1.25, 2.0]  # sigma within a factor 2 of the threshold, on both sides


def _with_singular_values(rng, rows, cols, s):
    U, _ = np.linalg.qr(rng.standard_normal((rows, rows)))
    V, _ = np.linalg.qr(rng.standard_normal((cols, cols)))
    S = np.zeros((rows, cols))
    S[np.arange(len(s)), np.arange(len(s))] = s
    return U @ S @ V.T


def _kernel_step(A, active, passive):
    """The compiled control step on A (unit dynamics, a one-row task), its scalars."""
    N = A.shape[1]
    L = np.ones((1, N)) / math.sqrt(N)
    z = np.zeros(1)
    out = _core.control_step(np.eye(N), np.zeros(N), np.zeros(N), A, np.zeros(A.shape[0]), np.zeros(N), L,
                             z, z, z, z, z, _core.LawParams("consistent", np.eye(1), np.eye(1), 0.0, RTOL,
                                                            list(active), list(passive)))
    return out[4]


@pytest.mark.parametrize("factor", FACTORS)
def test_assumption1_margin_agrees_at_the_threshold(factor):
    """A_p with sigma_min = factor x threshold: the core's margin (Jacobi SVD) and Projection's
    (LAPACK SVD) agree to 1e-6 relative, and so do their decisions."""
    rng = np.random.default_rng(int(factor * 100))
    s_max = 1.5
    sigma = factor * tolerance.threshold(s_max, RTOL)
    A_p = _with_singular_values(rng, 3, 3, [s_max, 0.7, sigma])
    A = np.hstack([rng.standard_normal((3, 2)), A_p])
    proj = Projection(A, [0, 1])
    sc = _kernel_step(A, [0, 1], [2, 3, 4])
    assert proj.assumption1_margin == pytest.approx(sigma, rel=1e-6)
    assert sc[SC_A1] == pytest.approx(proj.assumption1_margin, rel=1e-6)
    assert proj.assumption1 == (factor > 1)
    assert (sc[SC_A1] > tolerance.threshold(s_max, RTOL)) == proj.assumption1


@pytest.mark.parametrize("factor", FACTORS)
def test_rank_of_A_agrees_at_the_threshold(factor):
    rng = np.random.default_rng(int(factor * 10))
    s_max = 3.0
    sigma = factor * tolerance.threshold(s_max, RTOL)
    A = _with_singular_values(rng, 3, 6, [s_max, 1.0, sigma])
    proj = Projection(A, [0, 1, 2, 3])
    _, rank, _ = _core.testing.null_space(A, 6, RTOL)
    assert proj.rank == rank == (3 if factor > 1 else 2)
    assert _kernel_step(A, [0, 1, 2, 3], [4, 5])[SC_RANK] == proj.rank


def test_actuation_margin_agrees_with_projection():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((2, 5))
    proj = Projection(A, [0, 1, 2])
    sc = _kernel_step(A, [0, 1, 2], [3, 4])
    assert sc[SC_ACTUATION] == pytest.approx(proj.actuation_margin, rel=1e-10)


def test_the_gram_route_would_misread_the_boundary():
    """Why margins come from an SVD: sqrt(eig(A_p^T A_p)) of a sigma of 1e-10 is off by far more
    than the factor the decision needs."""
    rng = np.random.default_rng(0)
    A_p = _with_singular_values(rng, 3, 3, [1.5, 0.7, 1e-10])
    gram = math.sqrt(max(np.linalg.eigvalsh(A_p.T @ A_p)[0], 0.0))
    svd = _core.testing.singular_values(A_p)[2]
    assert svd == pytest.approx(1e-10, rel=1e-6)
    assert abs(gram - 1e-10) > 1e-11  # the Gram route: 10% off or worse


@pytest.mark.parametrize("error, demand", [(0.0, 0.0), (1e-9, 0.5), (1.1e-9, 0.5), (1e-6, 1e3), (1.1e-6, 1e3),
                                           (math.inf, math.inf), (math.nan, 1.0), (0.0, math.nan), (1.0, math.inf)])
def test_exact_rule_is_the_same_compiled(error, demand):
    expected = error <= 1e-9 * max(1.0, demand) and math.isfinite(demand) and not math.isnan(error)
    assert tolerance.is_exact(error, demand) == expected
    assert _core.is_exact(error, demand) == expected


def test_rank_and_pinv_follow_the_rule():
    s = np.array([2.0, 1.0, 2.1e-9, 1.9e-9])
    assert tolerance.rank(s, RTOL) == 3  # threshold 2e-9
    rng = np.random.default_rng(1)
    B = _with_singular_values(rng, 4, 4, s)
    P = tolerance.pinv(B, RTOL)
    np.testing.assert_allclose(P @ B @ P, P, atol=1e-3)  # a generalized inverse of rank 3
    assert np.linalg.matrix_rank(P, tol=1e-6) == 3
    assert tolerance.smallest_singular_value(B, 4) == pytest.approx(1.9e-9, rel=1e-5)
    assert tolerance.smallest_singular_value(B[:2], 4) == 0.0
    assert tolerance.smallest_singular_value(B, 0) == math.inf
