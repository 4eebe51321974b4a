r"""Assembly: consistent states on the constraint manifold phi(q) = 0, A(q) q_dot = 0."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from ..core.projection import Projection
from ..core.tolerance import lstsq
from ..core.validation import as_vector
from ..errors import AssemblyError, AssemblyModeWarning
from .state import ConsistentState

if TYPE_CHECKING:  # pragma: no cover
    from .mechanism import Mechanism


MAX_STEP = 0.1
"""The largest move [rad or m] of the active coordinates per continuation step, and of the
passive ones per Gauss-Newton iteration: small enough to stay on the guess's branch."""
MAX_STAGES = 100


CLOSED = 1e-9
"""The ||phi|| [rad or m] at which loops count as closed, whatever a convergence threshold asks."""


MANIFOLD_TOLERANCE = 1e-6
"""The largest ||phi(q)|| [rad or m] of a configuration taken as on the constraint manifold
where it is given rather than computed: a full state handed to a controller, a log's rows."""


def _closed(tol: float) -> float:
    """The largest ||phi|| accepted as closed for a convergence threshold ``tol``."""
    return max(tol, CLOSED)


def assemble(mech: Mechanism, q_a: np.ndarray, qdot_a: np.ndarray | None = None, guess: np.ndarray | None = None,
             tol: float = 1e-12, max_residual: float = 1e-8, max_iter: int = 100) -> ConsistentState:
    r"""Solve phi(q_a, q_p) = 0 for q_p: the assembly mode of the guess.

    The active coordinates are moved from the guess's to q_a in steps of at most
    :data:`MAX_STEP`, and at each step Gauss-Newton (steps capped at MAX_STEP, with a
    backtracking line search) solves for q_p from the previous solution: the solution
    follows the branch the guess lies on instead of jumping to another assembly mode
    (the mirrored elbow of a five-bar, say). The angles of revolute passive joints are
    returned within pi of the guess.

    When r > m (redundant actuation) q_a itself must be consistent: from a q_a slightly
    off the manifold (rounded encoder values) the least-squares q_p is returned when its
    residual stays below ``max_residual``.

    Args:
        q_a: active coordinates (motor order), length n [rad] or [m].
        qdot_a: active velocities; the consistent q_p_dot = Q q_a_dot (eq. (3)) is computed
            from them. None: at rest.
        guess: full configuration to start from (its active part is replaced by q_a);
            None: the home pose.
        tol: convergence threshold on ||phi||.
        max_residual: the largest ||phi|| accepted at the end.

    Returns:
        The :class:`~.state.ConsistentState` (q, q_dot).

    Raises:
        AssemblyError: no solution found from the guess, or A_p singular there.
    """
    q_a = as_vector("q_a", q_a, mech.n)
    start = mech.home.copy() if guess is None else as_vector("guess", guess, mech.N).copy()
    q = start.copy()
    a0 = start[mech.active].copy()
    # (at most MAX_STAGES: a move of more than 10 rad is not a continuation any more)
    stages = max(1, min(MAX_STAGES, int(np.ceil(float(np.abs(q_a - a0).max()) / MAX_STEP))))
    for k in range(1, stages + 1):
        q[mech.active] = a0 + (q_a - a0) * (k / stages)
        q, cost = _gauss_newton(mech, q, tol if k == stages else _closed(tol), max_iter)
    # angles within pi of the guess: the same configuration, no unwinding
    q[mech.passive] = start[mech.passive] + mech.difference(q, start)[mech.passive]
    before, after = assembly_mode(mech, start), assembly_mode(mech, q)
    flipped = [i for i, (a, b) in enumerate(zip(before, after)) if a * b < 0]
    if flipped:
        warnings.warn(f"assembly of {mech.name!r} at q_a = {np.round(q_a, 6).tolist()} landed in another assembly "
                      f"mode than its guess's: the sign of det A_p changed on the leg block(s) {flipped} (the "
                      "continuation crossed a singularity); pass a guess in the mode you mean", AssemblyModeWarning,
                      stacklevel=3)
    phi, A = mech.constraints(q)
    cost = float(phi @ phi)
    if np.sqrt(cost) > max(tol, max_residual):
        raise AssemblyError(
            f"assembly of {mech.name!r} failed at q_a = {np.round(q_a, 6).tolist()}: "
            f"||phi|| = {np.sqrt(cost):.3g} after Gauss-Newton; the active coordinates may be outside "
            "the workspace (or, with r > m, inconsistent), or try another guess"
        )
    proj = Projection(A, mech.active, rtol=mech.rtol)
    if not proj.assumption1:
        from .diagnostics import undetermined_passive

        raise AssemblyError(
            f"assembly of {mech.name!r} at q_a = {np.round(q_a, 6).tolist()}: A_p is singular there "
            f"(smallest singular value {proj.assumption1_margin:.3g}); the passive joints "
            f"{undetermined_passive(mech, proj)} are not determined"
        )
    qdot = np.zeros(mech.N)
    if qdot_a is not None:
        qdot_a = as_vector("qdot_a", qdot_a, mech.n)
        qdot[mech.active] = qdot_a
        qdot[mech.passive] = proj.Q @ qdot_a
    return ConsistentState(q, qdot)


