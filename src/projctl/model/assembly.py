r"""Assembly: consistent states on the constraint manifold phi(q) = 0, A(q) q_dot = 0."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.projection import Projection
from ..core.tolerance import lstsq
from ..core.validation import as_vector
from ..errors import AssemblyError
from .state import ConsistentState

if TYPE_CHECKING:  # pragma: no cover
    from .mechanism import Mechanism


MAX_STEP = 0.1
"""The largest move [rad or m] of the active coordinates per continuation step, and of the
passive ones per Gauss-Newton iteration: small enough to stay on the guess's branch."""
MAX_STAGES = 100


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
        q, cost = _gauss_newton(mech, q, tol if k == stages else max(tol, 1e-9), max_iter)
    passive_rev = mech.revolute[mech.passive]
    if passive_rev.any():  # angles within pi of the guess: the same configuration, no unwinding
        dq = q[mech.passive] - start[mech.passive]
        wrapped = np.where(passive_rev, (dq + np.pi) % (2 * np.pi) - np.pi, dq)
        q[mech.passive] = start[mech.passive] + wrapped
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


def project(mech: Mechanism, q: np.ndarray, qdot: np.ndarray | None = None, tol: float = 1e-12,
            max_iter: int = 100) -> ConsistentState:
    r"""The nearest consistent state: q by minimum-norm Gauss-Newton on all coordinates,
    q_dot by P q_dot (the closest velocity in the tangent space; zero when ``qdot`` is None).

    Raises:
        AssemblyError: the iteration does not reach ||phi|| <= max(tol, 1e-9).
    """
    q = as_vector("q", q, mech.N).copy()
    for _ in range(max_iter):
        phi, A = mech.constraints(q)
        if np.linalg.norm(phi) < tol:
            break
        q -= lstsq(A, phi, mech.rtol)
    else:
        phi, A = mech.constraints(q)
    if np.linalg.norm(phi) > max(tol, 1e-9):
        raise AssemblyError(f"projection onto the constraint manifold of {mech.name!r} did not converge "
                            f"(||phi|| = {np.linalg.norm(phi):.3g})")
    if qdot is None:
        return ConsistentState(q, np.zeros(mech.N))
    qdot = as_vector("qdot", qdot, mech.N)
    return ConsistentState(q, Projection(A, mech.active, rtol=mech.rtol).tangential(qdot))
