"""The compiled core's small dense algebra against numpy/scipy: the truncated SVD, the null
space with the pseudo-inverse from the same SVD, and the multiplier form of the constrained
acceleration against a KKT solve."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from projctl import _core
from projctl._kernels.layout import LawParams

# (odd and even column counts: the Jacobi sweeps' round-robin pairs leave one column out of
# each round when the count is odd; 36 x 34 is a two-legged robot's A_p)
SHAPES = [(1, 1), (3, 1), (1, 4), (2, 4), (4, 2), (6, 9), (9, 6), (5, 5), (15, 21), (21, 15), (17, 17), (36, 34),
          (35, 35)]


@pytest.mark.parametrize("shape", SHAPES)
def test_singular_values_match_lapack(shape):
    rng = np.random.default_rng(sum(shape))
    B = rng.standard_normal(shape)
    np.testing.assert_allclose(_core.testing.singular_values(B), np.linalg.svd(B, compute_uv=False), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("shape", [(2, 4), (6, 9), (15, 21), (3, 3), (4, 2), (12, 24)])
def test_null_space_spans_scipy_null_space_and_gives_the_pseudoinverse(shape):
    rng = np.random.default_rng(7)
    A = rng.standard_normal(shape)
    if shape[0] >= 3:
        A[-1] = A[0] + A[1]  # a dependent row: rank deficiency
    Z, rank, Apinv = _core.testing.null_space(A, shape[1], 1e-9)
    W = scipy.linalg.null_space(A, rcond=1e-9)
    assert rank == np.linalg.matrix_rank(A) and Z.shape[1] == W.shape[1]
    np.testing.assert_allclose(Z @ Z.T, W @ W.T, atol=1e-12)  # the same projector
    np.testing.assert_allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=1e-13)
    np.testing.assert_allclose(Apinv, np.linalg.pinv(A, rcond=1e-9), atol=1e-11)


@pytest.mark.parametrize("shape", [(2, 4), (6, 9), (15, 21), (4, 2), (5, 5)])
def test_null_space_of_full_and_nearly_deficient_rank_agree_with_the_svd_rule(shape):
    """Full row rank (the QR route), a singular value just above and just below the rule's
    threshold (the bound fails: the SVD route): the rank is the rule's, Z spans null(A)."""
    rng = np.random.default_rng(sum(shape))
    r, N = shape
    U, _ = np.linalg.qr(rng.standard_normal((r, r)))
    V, _ = np.linalg.qr(rng.standard_normal((N, N)))
    for last in (0.3, 2.5e-9, 1.5e-9):
        s = np.linspace(2.0, 0.5, min(r, N))
        s[-1] = last
        S = np.zeros((r, N))
        S[np.arange(s.size), np.arange(s.size)] = s
        A = U @ S @ V.T
        Z, rank, Apinv = _core.testing.null_space(A, N, 1e-9)
        expected = int(np.sum(s > 1e-9 * max(1.0, s[0])))
        assert rank == expected
        assert Z.shape == (N, N - rank)
        np.testing.assert_allclose(A @ Z, 0.0, atol=1e-8)
        np.testing.assert_allclose(Z.T @ Z, np.eye(N - rank), atol=1e-12)


@pytest.mark.parametrize("shape", [(3, 1), (2, 1), (3, 2), (6, 3), (1, 3), (14, 12)])
def test_thin_svd_truncates_like_pinv(shape):
    rng = np.random.default_rng(3)
    B = rng.standard_normal(shape)
    U, s, Vt = _core.testing.thin_svd(B, 1e-9)
    np.testing.assert_allclose(Vt.T @ np.diag(1.0 / s) @ U.T, np.linalg.pinv(B), atol=1e-12)
    B[:, -1] = 0.0 if shape[1] > 1 else B[:, -1]
    U, s, Vt = _core.testing.thin_svd(B, 1e-9)
    assert s.size == np.linalg.matrix_rank(B)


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
    for fn in (_core.constrained_qdd, _core.testing.constrained_qdd_projected):
        np.testing.assert_allclose(fn(M, h, tau, A, Adot, phi, qdot, alpha, beta, 1e-9), expected, rtol=1e-10,
                                   atol=1e-10)
    np.testing.assert_allclose(_core.constrained_qdd(M, h, tau, np.zeros((0, N)), np.zeros(0), np.zeros(0), qdot,
                                                     alpha, beta, 1e-9), np.linalg.solve(M, tau - h), rtol=1e-12)


