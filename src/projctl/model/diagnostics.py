"""Diagnostics of a mechanism over its workspace or along a path.

At each configuration: the Assumption 1 margin (smallest singular value of A_p),
the rank of A, d, the actuation redundancy n - d, the actuation margin of
Proposition 2 and the task controllability sigma_min(Lambda P) (the d x k map from
tangent velocities to task velocities must have full row rank, Theorem 1).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..core.projection import Projection
from ..core.tolerance import rank as numerical_rank
from ..core.tolerance import SINGULAR_MARGIN, smallest_singular_value
from ..errors import AssemblyError, AssemblyModeWarning, AssumptionError, InputError
from .mechanism import Mechanism


@dataclass(frozen=True)
class Diagnosis:
    q: np.ndarray
    r: int
    rank: int
    d: int
    redundancy: int
    assumption1: bool
    assumption1_margin: float
    actuation_margin: float
    task_margin: float  # sigma_min(Lambda P) over the k task rows; nan without task
    phi_norm: float

    def row(self) -> dict:
        out = asdict(self)
        out.pop("q")
        return out


def diagnose(mech: Mechanism, q: np.ndarray, task: str | None = None) -> Diagnosis:
    """Diagnostics at one configuration."""
    state = mech.evaluate(q, np.zeros(mech.N))
    proj = state.projection
    task_margin = float("nan")
    if mech.tasks:
        L = state.task(task).Lambda
        task_margin = smallest_singular_value(L @ proj.Z, L.shape[0])
    return Diagnosis(np.asarray(q, dtype=float).copy(), proj.r, proj.rank, proj.d, proj.redundancy,
                     proj.assumption1, proj.assumption1_margin, proj.actuation_margin, task_margin,
                     float(np.linalg.norm(state.phi)))


def sample_workspace(mech: Mechanism, samples: int = 20, step: float = 0.15, seed: int = 0) -> list[np.ndarray]:
    """Consistent configurations from a random walk on the constraint manifold.

    Each step moves along a random tangent direction (a null-space vector of A, norm
    ``step`` [rad]) and projects back onto phi = 0; the home pose comes first.
    """
    rng = np.random.default_rng(seed)
    q = mech.home.copy()
    out = [q.copy()]
    tries = 0
    while len(out) < samples and tries < 10 * samples:
        tries += 1
        proj = mech.projection(q)
        if proj.d == 0:
            break
        xi = rng.standard_normal(proj.d)
        trial = q + step * proj.Z @ (xi / np.linalg.norm(xi))
        try:
            trial = mech.project(trial).q
        except AssemblyError:
            continue
        q = trial
        out.append(q.copy())
    return out


MOTOR_SPAN = 0.5 * np.pi
"""[rad] (or [m] / 5 for a prismatic motor): the range drawn about home for a motor whose URDF
limits are absent or infinite."""
TREE_STEP = 0.2
"""[rad] (or [m]): the largest move of a motor in one step of :func:`sample_reachable`'s tree."""


def sample_reachable(mech: Mechanism, samples: int = 200, seed: int = 0, progress: bool = False
                     ) -> tuple[list[np.ndarray], int]:
    """Configurations spread over the reachable workspace, in the home's assembly mode.

    A tree grown from home, as a rapidly-exploring random tree: the motors are drawn uniformly
    within their joint limits (or :data:`MOTOR_SPAN` about home where the model has none); the
    nearest configuration found so far moves toward the draw by at most :data:`TREE_STEP` per
    motor, and is assembled there (with more motors than degrees of freedom, along the motion
    of the manifold nearest the draw, then projected). A step whose passive joints land far from their linear
    prediction q_p + Q dq_a (eq. (3)) has jumped to another assembly mode through a singularity,
    and is dropped. Returns the configurations (home first) and the number of draws that could
    not be assembled or were dropped."""
    rng = np.random.default_rng(seed)
    model = mech.model
    lo = np.array(model.lowerPositionLimit, dtype=float)[mech.active]
    hi = np.array(model.upperPositionLimit, dtype=float)[mech.active]
    home_a = mech.home[mech.active]
    span = np.where(mech.revolute[mech.active], MOTOR_SPAN, MOTOR_SPAN / 5.0)
    bad = ~(np.isfinite(lo) & np.isfinite(hi)) | (np.abs(lo) > 1e6) | (np.abs(hi) > 1e6) | (hi <= lo)
    lo = np.where(bad, home_a - span, lo)
    hi = np.where(bad, home_a + span, hi)
    found = [mech.home.copy()]
    failed = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=samples, desc=f"check {mech.name}", unit="sample", leave=False)
    for _ in range(max(0, samples - 1)):
        target = rng.uniform(lo, hi)
        actives = np.array([q[mech.active] for q in found])
        guess = found[int(np.argmin(np.linalg.norm(actives - target, axis=1)))]
        dq_a = np.clip(target - guess[mech.active], -TREE_STEP, TREE_STEP)
        try:
            proj = mech.projection(guess)
            if proj.d < mech.n:
                # Redundant actuation: the motors move only along the manifold (q_dot = Z xi),
                # so the step is the motion nearest the draw, then projected onto phi = 0.
                xi = np.linalg.lstsq(proj.Z[mech.active], dq_a, rcond=None)[0]
                q = mech.project(guess + proj.Z @ xi).q
                dq_a = q[mech.active] - guess[mech.active]
            else:
                with warnings.catch_warnings():  # (a jump is caught below, and counted)
                    warnings.simplefilter("ignore", AssemblyModeWarning)
                    q = mech.assemble(guess[mech.active] + dq_a, guess=guess).q
            Q = proj.Q
            jump = np.linalg.norm(q[mech.passive] - guess[mech.passive] - Q @ dq_a)
            if jump > 0.5 * np.linalg.norm(dq_a) * (1.0 + np.linalg.norm(Q, 2)):
                failed += 1
            else:
                found.append(q)
        except AssemblyError:
            failed += 1
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return found, failed


