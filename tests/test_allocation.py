"""The allocations of redundant actuation (core/allocation.py, core/projection.py): weighted
minimum norm, preload, the internal preload, the internal basis N and its constraint forces.
Each is checked against optimality conditions written out here and against scipy's solvers
on the same problem, never against the solver's own success flag."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from projctl import InputError, Projection
from projctl.core.allocation import AllocationOptions, Preload, WarmStart, allocate_reduced
from projctl.testing.allocation import reference_reduced_problem as reduced_problem


def _case(seed: int, redundancy: int = 2):
    """A random Jacobian with N = 7, r = 3 (d = 4) and n = 4 + redundancy motors, and a tangential torque."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((3, 7))
    p = Projection(A, list(range(4 + redundancy)))
    tau_par = p.P @ rng.standard_normal(7)
    return p, tau_par, rng


def _full(p: Projection, tau_a: np.ndarray) -> np.ndarray:
    out = np.zeros(p.N)
    out[p.active] = tau_a
    return out


def _assert_box_kkt(Z_a, b, lo, hi, W, ref, t, atol=1e-7):
    r"""KKT of min 1/2 (t - ref)^T W (t - ref) s.t. Z_a^T t = b, lo <= t <= hi (convex: sufficient).

    Stationarity W (t - ref) - Z_a nu + lam_u - lam_l = 0 with lam >= 0 only on reached bounds:
    on free coordinates g = Z_a nu; on an upper bound g - Z_a nu <= 0; on a lower one >= 0."""
    np.testing.assert_allclose(Z_a.T @ t, b, atol=1e-8)
    assert np.all(t >= lo - 1e-9) and np.all(t <= hi + 1e-9)
    g = W @ (t - ref)
    scale = max(1.0, float(np.abs(g).max()))
    upper = t >= hi - 1e-7 * np.maximum(1.0, np.abs(hi))
    lower = t <= lo + 1e-7 * np.maximum(1.0, np.abs(lo))
    free = ~(upper | lower)
    nu = np.linalg.lstsq(Z_a[free], g[free], rcond=None)[0] if free.any() else np.linalg.lstsq(Z_a, g, rcond=None)[0]
    resid = g - Z_a @ nu
    np.testing.assert_allclose(resid[free], 0.0, atol=atol * scale)
    assert np.all(resid[upper & ~lower] <= atol * scale), resid
    assert np.all(resid[lower & ~upper] >= -atol * scale), resid


def test_internal_basis_spans_the_null_space_of_P1():
    for seed in range(6):
        p, tau_par, rng = _case(seed)
        N = p.internal_basis
        assert N.shape == (p.n, p.n - p.d) == (p.n, scipy.linalg.null_space(p.P1).shape[1])
        np.testing.assert_allclose(N.T @ N, np.eye(N.shape[1]), atol=1e-12)
        np.testing.assert_allclose(p.P1 @ N, 0.0, atol=1e-12)
        # Every member of the family produces the same tangential torque.
        tau0 = p.min_norm_torque(tau_par)
        xi = rng.standard_normal(N.shape[1])
        np.testing.assert_allclose(p.P1 @ (tau0 + N @ xi), tau_par, atol=1e-10)


def test_internal_forces_balance_the_internal_torques():
    for seed in range(6):
        p, _, _ = _case(seed)
        lam = p.internal_forces
        E = np.zeros((p.N, p.internal_basis.shape[1]))
        E[p.active] = p.internal_basis
        # A^T lambda = [N; 0]: the closures carry the internal torque (eq. (2)'s multipliers).
        np.testing.assert_allclose(p.A.T @ lam, E, atol=1e-10)


def test_no_redundancy_has_no_internal_torque():
    rng = np.random.default_rng(3)
    p = Projection(rng.standard_normal((3, 7)), 4)  # n = d = 4
    assert p.internal_basis.shape == (4, 0)
    assert p.internal_forces.shape == (3, 0)