def test_the_rank_rule_is_the_one_of_core_tolerance():
    from projctl.core import tolerance

    values = [0.0, 1e-300, 0.5, 1.0, 2.0, 1e300, np.inf, np.nan]
    for s_max in values:
        for rtol in (1e-9, 1e-3):
            a, b = _core.threshold(s_max, rtol), tolerance.threshold(s_max, rtol)
            assert a == b or (np.isnan(a) and np.isnan(b))
    for error in values:
        for demand in values:
            assert _core.is_exact(error, demand) == tolerance.is_exact(error, demand)
    assert (_core.DEFAULT_RTOL, _core.EXACT_RTOL) == (tolerance.DEFAULT_RTOL, tolerance.EXACT_RTOL)


# (n below, at and past the substitutions' blocks of four columns, with the remainders 1-3)
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 9, 18, 37])
@pytest.mark.parametrize("which", list(_core.testing.Triangle))
def test_triangular_solve_against_scipy(n, which):
    """Each of the six substitutions, on one and on three right-hand sides, with T's leading
    dimension larger than n (a tall QR's R), against scipy's solve_triangular."""
    rng = np.random.default_rng(100 * n + list(_core.testing.Triangle).index(which))
    T = rng.standard_normal((n + 3, n + 1))
    T[np.arange(n), np.arange(n)] += np.where(rng.random(n) < 0.5, -4.0, 4.0)  # (well conditioned)
    square = T[:n, :n]
    lower = which in (_core.testing.Triangle.LOWER, _core.testing.Triangle.UNIT_LOWER, _core.testing.Triangle.LOWER_TRANSPOSED,
                      _core.testing.Triangle.UNIT_LOWER_TRANSPOSED)
    unit = which in (_core.testing.Triangle.UNIT_LOWER, _core.testing.Triangle.UNIT_LOWER_TRANSPOSED)
    transposed = which in (_core.testing.Triangle.LOWER_TRANSPOSED, _core.testing.Triangle.UNIT_LOWER_TRANSPOSED,
                           _core.testing.Triangle.UPPER_TRANSPOSED)
    for k in (1, 3):
        B = rng.standard_normal((n, k))
        expected = scipy.linalg.solve_triangular(square, B, lower=lower, unit_diagonal=unit,
                                                 trans="T" if transposed else "N")
        got = _core.testing.triangular_solve(np.asfortranarray(T), which, B)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_rotation_log_is_pinocchios_log3():
    """The frame maps' rotation vector against Pinocchio's log3 (and against the exponential's
    own argument) from 1e-9 rad to pi: the small-angle series, atan2 below pi / 2, and
    Pinocchio's log3 from there on; also on a rotation a rounding away from orthonormal."""
    import pinocchio as pin

    rng = np.random.default_rng(11)
    for angle in np.concatenate([np.logspace(-9, 0, 40), np.linspace(1.0, np.pi - 1e-6, 25), [np.pi / 2]]):
        axis = rng.standard_normal(3)
        w = angle * axis / np.linalg.norm(axis)
        R = pin.exp3(w)
        got = _core.testing.rotation_log(R)
        np.testing.assert_allclose(got, pin.log3(R), rtol=1e-11, atol=1e-15)
        np.testing.assert_allclose(got, w, rtol=1e-11, atol=1e-15)
    R = pin.exp3(np.array([1e-3, -2e-3, 5e-4])) * (1.0 + 1e-15)
    np.testing.assert_allclose(_core.testing.rotation_log(R), pin.log3(R), rtol=1e-12, atol=1e-16)