def diagnose_workspace(mech: Mechanism, samples: int = 20, step: float = 0.15, seed: int = 0) -> list[Diagnosis]:
    """:func:`diagnose` at each configuration of :func:`sample_workspace`."""
    return [diagnose(mech, q) for q in sample_workspace(mech, samples, step, seed)]


def diagnose_path(mech: Mechanism, qs: np.ndarray, every: int = 1) -> list[Diagnosis]:
    """:func:`diagnose` along a path of configurations (K x N), e.g. ``Results.q``, every
    ``every``-th sample."""
    qs = np.asarray(qs, dtype=float)
    if qs.ndim != 2 or qs.shape[1] != mech.N:
        raise InputError(f"qs must be a K x {mech.N} array of configurations, got shape {qs.shape}")
    return [diagnose(mech, q) for q in qs[:: max(1, int(every))]]


def format_table(rows: list[Diagnosis]) -> str:
    """A fixed-width text table of diagnoses."""
    head = f"{'#':>3} {'r':>3} {'rank':>4} {'d':>3} {'n-d':>4} {'A1':>3} {'sigma(A_p)':>11} {'sigma(Z_a)':>11} {'sigma(LP)':>10} {'|phi|':>9}"
    lines = [head, "-" * len(head)]
    for i, d in enumerate(rows):
        lines.append(
            f"{i:>3} {d.r:>3} {d.rank:>4} {d.d:>3} {d.redundancy:>4} {'yes' if d.assumption1 else 'NO':>3} "
            f"{d.assumption1_margin:>11.4g} {d.actuation_margin:>11.4g} {d.task_margin:>10.4g} {d.phi_norm:>9.2e}"
        )
    return "\n".join(lines)


def undetermined_passive(mech: Mechanism, proj: Projection) -> list[str]:
    """Passive joints that move without any active joint moving (the null space of A_p)."""
    if proj.assumption1:
        return []
    _, s, vt = np.linalg.svd(proj.A_p, full_matrices=True)
    rank = numerical_rank(s, proj.rtol)
    null = vt[rank:]
    involved = np.flatnonzero(np.abs(null).max(axis=0) > 1e-6)
    return [mech.coordinate_names[mech.passive[i]] for i in involved]


VERDICTS = ("assembled and controllable", "idle motions (handled)", "underactuated", "near singular",
            "cannot be assembled")
"""What ``projctl check`` concludes. The first four are judged over sampled configurations
(:func:`verdict`); "cannot be assembled" is a robot whose home pose does not close (refused at
load, its open loops named, with :func:`closure_hints`)."""


def verdict(mech: Mechanism, rows: list[Diagnosis], singular_margin: float = SINGULAR_MARGIN) -> tuple[str, str]:
    """The verdict of :data:`VERDICTS` over diagnosed configurations, and its detail.

    "underactuated" where some configuration is (:func:`sample_verdict`; the undetermined
    joints named); "near singular" where some configuration is; else "idle motions (handled)"
    when joints were locked for idle motions (:mod:`.idle`), else "assembled and controllable"."""
    if not rows:
        return "near singular", "no configuration could be diagnosed"
    kinds = [sample_verdict(mech, r, singular_margin) for r in rows]
    if "underactuated" in kinds:
        first = rows[kinds.index("underactuated")]
        names = undetermined_passive(mech, mech.projection(first.q))
        return "underactuated", f"d = {first.d} > n = {mech.n}; undetermined passive joints {names[:6]}"
    worst = min(rows, key=lambda r: min(r.assumption1_margin, r.actuation_margin))
    low = min(worst.assumption1_margin, worst.actuation_margin)
    if "near singular" in kinds:
        return "near singular", (f"smallest margin {low:.3g} (Assumption 1 {worst.assumption1_margin:.3g}, "
                                 f"actuation {worst.actuation_margin:.3g}) below {singular_margin:g}")
    if mech.locked_idle:
        return "idle motions (handled)", f"{len(mech.locked_idle)} locked: {mech.locked_idle}"
    return "assembled and controllable", f"smallest margin {low:.3g}"