def assembly_mode(mech: Mechanism, q: np.ndarray) -> tuple[int, ...]:
    """The assembly mode of q as far as A_p tells it: the sign (+1, -1; 0 where singular) of
    det of each square independent block of A_p(q) (a leg's passive joints and its loops).
    Two configurations with a sign apart lie in different assembly modes: a continuous motion
    between them crosses det = 0, a singularity. (Equal signs do not prove the same mode.)"""
    from .. import _core

    A_p = mech.constraints(np.asarray(q, dtype=float))[1][:, mech.passive]
    if A_p.size == 0:
        return ()
    cols, rows = _core.column_blocks(A_p)  # the legs, as the law reads them
    return tuple(int(np.sign(np.linalg.det(A_p[np.ix_(r, c)]))) for c, r in zip(cols, rows) if r and len(r) == len(c))


def _gauss_newton(mech: Mechanism, q: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, float]:
    """Gauss-Newton on the passive coordinates from q, steps capped at MAX_STEP, with a
    backtracking line search; returns (q, ||phi||^2)."""
    phi, A = mech.constraints(q)
    cost = float(phi @ phi)
    for _ in range(max_iter):
        if np.sqrt(cost) < tol:
            break
        step = -lstsq(A[:, mech.passive], phi, mech.rtol)
        size = float(np.abs(step).max())
        if size < 1e-14 * (1.0 + float(np.abs(q).max())):
            break  # a least-squares minimum (q_a off the manifold when r > m)
        if size > MAX_STEP:
            step *= MAX_STEP / size
        alpha = 1.0
        while alpha > 1e-6:
            trial = q.copy()
            trial[mech.passive] += alpha * step
            phi_t = mech.phi(trial)
            if float(phi_t @ phi_t) < cost * (1.0 - 1e-4 * alpha) or float(phi_t @ phi_t) < tol**2:
                break
            alpha *= 0.5
        else:
            break
        q = trial
        phi, A = mech.constraints(q)
        cost = float(phi @ phi)
    return q, cost


STARTS = 8
"""The extra starts of :func:`project` when Gauss-Newton from the guess does not close the loops."""
SPREAD = (0.5, 0.05)
"""How far [rad, m] an extra start of :func:`project` is drawn from the guess, for a revolute and
for a prismatic coordinate."""
LM_ITERATIONS = 200
"""The Levenberg-Marquardt iterations of one start (each one evaluation of phi and A)."""


def project(mech: Mechanism, q: np.ndarray, qdot: np.ndarray | None = None, tol: float = 1e-12,
            max_iter: int = 100, starts: int = STARTS, seed: int = 0) -> ConsistentState:
    r"""The nearest consistent state: q on phi(q) = 0 near the guess, q_dot by P q_dot (the
    closest velocity in the tangent space; zero when ``qdot`` is None).

    Minimum-norm Gauss-Newton on all coordinates from q first (the nearest point, for a guess
    near the manifold). Where that does not close the loops (a guess far from closed, a
    Jacobian that loses rank on the way), Levenberg-Marquardt (:func:`_levenberg_marquardt`)
    from q and from ``starts`` more guesses drawn around it (:data:`SPREAD`, seeded), each
    finished by Gauss-Newton; of those that close, the one nearest q (angles modulo 2 pi):
    the assembly mode of the guess where there are several.

    Raises:
        AssemblyError: no start reaches ||phi|| <= max(tol, :data:`CLOSED`); the message names the loops
            that stay open at the best least-squares fit, and by how much.
    """
    q = as_vector("q", q, mech.N).copy()
    best, cost = _min_norm_newton(mech, q, tol, max_iter)
    accept = _closed(tol)
    if cost > accept:
        best, cost = _several_starts(mech, q, tol, max_iter, starts, seed)
    if cost > accept:
        from .diagnostics import format_loops, open_loops

        raise AssemblyError(f"projection onto the constraint manifold of {mech.name!r} did not converge from "
                            f"{starts + 1} starts: at the best least-squares fit (||phi|| = {cost:.3g}) the open loops "
                            f"are {format_loops(open_loops(mech, best, 1e-6))}")
    if qdot is None:
        return ConsistentState(best, np.zeros(mech.N))
    qdot = as_vector("qdot", qdot, mech.N)
    _, A = mech.constraints(best)
    return ConsistentState(best, Projection(A, mech.active, rtol=mech.rtol).tangential(qdot))