def test_the_type_stub_is_the_modules(tmp_path):
    """src/projctl/_core.pyi (for type checkers) is what nanobind's stub generator writes for
    the installed module: regenerate it with
    ``python -m nanobind.stubgen -m projctl._core -o src/projctl/_core.pyi`` after changing
    cpp/python/module.cpp."""
    from pathlib import Path

    stubgen = pytest.importorskip("nanobind.stubgen", reason="nanobind (a test extra) is not installed")
    out = tmp_path / "_core.pyi"
    stubgen.main(["-m", "projctl._core", "-o", str(out), "-q"])
    committed = Path(__file__).resolve().parents[1] / "src" / "projctl" / "_core.pyi"
    assert out.read_text() == committed.read_text(), "src/projctl/_core.pyi is stale: regenerate it"


def _split_case(kind: str, rng: np.random.Generator) -> tuple[np.ndarray, list[int], list[int]]:
    """A (r x N) with its active and passive columns (interleaved, as in a real tree):
    "square" (r = m, a fully actuated mechanism), "blocks" (square, in three independent
    blocks with shuffled rows and columns), "tall" (r > m, rank m: redundant closure rows),
    "redundant" (r > m, rank r: redundant actuation), "redundant blocks" (two such legs, shuffled),
    "eliminated legs" (two such legs, one with a square A_p block and a row of motors only),
    "coupled legs" (the same, the first leg's passive joints in two A_p blocks),
    "ill" (sigma_min(A_p) = 1e-4, so
    ||A_p^+ A_a|| is near 1e4: the Cholesky QR's second pass) and "near" (sigma_min(A_p) at
    the rank rule's threshold)."""
    n, m = 4, 6
    r = m if kind in ("square", "near", "ill", "blocks") else 8 if kind.endswith("legs") else 9
    N = n + m
    passive = [1, 2, 4, 5, 7, 9]
    active = [j for j in range(N) if j not in passive]
    A = np.zeros((r, N))
    if kind in ("near", "ill"):
        U, _ = np.linalg.qr(rng.standard_normal((r, r)))
        V, _ = np.linalg.qr(rng.standard_normal((m, m)))
        s = np.linspace(2.0, 0.5, m)
        # near: above 1e-9 max(1, s_max) of A_p, not of ||A||_F, so the bound must defer
        s[-1] = 1.5e-9 if kind == "near" else 1e-4
        A[:, passive] = U @ np.diag(s) @ V.T
        A[:, active] = rng.standard_normal((r, n))
        return A, active, passive
    if kind == "eliminated legs":
        # Two redundantly actuated legs whose passive joints are eliminated through their A_p
        # blocks' factorizations: a square block plus a row of motors only, and a tall block
        A[np.ix_([0, 3], [0, 1, 2, 3])] = rng.standard_normal((2, 4))
        A[np.ix_([5], [0, 3])] = rng.standard_normal((1, 2))
        A[np.ix_([1, 2, 4, 6, 7], [4, 5, 6, 7, 8, 9])] = rng.standard_normal((5, 6))
        return A, active, passive
    if kind == "coupled legs":  # the first leg's two passive joints joined only through its motors: its QR
        A[np.ix_([0], [0, 1])] = rng.standard_normal((1, 2))
        A[np.ix_([3], [2, 3])] = rng.standard_normal((1, 2))
        A[np.ix_([5], [0, 3])] = rng.standard_normal((1, 2))
        A[np.ix_([1, 2, 4, 6, 7], [4, 5, 6, 7, 8, 9])] = rng.standard_normal((5, 6))
        return A, active, passive
    if kind == "redundant blocks":  # two independent redundantly actuated legs, shuffled: QR per leg
        legs = (([0, 3, 5, 7], [0, 2, 3, 6, 9]), ([1, 2, 4, 6, 8], [1, 4, 5, 7, 8]))  # (rows, columns)
        for rows, cols in legs:
            A[np.ix_(rows, cols)] = rng.standard_normal((len(rows), len(cols)))
        return A, active, passive
    Ap = rng.standard_normal((r, m))
    if kind == "blocks":  # three independent legs, rows and columns shuffled: an LU per block
        Ap = np.zeros((r, m))
        for rows, cols in (([0, 3], [1, 4]), ([1, 5], [0, 2]), ([2, 4], [3, 5])):
            Ap[np.ix_(rows, cols)] = rng.standard_normal((2, 2))
    A[:, passive] = Ap
    A[:, active] = Ap @ rng.standard_normal((m, n)) if kind == "tall" else rng.standard_normal((r, n))
    return A, active, passive