@pytest.mark.parametrize("seed", range(6))
def test_weighted_minimum_norm_is_optimal(seed):
    p, tau_par, rng = _case(seed)
    w = rng.uniform(0.2, 5.0, p.n)
    a = p.actuator_torque(tau_par, method="weighted", options=AllocationOptions(weights=w))
    assert a.status == "ok"
    np.testing.assert_allclose(p.P1 @ a.tau_a, tau_par, atol=1e-10)
    # Optimality: W tau_a is orthogonal to every internal torque (the gradient lies in range(Z_a)).
    np.testing.assert_allclose(p.internal_basis.T @ (w * a.tau_a), 0.0, atol=1e-9)
    # scipy's SLSQP on the same problem reaches the same cost.
    # (P1 t = tau_par written as its d independent rows Z_a^T t = Z^T tau_par, P1 = Z Z_a^T.)
    b = p.Z.T @ tau_par
    res = scipy.optimize.minimize(lambda t: t @ (w * t), np.zeros(p.n), jac=lambda t: 2 * w * t,
                                  constraints=[{"type": "eq", "fun": lambda t: p.Z_a.T @ t - b,
                                                "jac": lambda t: p.Z_a.T}], method="SLSQP",
                                  options={"ftol": 1e-14, "maxiter": 500})
    assert a.tau_a @ (w * a.tau_a) <= res.fun * (1 + 1e-7) + 1e-12
    np.testing.assert_allclose(a.tau_a, res.x, atol=1e-5)
    # Weights 1: eq. (15).
    one = p.actuator_torque(tau_par, method="weighted")
    np.testing.assert_allclose(one.tau_a, p.min_norm_torque(tau_par), atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_weighted_within_limits_meets_its_kkt_conditions(seed):
    p, tau_par, rng = _case(seed)
    w = rng.uniform(0.2, 5.0, p.n)
    free = p.actuator_torque(tau_par, method="weighted", options=AllocationOptions(weights=w)).tau_a
    lim = 0.8 * np.abs(free).max() * np.ones(p.n)
    a = p.actuator_torque(tau_par, tau_max=lim, method="weighted", options=AllocationOptions(weights=w))
    b = p.Z.T @ tau_par
    if a.status == "limited":
        _assert_box_kkt(p.Z_a, b, -lim, lim, np.diag(w), np.zeros(p.n), a.tau_a)
    else:
        assert a.status == "clipped"
    assert np.all(np.abs(a.tau_a) <= lim)


@pytest.mark.parametrize("seed", range(10))
def test_preload_keeps_signs_and_floors_or_says_why(seed):
    p, tau_par, rng = _case(seed, redundancy=1 + seed % 2)
    n = p.n
    tau0 = p.min_norm_torque(tau_par)
    lim = np.full(n, 1.5 * np.abs(tau0).max() + 0.1)
    floor = rng.uniform(0.05, 0.3, n) * np.abs(tau0).max()
    signs = np.where(rng.random(n) < 0.5, 1.0, -1.0)
    pre = Preload.checked(signs, floor, n, lim)
    lo, hi = pre.bounds(lim)
    b = p.Z.T @ tau_par
    a = p.actuator_torque(tau_par, tau_max=lim, method="preload", options=AllocationOptions(preload=pre))
    assert np.all(np.abs(a.tau_a) <= lim)
    # The oracle of feasibility: the smallest total floor violation, by scipy's HiGHS.
    c = np.r_[np.zeros(n), np.ones(n)]
    A_eq = np.hstack([p.Z_a.T, np.zeros((p.d, n))])
    A_ub = np.hstack([-np.diag(signs), -np.eye(n)])  # -(sigma t + s) <= -floor
    lp = scipy.optimize.linprog(c, A_ub=A_ub, b_ub=-floor, A_eq=A_eq, b_eq=b,
                                bounds=[(-L, L) for L in lim] + [(0, None)] * n, method="highs")
    assert lp.status == 0
    violation = np.maximum(floor - signs * a.tau_a, 0.0).sum()
    if lp.fun <= 1e-9:
        assert a.status in ("ok", "limited")
        _assert_box_kkt(p.Z_a, b, lo, hi, np.eye(n), np.zeros(n), a.tau_a)
    else:
        assert a.status == "preload-unmet"
        assert violation == pytest.approx(lp.fun, rel=1e-6, abs=1e-8)
    # Whatever the preload, the motion is produced exactly: P1 tau_a = tau_par.
    np.testing.assert_allclose(p.P1 @ a.tau_a, tau_par, atol=1e-10)


def test_preload_on_a_demand_beyond_the_limits_is_the_bounded_fallback():
    p, tau_par, _ = _case(1)
    tau0 = p.min_norm_torque(tau_par)
    lim = np.full(p.n, 0.2 * np.abs(tau0).min() + 1e-3)
    pre = Preload.checked(np.ones(p.n), 0.1 * lim, p.n, lim)
    a = p.actuator_torque(tau_par, tau_max=lim, method="preload", options=AllocationOptions(preload=pre))
    bounded = p.actuator_torque(tau_par, tau_max=lim, method="bounded")
    assert a.status == bounded.status == "clipped"
    assert np.all(np.abs(a.tau_a) <= lim)
    assert a.tangential_error == pytest.approx(bounded.tangential_error, rel=1e-6, abs=1e-9)


def test_internal_preload_adds_only_its_internal_part():
    p, tau_par, rng = _case(4)
    xi = rng.standard_normal(p.n)
    a = p.actuator_torque(tau_par, method="min-norm", options=AllocationOptions(internal=xi))
    N = p.internal_basis
    # The closed form: tau0 + N N^T xi (basis free).
    np.testing.assert_allclose(a.tau_a, p.min_norm_torque(tau_par) + N @ (N.T @ xi), atol=1e-10)
    np.testing.assert_allclose(p.P1 @ a.tau_a, tau_par, atol=1e-10)
    # With weights, the torque is the W-closest to xi that produces the motion: its KKT.
    w = rng.uniform(0.5, 2.0, p.n)
    aw = p.actuator_torque(tau_par, method="weighted", options=AllocationOptions(weights=w, internal=xi))
    np.testing.assert_allclose(N.T @ (w * (aw.tau_a - xi)), 0.0, atol=1e-9)
    np.testing.assert_allclose(p.P1 @ aw.tau_a, tau_par, atol=1e-10)


def test_warm_start_gives_the_cold_solution():
    p, tau_par, rng = _case(2)
    tau0 = p.min_norm_torque(tau_par)
    lim = np.full(p.n, 1.2 * np.abs(tau0).max())
    pre = Preload.checked(np.sign(tau0 + 1e-12), 0.3 * np.abs(tau0).max(), p.n, lim)
    opts = AllocationOptions(preload=pre)
    warm = WarmStart()
    b0 = p.Z.T @ tau_par
    for k in range(30):  # a slowly moving demand, as along a path
        b = b0 * (1.0 + 0.02 * np.sin(0.3 * k))
        a_warm = allocate_reduced(p.Z_a, b, p.rtol, lim, "preload", options=opts, warm=warm)
        a_cold = allocate_reduced(p.Z_a, b, p.rtol, lim, "preload", options=opts)
        assert a_warm.status == a_cold.status
        # Both optimal (KKT), and equal within the QP's tolerances (DAQP's about 1e-7 here).
        lo, hi = pre.bounds(lim)
        for a in (a_warm, a_cold):
            if a.status in ("ok", "limited"):
                _assert_box_kkt(p.Z_a, b, lo, hi, np.eye(p.n), np.zeros(p.n), a.tau_a, atol=1e-6)
            np.testing.assert_allclose(p.Z_a.T @ a.tau_a, b, atol=1e-10)
        np.testing.assert_allclose(a_warm.tau_a, a_cold.tau_a, atol=1e-6)
    assert warm.allocator is not None  # the compiled allocator was kept


def test_reduced_problem_describes_the_motion():
    p, tau_par, rng = _case(0)
    red, produced, err = reduced_problem(p.Z_a, p.Z.T @ tau_par, p.rtol)
    np.testing.assert_allclose(red.U.T @ red.U, np.eye(red.U.shape[1]), atol=1e-12)
    np.testing.assert_allclose(red.N.T @ red.N, np.eye(red.N.shape[1]), atol=1e-12)
    np.testing.assert_allclose(red.U.T @ red.N, 0.0, atol=1e-12)
    # N spans null(P1), as the Projection's own basis does (N N^T is basis free).
    np.testing.assert_allclose(red.N @ red.N.T, p.internal_basis @ p.internal_basis.T, atol=1e-12)
    # Every tau0 + N xi produces tau_par.
    np.testing.assert_allclose(p.P1 @ red.tau0, tau_par, atol=1e-10)
    xi = rng.standard_normal(red.N.shape[1])
    np.testing.assert_allclose(p.P1 @ (red.tau0 + red.N @ xi), tau_par, atol=1e-10)
    assert err < 1e-12


@pytest.mark.parametrize("signs, floor, limit, match", [
    ([1, 0, 1, 1, 1, 1], 0.1, None, "signs must be"),
    ([1, 1, 1], 0.1, None, "preload signs"),
    ([1] * 6, -0.1, None, "preload floor"),
    ([1] * 6, [0.1] * 5, None, "preload floor"),
    ([1] * 6, 2.0, np.ones(6), "below the torque limits"),
    ([1] * 6, "x", None, "preload floor"),
])
def test_bad_preload(signs, floor, limit, match):
    with pytest.raises(InputError, match=match):
        Preload.checked(signs, floor, 6, limit)


def test_preload_needs_limits_and_a_pattern():
    p, tau_par, _ = _case(0)
    with pytest.raises(InputError, match="needs torque limits"):
        pre = Preload.checked([1] * 6, 0.1, 6)
        p.actuator_torque(tau_par, method="preload", options=AllocationOptions(preload=pre))
    with pytest.raises(InputError, match="needs a preload"):
        p.actuator_torque(tau_par, tau_max=5.0, method="preload")


def test_one_internal_direction_closed_form_equals_daqp():
    """Redundancy one is solved in closed form (an interval on a line); DAQP on the same QP is
    the second formulation."""
    from projctl.testing import allocation as al

    for seed in range(20):
        p, tau_par, rng = _case(seed, redundancy=1)
        red = reduced_problem(p.Z_a, p.Z.T @ tau_par, p.rtol)[0]
        assert red.N.shape[1] == 1
        lim = np.full(p.n, 1.3 * np.abs(red.tau0).max())
        pre = Preload.checked(np.where(rng.random(p.n) < 0.5, 1.0, -1.0), 0.05 * lim[0], p.n, lim)
        lo, hi = pre.bounds(lim)
        w = rng.uniform(0.5, 2.0, p.n) if seed % 2 else None
        ref = rng.standard_normal(p.n) if seed % 3 == 0 else None
        t_line, ok_line = al._internal_line(red.N[:, 0], red.tau0, lo, hi, w, ref)
        # DAQP on the same problem, in the variable xi.
        wv = np.ones(p.n) if w is None else w
        WN = red.N * wv[:, None]
        f = WN.T @ (red.tau0 if ref is None else red.tau0 - ref)
        xi, ok = al._solve(red.N.T @ WN, f, red.N, hi - red.tau0, lo - red.tau0, np.zeros(p.n, dtype=np.int32))
        assert ok_line == ok
        if ok:
            np.testing.assert_allclose(t_line, np.clip(red.tau0 + red.N @ xi, lo, hi), atol=1e-8)


# ----------------------------------------------------------------- the compiled allocation
# (projctl._core.Allocator, the one the controllers run) against the numpy reference on DAQP
# (projctl.testing.allocation): an independent implementation with another solver.

def _random_problem(rng, tight: bool):
    n = int(rng.integers(2, 7))
    d = int(rng.integers(1, n + 1))
    Za = np.linalg.qr(rng.standard_normal((n + 3, d)))[0][:n]  # rows of an orthonormal basis, as Z_a is
    b = 3.0 * rng.standard_normal(d)
    lim = rng.uniform(0.5, 3.0, n) * (0.2 if tight else 1.0)
    return Za, b, lim


def _options(rng, method, n, lim):
    if method == "weighted":
        return AllocationOptions(weights=rng.uniform(0.5, 2.0, n), internal=rng.standard_normal(n))
    if method == "preload":
        return AllocationOptions(preload=Preload.checked(np.where(rng.random(n) < 0.5, 1.0, -1.0), 0.2 * lim, n, lim))
    return None


@pytest.mark.parametrize("method", ["min-norm", "bounded", "min-max", "weighted", "preload"])
def test_the_compiled_allocation_is_the_references(method):
    """300 random problems, a third with limits tight enough to clip: the same status, the
    limits kept exactly, the motion produced as far as the reference produces it, and the same
    torque (to 1e-9 N m) wherever the problem's solution is unique; where it is not (the soft
    preload's LP, the min-max level's ties) the compiled objective is no worse."""
    from projctl.testing.allocation import reference_allocation

    rng = np.random.default_rng(7)
    for trial in range(300):
        Za, b, lim = _random_problem(rng, trial % 3 == 0)
        opts = _options(rng, method, Za.shape[0], lim)
        got = allocate_reduced(Za, b, 1e-9, lim, method, options=opts)
        ref = reference_allocation(Za, b, 1e-9, lim, method, options=opts)
        assert got.status == ref.status, (trial, got.status, ref.status)
        assert np.all(np.abs(got.tau_a) <= lim)
        assert got.tangential_error <= ref.tangential_error + 1e-9 * max(1.0, ref.demand)
        if got.status == "preload-unmet":  # the least total floor violation, then the closest torque
            pre = opts.preload
            def violation(t):
                return np.maximum(0.0, pre.floor - pre.signs * t).sum()
            assert violation(got.tau_a) <= violation(ref.tau_a) + 1e-5 * max(1.0, ref.tau_a @ ref.tau_a)
        elif method == "min-max":  # the same level (the LP regularised by 1e-9); the least norm at it
            level = np.max(np.abs(got.tau_a) / lim)
            assert level <= np.max(np.abs(ref.tau_a) / lim) * (1 + 1e-8) + 1e-12
        elif got.status == "clipped":  # a least-squares fit with a 1e-10 regularisation: its rounding
            np.testing.assert_allclose(got.tau_a, ref.tau_a, atol=1e-6)
        else:
            np.testing.assert_allclose(got.tau_a, ref.tau_a, atol=1e-9)


def test_the_compiled_bounded_allocation_meets_its_kkt_conditions():
    """Bounded and weighted with active limits: the KKT conditions of the QP, written out."""
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(200):
        Za, b, lim = _random_problem(rng, False)
        n = Za.shape[0]
        w = rng.uniform(0.5, 2.0, n)
        ref = rng.standard_normal(n)
        for method, opts, W, xi in (("bounded", None, np.eye(n), np.zeros(n)),
                                    ("weighted", AllocationOptions(weights=w, internal=ref), np.diag(w), ref)):
            a = allocate_reduced(Za, b, 1e-9, lim, method, options=opts)
            if a.status != "limited":
                continue
            # (the internal part of xi only: xi's component in range(U) changes nothing)
            _assert_box_kkt(Za, b, -lim, lim, W, xi, a.tau_a, atol=1e-7)
            checked += 1
    assert checked > 20


def test_a_degenerate_soft_preload_is_solved():
    """A preload that no torque keeps (tight limits, five motors): its least-violation LP is
    degenerate; the compiled allocation returns a torque within the limits that produces the
    motion, status preload-unmet (a regression: the solver once cycled on it)."""
    rng = np.random.default_rng(1)
    n, d = 5, 2
    Za = np.linalg.qr(rng.standard_normal((n + 3, d)))[0][:n]
    b = 3.0 * rng.standard_normal(d)
    lim = rng.uniform(0.1, 0.6, n)
    pre = Preload.checked(np.sign(rng.standard_normal(n)), 0.2 * lim, n, lim)
    a = allocate_reduced(Za, b, 1e-9, lim, "preload", options=AllocationOptions(preload=pre))
    assert a.status in ("preload-unmet", "clipped")
    assert np.all(np.abs(a.tau_a) <= lim)


@pytest.mark.parametrize("field, value, match", [
    ("weights", -1.0, "AllocationOptions weights must be finite and > 0"),
    ("weights", 0.0, "AllocationOptions weights must be finite and > 0"),
    ("weights", np.nan, "AllocationOptions weights contains NaN or inf"),
    ("internal", np.inf, "AllocationOptions internal contains NaN or inf"),
])
def test_bad_options_are_refused_by_name_where_they_are_made(field, value, match):
    with pytest.raises(InputError, match=match):
        AllocationOptions(**{field: np.full(4, value)})


@pytest.mark.parametrize("signs, floor, match", [
    ([1.0, 0.0], 0.1, "Preload signs must be a list of \\+1 or -1"),
    ([1.0, -1.0], -0.1, "Preload floor must be finite and >= 0"),
    ([1.0, -1.0], [0.1, np.nan], "Preload floor must be finite and >= 0"),
    ([1.0, -1.0], [0.1, 0.1, 0.1], "one per motor \\(2\\)"),
    ("up", 0.1, "Preload signs and floor must be numbers"),
])
def test_a_bad_preload_is_refused_where_it_is_made(signs, floor, match):
    with pytest.raises(InputError, match=match):
        Preload(signs, floor)


def test_a_preload_given_to_a_method_that_reads_none_is_refused():
    Za = np.linalg.qr(np.random.default_rng(0).standard_normal((6, 2)))[0][:4]
    opts = AllocationOptions(preload=Preload(np.ones(4), 0.1))
    with pytest.raises(InputError, match="reads no preload"):
        allocate_reduced(Za, np.ones(2), 1e-9, np.ones(4), "bounded", options=opts)


def test_an_internal_preload_that_swamps_the_demand_sends_no_torque():
    # |xi| = 1e300 without a limit: the rounding of Z_a^T tau alone (eps ||tau|| ~ 1e284)
    # exceeds the demand, so the torque no longer produces it: zero torque, "invalid"
    Za = np.linalg.qr(np.random.default_rng(0).standard_normal((6, 2)))[0][:4]
    opts = AllocationOptions(internal=np.full(4, 1e300))
    a = allocate_reduced(Za, np.ones(2), 1e-9, None, "min-norm", options=opts)
    assert a.status == "invalid" and np.all(a.tau_a == 0.0)
    # a sane internal preload is added, and the demand is produced exactly
    a = allocate_reduced(Za, np.ones(2), 1e-9, None, "min-norm", options=AllocationOptions(internal=np.full(4, 3.0)))
    assert a.status == "ok" and np.allclose(Za.T @ a.tau_a, np.ones(2), atol=1e-12)


def test_options_a_method_does_not_read_are_refused():
    Za = np.linalg.qr(np.random.default_rng(0).standard_normal((6, 2)))[0][:4]
    with pytest.raises(InputError, match="reads no weights"):
        allocate_reduced(Za, np.ones(2), 1e-9, np.ones(4), "bounded", options=AllocationOptions(weights=np.ones(4)))
    with pytest.raises(InputError, match="no internal preload"):
        allocate_reduced(Za, np.ones(2), 1e-9, np.ones(4), "min-max", options=AllocationOptions(internal=np.ones(4)))
