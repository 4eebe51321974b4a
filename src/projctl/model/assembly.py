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


def assemble(mech: Mechanism, q_a: np.ndarray, qdot_a: np.ndarray | None = None, guess: np.ndarray | None = None,
             tol: float = 1e-12, max_residual: float = 1e-8, max_iter: int = 100) -> ConsistentState:
    r"""Solve phi(q_a, q_p) = 0 for q_p by Gauss-Newton with a backtracking line search.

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
    q = mech.home.copy() if guess is None else as_vector("guess", guess, mech.N).copy()
    q[mech.active] = q_a
    phi, A = mech.constraints(q)
    cost = float(phi @ phi)
    for _ in range(max_iter):
        if np.sqrt(cost) < tol:
            break
        step = -lstsq(A[:, mech.passive], phi, mech.rtol)
        if np.linalg.norm(step) < 1e-14 * (1.0 + np.linalg.norm(q)):
            break  # a least-squares minimum (q_a off the manifold when r > m)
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