@pytest.mark.parametrize(("kind", "route"), [("square", 2), ("blocks", 2), ("tall", 2), ("ill", 2), ("redundant", 1),
                                           ("redundant blocks", 3), ("eliminated legs", 3), ("coupled legs", 3),
                                           ("near", 1)])
def test_passive_route_gives_the_rules_null_space_and_pseudoinverse(kind, route):
    """The law's null space by eliminating the passive joints (route 2) where sigma(A_p)
    certifies rank(A) = m, else by legs (route 3: each leg's passive joints eliminated through
    its A_p block where they make one, else the leg's QR), else the QR or SVD route: each time
    the rank, the projector and A^+ b of numpy's SVD with the same rule."""
    rng = np.random.default_rng(len(kind))
    A, active, passive = _split_case(kind, rng)
    b = rng.standard_normal(A.shape[0])
    Z, rank, used, x, eliminated, columns = _core.testing.null_space_split(A, active, passive, 1e-9, b)
    s = np.linalg.svd(A, compute_uv=False)
    expected_rank = int(np.sum(s > 1e-9 * max(1.0, s[0])))
    assert rank == expected_rank and used == route
    # on the QR route by legs, a leg's passive joints are eliminated through its A_p block
    # where they are one block of A_p (else that leg's A_b^T takes a QR)
    assert eliminated == {"redundant blocks": 2, "eliminated legs": 2, "coupled legs": 1}.get(kind, 0)
    W = scipy.linalg.null_space(A, rcond=1e-9 * max(1.0, s[0]) / s[0])
    np.testing.assert_allclose(Z @ Z.T, W @ W.T, atol=1e-10)
    np.testing.assert_allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=1e-13)
    pinv = np.linalg.pinv(A, rcond=1e-9 * max(1.0, s[0]) / s[0])
    np.testing.assert_allclose(x, pinv @ b, atol=1e-9 * max(1.0, np.linalg.norm(pinv @ b)))
    if rank == A.shape[0]:
        np.testing.assert_allclose(columns, pinv, atol=1e-9 * max(1.0, np.abs(pinv).max()))


def _hub_case(kind: str, rng) -> tuple[np.ndarray, list[int]]:
    """A (r x N) of legs that share only the hub's columns (a floating base's, here 3 of
    them, shuffled among the others), with round-off-sized entries in the hub's columns of a
    leg's own rows, as a closure inside a leg leaves there. "wide": two legs with more joints
    than rows, "square": two legs rigid once the base is held, "tall": a square leg and a leg
    with a row more than its joints (the hub then carries that row's constraint, as
    disney_robot's), "rank deficient": the tall leg's extra row a combination of the others."""
    hub = [2, 7, 11]
    N = 16
    rest = [c for c in range(N) if c not in hub]
    legs = {"wide": ((5, 7), (4, 6)), "square": ((6, 6), (7, 7)), "tall": ((7, 7), (7, 6)),
            "rank deficient": ((7, 7), (7, 6))}[kind]
    A = np.zeros((sum(rb for rb, _ in legs), N))
    row = col = 0
    perm = rng.permutation(len(rest))  # (a leg's joints scattered over the columns)
    for rb, mb in legs:
        cols = [rest[perm[j]] for j in range(col, col + mb)]
        A[np.ix_(range(row, row + rb), cols)] = rng.standard_normal((rb, mb))
        A[row:row + 2, hub] = 1e-15 * rng.standard_normal((2, len(hub)))  # (a loop's round-off)
        A[row + 2:row + rb, hub] = rng.standard_normal((rb - 2, len(hub)))  # (a foot's rows)
        row += rb
        col += mb
    if kind == "rank deficient":
        A[-1] = A[-3] - 2.0 * A[-2]
    return A[rng.permutation(A.shape[0])], hub


