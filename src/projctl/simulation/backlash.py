r"""Backlash: a transmission's dead zone, the measures of crossing it, and a sign pattern that avoids it.

A geared motor whose torque changes sign crosses its gear's backlash: for a moment it
transmits nothing and then takes up the play with an impact. On a redundantly actuated
mechanism (n > d) the motor torques that produce one motion form the affine family
tau_a = P1^+ tau_par + N xi (N spans null(P1), :attr:`projctl.core.projection.Projection.internal_basis`),
so the internal torque N xi can keep every motor on one side of zero (A. Mueller, "Internal
preload control of redundantly actuated parallel manipulators: its application to
backlash avoiding control", IEEE Trans. Robotics 21(4), 2005). This module:

* :class:`DeadZone`: the plant-side transmission model used to show what that buys;
* :func:`zero_crossings`, :func:`time_in_band`: the measures, per motor;
* :func:`plan_preload`: the sign pattern sigma chosen once for a path, for the ``preload``
  allocation (:mod:`projctl.core.allocation`): sigma_i tau_a,i >= tau_min,i at every step.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..control.preload import PreloadSchedule
from ..core.allocation import Preload, Reduced, preload_feasible
from ..core.validation import as_number
from ..errors import InputError
from .results import Results

EXHAUSTIVE_MOTORS = 8
"""Up to this many motors :func:`plan_preload` tries every sign pattern (2^n); above, a local search."""


@dataclass(frozen=True)
class DeadZone:
    r"""A transmission that loses the torque inside its backlash band:

        tau_out,i = tau_i if |tau_i| >= band_i, else 0     [N m].

    The gear floats in its play while the motor torque is small, and transmits the motor's
    torque once the play is taken up. It is the simplest model in which crossing zero costs
    torque; it leaves out the impact and the time the play takes to close.

    Attributes:
        band: the half-width [N m] of the band, a scalar or one per motor, >= 0.
    """

    band: float | tuple[float, ...]

    def __post_init__(self) -> None:
        values = np.atleast_1d(np.asarray(self.band, dtype=float)) if not isinstance(self.band, str) else None
        if values is None or values.ndim != 1 or not np.all(np.isfinite(values)) or np.any(values < 0):
            raise InputError(f"DeadZone band must be finite and >= 0 [N m] (a scalar or one per motor), "
                             f"got {self.band!r}")

    def apply(self, tau: np.ndarray) -> np.ndarray:
        """The transmitted torque [N m] of the commanded ``tau`` [N m]."""
        band = np.asarray(self.band, dtype=float)
        if band.size not in (1, tau.size):
            raise InputError(f"DeadZone band has {band.size} entries for {tau.size} motors: give one or one per motor")
        return np.where(np.abs(tau) >= band, tau, 0.0)


def zero_crossings(tau_a: np.ndarray) -> np.ndarray:
    """The sign changes of each motor's torque along a log (steps x n) [N m]; exact zeros are
    skipped (a torque that touches zero and returns does not cross)."""
    tau_a = np.asarray(tau_a, dtype=float)
    counts = np.zeros(tau_a.shape[1], dtype=int)
    for i in range(tau_a.shape[1]):
        s = np.sign(tau_a[:, i])
        s = s[s != 0]
        counts[i] = int(np.count_nonzero(s[1:] != s[:-1]))
    return counts


def time_in_band(tau_a: np.ndarray, band: float, dt: float) -> np.ndarray:
    """Seconds each motor's torque spends strictly inside (-band, band) [N m], for a log
    sampled every ``dt`` [s] (each sample counts for dt)."""
    band = as_number("band", band, nonnegative=True)
    dt = as_number("dt", dt, positive=True)
    return np.count_nonzero(np.abs(np.asarray(tau_a, dtype=float)) < band, axis=0) * dt


@dataclass(frozen=True)
class PreloadPlan:
    """The sign patterns :func:`plan_preload` chose for a path.

    Attributes:
        schedule: the :class:`~projctl.control.preload.PreloadSchedule` to give a controller
            (``controller.preload = plan.schedule`` with ``allocation="preload"``); one pattern
            when the path is backlash-free.
        feasible_fraction: the share of the sampled steps at which the pattern in force keeps
            every sign and floor within the limits (1: no motor inside its band anywhere).
        infeasible_t: the sampled times [s] where it cannot (there the allocation sends the
            torque of smallest floor violation, status ``"preload-unmet"``).
        crossings: the planned zero crossings of each motor (its sign changes in the schedule).
        search: "exhaustive" (every pattern at every sample, the optimal schedule over them) or
            "local" (one pattern by single sign flips, for n > :data:`EXHAUSTIVE_MOTORS`).
        patterns: the number of sign patterns evaluated.
    """

    schedule: PreloadSchedule
    feasible_fraction: float
    infeasible_t: np.ndarray
    crossings: np.ndarray
    search: str
    patterns: int

    @property
    def backlash_free(self) -> bool:
        """One pattern kept at every sampled step: no motor torque crosses zero or enters its band."""
        return self.feasible_fraction == 1.0 and len(self.schedule.preloads) == 1


def plan_preload(controller, results: Results, floor: float | np.ndarray, samples: int | None = None) -> PreloadPlan:
    r"""Choose for a path the sign patterns that keep sigma_i tau_a,i >= floor_i, changing them as
    rarely as possible.

    The path is a run's log (``results``, from :func:`projctl.simulation.loop.simulate`; any
    allocation: the motion does not depend on it). At every logged step (or ``samples`` evenly
    spaced ones: faster, but a step between two samples may then find its pattern infeasible) the
    controller's law is evaluated at the logged state (``controller.torque``), giving the
    motion's torques tau_a = tau0 + N xi of that step
    (:func:`~projctl.core.allocation.reduced_problem`). A pattern is feasible at a step
    when some torque satisfying them keeps every sign and floor within the limits
    (:func:`~projctl.core.allocation.preload_feasible`).

    For n <= :data:`EXHAUSTIVE_MOTORS` every pattern is tested at every sample and the schedule
    is the exact optimum, over those samples, of (by priority): the fewest samples where the
    pattern in force is infeasible (the time spent in the band), then the fewest sign changes
    (the zero crossings), then the smallest sum of squared torques (the cheapest preload); a
    dynamic programme over the samples (Viterbi), the cost of a change being the number of
    motors that change sign. A path on which one pattern is feasible throughout gets that
    single pattern: backlash-free. Above that size, one pattern by a local search.

    Raises:
        InputError: a floor at or above a torque limit, no torque limits, or a log without steps.
    """
    from ..control.laws import ProjectedController

    if not isinstance(controller, ProjectedController):
        raise InputError(f"controller must be a projctl controller, got {type(controller).__name__}")
    if not isinstance(results, Results) or results.t.size == 0:
        raise InputError("results must be the Results of a run with at least one step")
    mech = controller.mechanism
    n = mech.n
    lim = controller.torque_limit
    if lim is None:
        raise InputError("plan_preload needs the controller's torque_limit: the preload allocation keeps its "
                         "floors within the limits")
    Preload.checked(np.ones(n), floor, n, lim)  # the floor's checks, before any work
    if samples is None:
        samples = results.t.size
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError(f"samples must be a positive integer or None (every step), got {samples!r}")
    idx = np.unique(np.linspace(0, results.t.size - 1, min(samples, results.t.size)).round().astype(int))
    times = results.t[idx]
    problems = []
    for i in idx:
        q, qdot = results.q[i], results.qdot[i]
        out = controller.torque(float(results.t[i]), q, qdot)
        proj = mech.projection(q)
        problems.append(Reduced(proj.Z_a, proj.Z.T @ out.tau_par, proj.rtol))

    def evaluate(signs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pre = Preload.checked(signs, floor, n, lim)
        ok = np.zeros(len(problems), dtype=bool)
        cost = np.zeros(len(problems))
        for j, red in enumerate(problems):
            ok[j], tau = preload_feasible(red, pre, lim)
            cost[j] = float(tau @ tau)
        return ok, cost

    if n <= EXHAUSTIVE_MOTORS:
        patterns = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
        results_ = [evaluate(sg) for sg in patterns]
        ok = np.array([r[0] for r in results_]).T  # samples x patterns
        cost = np.array([r[1] for r in results_]).T
        path = _viterbi(ok, cost, patterns)
        chosen = patterns[path]
        in_force_ok = ok[np.arange(len(problems)), path]
        change = np.flatnonzero(np.any(chosen[1:] != chosen[:-1], axis=1)) + 1
        keep = np.concatenate([[0], change])
        schedule = PreloadSchedule.checked(times[keep], chosen[keep], floor, n, lim)
        search, tried = "exhaustive", len(patterns)
    else:
        S = len(problems)
        majority = np.sign(np.sum([red.tau0 for red in problems], axis=0) / max(S, 1))
        majority[majority == 0] = 1.0
        best_ok, best_cost = evaluate(majority)
        best, tried = majority, 1
        improved = True
        while improved and not best_ok.all():
            improved = False
            for i in range(n):
                trial = best.copy()
                trial[i] = -trial[i]
                t_ok, t_cost = evaluate(trial)
                tried += 1
                if (t_ok.sum(), -t_cost.sum()) > (best_ok.sum(), -best_cost.sum()):
                    best, best_ok, best_cost, improved = trial, t_ok, t_cost, True
        schedule = PreloadSchedule.checked(times[:1], best[None, :], floor, n, lim)
        in_force_ok, search = best_ok, "local"
    return PreloadPlan(schedule, float(in_force_ok.mean()), times[~in_force_ok].copy(), schedule.switches, search,
                       tried)


def _viterbi(ok: np.ndarray, cost: np.ndarray, patterns: np.ndarray) -> np.ndarray:
    """The pattern index per sample minimising (infeasible samples, sign changes, torque cost),
    lexicographically; ``ok``, ``cost``: samples x patterns."""
    S, K = ok.shape
    n = patterns.shape[1]
    # Integer-exact lexicographic weights: a sample in the band outweighs every possible change,
    # a change outweighs the whole (normalised, < 1) torque cost.
    change = (patterns[:, None, :] != patterns[None, :, :]).sum(axis=2).astype(float)  # K x K
    w_band = float(n * S + 1)
    scale = max(float(cost.max()), 1e-300) * S * 2.0
    step = np.where(ok, 0.0, w_band) + cost / scale
    D = step[0].copy()
    back = np.zeros((S, K), dtype=np.int64)
    for s in range(1, S):
        total = D[:, None] + change  # from pattern p to p'
        back[s] = np.argmin(total, axis=0)
        D = total[back[s], np.arange(K)] + step[s]
    path = np.zeros(S, dtype=np.int64)
    path[-1] = int(np.argmin(D))
    for s in range(S - 1, 0, -1):
        path[s - 1] = back[s, path[s]]
    return path