def sample_verdict(mech: Mechanism, row: Diagnosis, singular_margin: float = SINGULAR_MARGIN) -> str:
    """One configuration's verdict: "underactuated", "near singular" or "controllable"."""
    if not row.assumption1:
        return "underactuated" if row.d > mech.n else "near singular"
    low = min(row.assumption1_margin, row.actuation_margin)
    return "near singular" if low < singular_margin else "controllable"


def require_assumption1(mech: Mechanism, proj: Projection, where: str) -> None:
    """Raise :class:`~projctl.errors.AssumptionError` where Assumption 1 fails (A_p rank deficient)."""
    if not proj.assumption1:
        names = undetermined_passive(mech, proj)
        kind = "underactuated: " if proj.d > mech.n else ""
        raise AssumptionError(
            f"{where}: {kind}Assumption 1 fails for {mech.name!r} (smallest singular value of A_p "
            f"{proj.assumption1_margin:.3g}, d = {proj.d}, n = {mech.n}); the passive joints "
            f"{names} are not determined by the active ones: add a closure or actuate one of them"
        )


def open_loops(mech: Mechanism, q: np.ndarray, tol: float = 1e-9) -> list[tuple[str, float]]:
    """The closures not closed at q: (label, ||phi_closure||) for each residual above ``tol``."""
    phi = mech.phi(q)
    out, row = [], 0
    for c in mech.closures:
        res = float(np.linalg.norm(phi[row : row + c.size]))
        row += c.size
        if res > tol:
            out.append((c.label, res))
    return out


TURNED = 0.1
"""A weld (6d) closure whose frames are turned more than this [rad] from each other at a
robot file's pose is tried as a point (3d) closure by :func:`closure_hints`."""


def closure_hints(mech: Mechanism, q: np.ndarray, assembled: bool, far: float = 0.5) -> list[str]:
    """What to change in a robot file whose loops are far from closed at the file's pose q.

    The weld (6d) closures in question are tried as point (3d) closures (the frames' origins
    coincide, their orientations free), from q:

    * ``assembled`` (the loops were closed, but by moving some joint more than ``far``): the
      welds turned more than :data:`TURNED` at q. When as points they close with every joint
      within ``far`` of q, the hint says so: the frames are turned, not apart.
    * not assembled: the open welds. Either as points the home assembles, or the geometry
      itself does not close (lengths or positions of the frames), not the closure type.
    """
    phi = mech.phi(q)
    chosen, row = [], 0
    for c in mech.closures:
        part = phi[row : row + c.size]
        row += c.size
        if c.size == 6 and len(c.translation) == 3:
            if (assembled and float(np.linalg.norm(part[3:])) > TURNED) or (
                    not assembled and float(np.linalg.norm(part)) > 1e-6):
                chosen.append(c.label)
    if not chosen:
        return [] if assembled else ["no weld (6d) closure is open: the geometry does not close (lengths or positions "
                                     "of the closure frames)"]
    relaxed = [replace(c, rotation=(), name=c.label) if c.label in chosen else c for c in mech.closures]
    point = Mechanism(mech.model, mech.active_names, relaxed, {}, q, name=mech.name, rtol=mech.rtol)
    try:
        closed = point.project(q, starts=2).q
    except AssemblyError:
        if assembled:
            return []
        return ["with the open weld closures as points (3d) the loops still stay open: the geometry does not close "
                "(lengths or positions of the closure frames), not the closure type"]
    change = float(np.abs(mech.difference(closed, q)).max())
    if assembled and change > far:
        return []
    return [f"with 'type: 3d' on {chosen} the loops close near the file's pose (largest joint change {change:.3g}): "
            "those frames are turned, not apart"]


def format_loops(loops: list[tuple[str, float]]) -> str:
    """The loops of :func:`open_loops` as text ("none" when every loop is closed)."""
    return ", ".join(f"{label} ||phi|| = {res:.3g}" for label, res in loops) or "none"


def require_assembled_home(mech: Mechanism, where: str) -> None:
    """Raise :class:`~projctl.errors.AssemblyError` where the home pose is off phi = 0, naming
    the loops that stay open and by how much."""
    loops = open_loops(mech, mech.home, 1e-8)
    if loops:
        raise AssemblyError(f"{where}: the home pose of {mech.name!r} is not assembled: open loops: "
                            f"{format_loops(loops)}; give a "
                            "home near a consistent configuration (mechanism.project(q) or the robot file's 'home')")