@pytest.mark.parametrize("hub_qr", [True, False])
@pytest.mark.parametrize(("kind", "route", "legs"), [("wide", 4, 0), ("square", 4, 2), ("tall", 4, 2),
                                                     ("rank deficient", 0, 0)])
def test_hub_route_gives_the_rules_null_space_and_pseudoinverse(kind, route, legs, hub_qr):
    """The null space through the hub (route 4) where its bound certifies full row rank, else
    the SVD: with A_p's HubQR (the law's margin makes it where A_p is tall with the hub's
    columns), each leg's passive joints eliminated through it ("square", "tall"; the "wide"
    legs have more passive joints than rows: no HubQR); without it, each leg's QR and the hub's
    own constraint from a tall leg. Either way: the rank, the projector and A^+ b of numpy's
    SVD with the same rule, A^+'s columns, and a particular solution X0 of A X0 = I that
    differs from A^+ by a part in null(A) alone."""
    rng = np.random.default_rng(len(kind) + 40)
    A, hub = _hub_case(kind, rng)
    N = A.shape[1]
    passive = [c for c in range(N) if c % 3]
    active = [c for c in range(N) if c not in passive]
    b = rng.standard_normal(A.shape[0])
    Z, rank, used, x, eliminated, columns = _core.testing.null_space_split(A, active, passive, 1e-9, b, hub,
                                                                           hub_qr=hub_qr)
    s = np.linalg.svd(A, compute_uv=False)
    expected_rank = int(np.sum(s > 1e-9 * max(1.0, s[0])))
    assert rank == expected_rank and used == route
    assert eliminated == (legs if hub_qr else 0)
    W = scipy.linalg.null_space(A, rcond=1e-9 * max(1.0, s[0]) / s[0])
    np.testing.assert_allclose(Z @ Z.T, W @ W.T, atol=1e-10)
    np.testing.assert_allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=1e-13)
    pinv = np.linalg.pinv(A, rcond=1e-9 * max(1.0, s[0]) / s[0])
    np.testing.assert_allclose(x, pinv @ b, atol=1e-9 * max(1.0, np.linalg.norm(pinv @ b)))
    if rank == A.shape[0]:  # A^+'s columns at once (a step's contacts' rows)
        scale = max(1.0, np.abs(pinv).max())
        np.testing.assert_allclose(columns, pinv, atol=1e-9 * scale)
        X0 = _core.testing.null_space_split(A, active, passive, 1e-9, b, hub, hub_qr=hub_qr, particular=True)[5]
        np.testing.assert_allclose(A @ X0, np.eye(A.shape[0]), atol=1e-9 * scale)
        np.testing.assert_allclose(X0 - W @ (W.T @ X0), pinv, atol=1e-9 * scale)
    Z0, rank0, _, x0, _, _ = _core.testing.null_space_split(A, active, passive, 1e-9, b)
    assert rank0 == rank
    np.testing.assert_allclose(Z @ Z.T, Z0 @ Z0.T, atol=1e-12)


def _tall_hub_case(rng, free_row: bool = False) -> tuple[np.ndarray, list[int]]:
    """A_p of two legs on a floating base (hub: 3 columns, shuffled in): each leg's passive
    joints a tall block (more rows than joints), the hub's columns in every leg's rows; with
    `free_row`, a row on the hub alone."""
    hub = [1, 6, 9]
    m = 14
    rest = [c for c in range(m) if c not in hub]
    rows = 7 + 7 + free_row
    B = np.zeros((rows, m))
    B[np.ix_(range(7), [rest[j] for j in (0, 2, 4, 5, 7)])] = rng.standard_normal((7, 5))
    B[np.ix_(range(7, 14), [rest[j] for j in (1, 3, 6, 8, 9, 10)])] = rng.standard_normal((7, 6))
    B[:, hub] = rng.standard_normal((rows, 3))
    B[0, hub] = 1e-15  # (a loop's round-off)
    return B[rng.permutation(rows)], hub