def _min_norm_newton(mech: Mechanism, q: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, float]:
    """Minimum-norm Gauss-Newton on all coordinates; (q, ||phi||)."""
    q = q.copy()
    for _ in range(max_iter):
        phi, A = mech.constraints(q)
        if not np.all(np.isfinite(phi)) or np.linalg.norm(phi) < tol:
            break
        q -= lstsq(A, phi, mech.rtol)
    phi = mech.phi(q)
    return q, float(np.linalg.norm(phi)) if np.all(np.isfinite(phi)) else np.inf


def _levenberg_marquardt(mech: Mechanism, x: np.ndarray, max_iter: int) -> np.ndarray:
    r"""Levenberg-Marquardt on ||phi(x)||^2 over all coordinates, from x: the step
    dx = -(A^T A + mu I)^{-1} A^T phi, with Nielsen's update of the damping mu (from
    1e-3 max diag(A^T A), never below 1e-12 of it); accepted where the gain ratio exceeds 1e-4.

    Written here rather than taken from MINPACK because its arithmetic is the same, bit for
    bit, from the same start, whatever the memory layout of the process: scipy's ``lm``
    gave other iterates with the same inputs after another import order (its reductions
    depend on the arrays' alignment), and so another assembly from a singular pose."""
    phi, A = mech.constraints(x)
    cost = float(phi @ phi)
    if not (np.isfinite(cost) and np.all(np.isfinite(A))):
        return x
    scale = max(float(np.max(np.einsum("ij,ij->j", A, A), initial=0.0)), 1e-12)
    mu = 1e-3 * scale
    nu = 2.0
    eye = np.eye(mech.N)
    for _ in range(max_iter):
        g = A.T @ phi
        if cost < CLOSED**2 or float(np.abs(g).max(initial=0.0)) < 1e-15:
            break
        dx = np.linalg.solve(A.T @ A + mu * eye, -g)
        if float(np.abs(dx).max()) < 1e-15 * (1.0 + float(np.abs(x).max())):
            break
        trial = x + dx
        phi_t, A_t = mech.constraints(trial)
        cost_t = float(phi_t @ phi_t)
        predicted = float(dx @ (mu * dx - g))  # cost - ||phi + A dx||^2, > 0
        rho = (cost - cost_t) / predicted if predicted > 0.0 else -1.0
        if np.isfinite(cost_t) and rho > 1e-4:
            x, phi, A, cost = trial, phi_t, A_t, cost_t
            # (A^T A has rank r < N: mu stays above 1e-12 of its scale, or the system is singular)
            mu = max(mu * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 1e-12 * scale)
            nu = 2.0
        else:
            mu *= nu
            nu *= 2.0
            if not np.isfinite(mu):
                break
    return x


def _several_starts(mech: Mechanism, q0: np.ndarray, tol: float, max_iter: int, starts: int,
                    seed: int) -> tuple[np.ndarray, float]:
    rng = np.random.default_rng(seed)
    spread = np.where(mech.revolute, SPREAD[0], SPREAD[1])
    closed: list[np.ndarray] = []
    best, best_cost = q0, np.inf
    for k in range(starts + 1):
        start = q0 if k == 0 else q0 + rng.uniform(-1.0, 1.0, mech.N) * spread
        fit = _levenberg_marquardt(mech, start, LM_ITERATIONS)
        fit_cost = float(np.linalg.norm(mech.phi(fit)))
        q, cost = _min_norm_newton(mech, fit, tol, max_iter)
        if not cost <= fit_cost:
            q, cost = fit, fit_cost
        if cost <= _closed(tol):
            closed.append(q)
        if cost < best_cost:
            best, best_cost = q, cost
    if closed:
        nearest = min(closed, key=lambda x: float(np.linalg.norm(mech.difference(x, q0))))
        return nearest, float(np.linalg.norm(mech.phi(nearest)))
    return best, best_cost


def assemblies(mech: Mechanism, q: np.ndarray, starts: int = 16, spread: float = np.pi, seed: int = 0,
               tol: float = 1e-12) -> list[np.ndarray]:
    """Closed configurations (phi = 0) found from ``starts`` guesses drawn around q (each
    revolute coordinate within +-``spread`` [rad], each prismatic one within +-SPREAD[1] [m],
    seeded), by minimum-norm Gauss-Newton then, where that does not close, Levenberg-Marquardt:
    a sample of the assembly modes near q, without repeats (1e-6 apart at least)."""
    q = as_vector("q", q, mech.N)
    rng = np.random.default_rng(seed)
    width = np.where(mech.revolute, spread, SPREAD[1])
    found: list[np.ndarray] = []
    for _ in range(starts):
        start = q + rng.uniform(-1.0, 1.0, mech.N) * width
        x, cost = _min_norm_newton(mech, start, tol, 100)
        if cost > _closed(tol):
            x, cost = _several_starts(mech, start, tol, 100, 0, 0)
        x = q + mech.difference(x, q)  # angles within pi of q: the same configuration, not unwound
        if cost <= _closed(tol) and all(np.abs(x - y).max() > 1e-6 for y in found):
            found.append(x)
    return found