@pytest.mark.parametrize("free_row", [False, True])
def test_hub_qr_is_a_qr_of_the_permuted_matrix(free_row):
    """HubQR, leg by leg: R is upper triangular with R^T R = (B P)^T (B P) for its column
    order P, and its least squares equal numpy's lstsq."""
    rng = np.random.default_rng(7 + free_row)
    B, hub = _tall_hub_case(rng, free_row)
    y = rng.standard_normal(B.shape[0])
    R, order, x = _core.testing.hub_qr(B, hub, y)
    assert sorted(order) == list(range(B.shape[1])) and order[-3:] == hub
    np.testing.assert_array_equal(np.tril(R, -1), 0.0)
    Bp = B[:, order]
    np.testing.assert_allclose(R.T @ R, Bp.T @ Bp, atol=1e-12 * np.linalg.norm(B) ** 2)
    np.testing.assert_allclose(x, np.linalg.lstsq(B, y, rcond=None)[0], atol=1e-12)
    # a leg with more joints than rows (three more joints in the first leg's rows): not the form
    leg = np.flatnonzero(B[:, [c for c in range(B.shape[1]) if c not in hub][0]])
    extra = np.zeros((B.shape[0], 3))
    extra[leg] = rng.standard_normal((len(leg), 3))
    assert _core.testing.hub_qr(np.hstack([B, extra]), hub, y) is None


def test_margin_and_estimator_through_the_hub_equal_numpy():
    """The law's Assumption 1 margin through the hub's QR equals LAPACK's sigma_min(A_p),
    and the estimator's feedforward q_p_dot = -A_p^+ A_a q_a_dot through it equals numpy's
    least squares, on the two-leg floating robot standing (the base's columns a hub)."""
    from projctl.model.files import load_robot
    from projctl.model.legged import base_coordinates
    from projctl.testing.robots import two_leg_robot
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        mech = load_robot(two_leg_robot(tmp))
    hub = base_coordinates(mech)
    _, A = mech.constraints(mech.home)
    active, passive = mech.active.tolist(), mech.passive.tolist()
    ap_hub = [passive.index(c) for c in hub]
    Ap = A[:, passive]
    assert _core.testing.hub_qr(Ap, ap_hub, np.zeros(A.shape[0])) is not None  # (the route under test)
    N, k = A.shape[1], 6
    rng = np.random.default_rng(3)
    L = rng.standard_normal((k, N))
    law = LawParams("consistent", 100.0 * np.eye(k), 20.0 * np.eye(k), 0.0, 1e-9, active, passive, hub)
    M = np.eye(N) + 0.1 * np.ones((N, N))
    z = np.zeros(N)
    sc = _core.control_step(M, z, z, A, np.zeros(A.shape[0]), z, L, np.zeros(k), np.zeros(k), np.zeros(k),
                            np.zeros(k), np.zeros(k), law)[4]
    assert sc[1] == pytest.approx(np.linalg.svd(Ap, compute_uv=False)[-1], rel=1e-10)
    qdot_a = rng.standard_normal(len(active))
    expected = -np.linalg.lstsq(Ap, A[:, active] @ qdot_a, rcond=None)[0]
    _, qdot_p = _core.estimator_step(A, np.zeros(A.shape[0]), np.zeros((A.shape[0], A.shape[0])), 1e-3, qdot_a,
                                     active, passive, False, 1e-9, hub)
    np.testing.assert_allclose(qdot_p, expected, atol=1e-10)


def test_hub_must_name_coordinates():
    """A hub entry outside the mechanism's coordinates is refused by name."""
    with pytest.raises(ValueError, match="hub"):
        LawParams("consistent", np.eye(1), np.eye(1), 0.0, 1e-9, [0], [1, 2], [5])


def _with_singular_values(rng, m: int, n: int, s) -> tuple[np.ndarray, np.ndarray]:
    """B = U diag(s) V^T (m x n) with random orthogonal U, V; returns (B, V)."""
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    S = np.zeros((m, n))
    S[np.arange(n), np.arange(n)] = s
    return U @ S @ V.T, V


@pytest.mark.parametrize("shape", [(1, 1), (4, 1), (3, 2), (6, 6), (15, 15), (18, 18), (21, 15)])
def test_singular_extremes_along_a_path_equal_lapack(shape):
    """The margin's certified smallest singular value, step after step along a smooth path of
    matrices (subspace inverse iteration through B's factorization, bounded by Kato-Temple
    with the gap from Weyl's inequality), equals LAPACK's to the bound's 5e-11 relative; the
    bound on sigma_max is a lower bound, within the path's drift of sigma_max."""
    rng = np.random.default_rng(sum(shape))
    B0 = rng.standard_normal(shape)
    D = rng.standard_normal(shape)
    extremes = _core.testing.Extremes()
    bounded = 0
    for k in range(40):
        B = np.asfortranarray(B0 + 1e-3 * k * D)
        smin, smax, bound = extremes(B)
        bounded += bound
        s = np.linalg.svd(B, compute_uv=False)
        assert smin == pytest.approx(s[-1], rel=5e-11, abs=1e-14)
        assert smax <= s[0] * (1 + 1e-12) and smax >= 0.5 * s[0]  # (a lower bound up to rounding)
    if shape[1] > 2:
        warm = extremes.warm
        np.testing.assert_allclose(warm.T @ warm, np.eye(shape[1]), atol=1e-13)  # still orthogonal
    assert bounded >= 30  # the route under test answered (the first step is a cold SVD)


@pytest.mark.parametrize("s_small", [[1e-3, 1e-3 * (1 + 1e-9)], [1e-12, 0.5], [0.0, 0.4]])
def test_singular_extremes_near_repeated_tiny_or_zero(s_small):
    """A smallest singular value nearly repeated, tiny or zero: the bound cannot separate it
    (the gap or the value is below the rounding of the residual), or the factorization is
    singular, and the full SVD answers. Either way the value is LAPACK's (to rounding,
    eps ||B||, where it is tiny), on the first call (a cold SVD) and the next ones (warm)."""
    rng = np.random.default_rng(5)
    s = np.array(sorted([2.0, 1.5, 1.0, 0.8] + s_small, reverse=True))
    for rows in (s.size, 8):
        B, _ = _with_singular_values(rng, rows, s.size, s)
        B = np.asfortranarray(B)
        extremes = _core.testing.Extremes()
        exact = np.linalg.svd(B, compute_uv=False)
        for _ in range(3):
            smin, smax, bound = extremes(B)
            assert smin == pytest.approx(exact[-1], rel=1e-8, abs=1e-15)
            assert smax == pytest.approx(exact[0], rel=1e-6)
            assert not bound
            # the full SVD's vectors, the next one's warm start, stay orthogonal (a zero singular
            # value's vector is the complement of the others')
            warm = extremes.warm
            np.testing.assert_allclose(warm.T @ warm, np.eye(s.size), atol=1e-13)


def test_singular_extremes_from_a_poor_start_or_after_a_jump():
    """From vectors far from B's (random orthonormal columns) the iteration may still converge
    and be certified, or the full SVD answers; after a jump to an unrelated matrix, Weyl's bound
    on the gap fails: a square C (an LU, no R for the trace bound) takes the full SVD, a tall
    one may still be certified by the trace bound. The value is LAPACK's either way."""
    rng = np.random.default_rng(9)
    for n in (3, 6, 12):
        for rows in (n, n + 2):
            B = np.asfortranarray(rng.standard_normal((rows, n)))
            s = np.linalg.svd(B, compute_uv=False)
            extremes = _core.testing.Extremes()
            extremes(B)
            extremes.X = np.linalg.qr(rng.standard_normal((n, min(n, 3))))[0]
            smin, smax, _ = extremes(B)
            assert smin == pytest.approx(s[-1], rel=5e-11)
            assert s[0] * 0.3 <= smax <= s[0] * (1 + 1e-12)
            C = np.asfortranarray(rng.standard_normal((rows, n)))
            smin, _, bound = extremes(C)
            if rows == n:
                assert not bound
            assert smin == pytest.approx(np.linalg.svd(C, compute_uv=False)[-1], rel=5e-11 if bound else 1e-12)


def _turning(rng, m: int, n: int, s, angle: float, steps: int):
    """B_k = U_k diag(s) V_k^T (m x n) with U_k, V_k turned by `angle` [rad] a step about random
    axes: singular values fixed, the matrix moving by about angle ||B||_F a step."""
    from scipy.linalg import expm

    U0, V0 = np.linalg.qr(rng.standard_normal((m, m)))[0], np.linalg.qr(rng.standard_normal((n, n)))[0]
    KU, KV = rng.standard_normal((m, m)), rng.standard_normal((n, n))
    KU, KV = (KU - KU.T) / np.linalg.norm(KU - KU.T, 2), (KV - KV.T) / np.linalg.norm(KV - KV.T, 2)
    S = np.zeros((m, n))
    S[np.arange(n), np.arange(n)] = s
    return [np.asfortranarray(U0 @ expm(k * angle * KU) @ S @ (V0 @ expm(k * angle * KV)).T) for k in range(steps)]


def test_singular_extremes_certified_by_the_trace_where_weyl_has_closed():
    """A tall B moving fast (Weyl's gap s_2 - ||B - B_0||_F gone within a few steps) whose
    smallest singular value dominates sum_i 1 / sigma_i^2: the trace bound on lambda_2 keeps
    certifying it, and sigma_max's bound (a power step where Weyl's has fallen by 10 %) stays
    within 20 % of sigma_max.
    With the two next ones close to it, the trace bounds nothing and the full SVD answers.
    The value is LAPACK's throughout."""
    rng = np.random.default_rng(21)
    s = np.array([3.0, 2.0, 1.5, 1.0, 0.8, 0.5, 0.05])
    path = _turning(rng, 10, 7, s, 0.03, 40)
    assert np.linalg.norm(path[5] - path[0]) > s[-2] - s[-1]  # (Weyl's gap closed by step 5)
    extremes = _core.testing.Extremes()
    answered = []
    for B in path:
        smin, smax, bound = extremes(B)
        answered.append(bound)
        assert smin == pytest.approx(s[-1], rel=5e-11)
        assert 0.8 * s[0] <= smax <= s[0] * (1 + 1e-12)
    assert sum(answered[5:]) == len(path) - 5
    crowded = np.array([3.0, 2.0, 1.0, 0.06, 0.055, 0.05])  # sum of 1 / sigma^2 beyond the smallest > 1 / 0.05^2
    extremes = _core.testing.Extremes()
    answered = []
    for B in _turning(rng, 9, 6, crowded, 0.03, 12):
        smin, _, bound = extremes(B)
        answered.append(bound)
        assert smin == pytest.approx(crowded[-1], rel=5e-11)
    assert not any(answered[3:])


def test_singular_extremes_where_the_two_smallest_cross():
    """Along a path on which the two smallest singular values cross, the certified value
    follows the smaller one: near the crossing the gap closes and the full SVD answers."""
    rng = np.random.default_rng(11)
    n = 6
    U = np.linalg.qr(rng.standard_normal((n, n)))[0]
    V = np.linalg.qr(rng.standard_normal((n, n)))[0]
    extremes = _core.testing.Extremes()
    answered = []
    for t in np.linspace(0.0, 1.0, 41):
        s = np.array([2.0, 1.5, 1.0, 0.8, 0.3 + 0.2 * t, 0.5 - 0.2 * t])
        B = np.asfortranarray(U @ np.diag(s) @ V.T)
        smin, _, bound = extremes(B)
        answered.append(bound)
        assert smin == pytest.approx(s.min(), rel=5e-11)
    assert not all(answered) and sum(answered) >= 20
