r"""Exciting trajectories: motor motions that make the closed chain's regressor well conditioned.

The motion is a finite Fourier series (Swevers et al.) in d independent motor coordinates
(the mechanism's motor task, :func:`projctl.model.files.default_task`: all the motors when
n = d, the d that determine the motion best when n > d), started and ended at rest at home
by a quintic window w(t) over ``ramp`` seconds at each end:

    x_i(t) = x_home,i + w(t) f_i(t),   f_i(t) = sum_{l=1}^{L} a_il sin(l w_f t) + b_il (cos(l w_f t) - 1),

w_f = 2 pi f_0 [rad/s], f_0 the base frequency (default 0.2 Hz: harmonics up to 1 Hz,
motor speeds of a few rad/s, where friction and inertia both show). The coefficients minimize the condition number of the
column-normalized stacked regressor [Pi-projected base regressor, friction columns] at
``samples`` instants, subject to, at every instant:

* every coordinate within the model's joint limits (where given: finite, lower < upper);
* every motor velocity within its velocity limit (the model's, where finite and > 0);
* the nominal model's motor torques within the torque limit (the mechanism's or the
  model's effort limit), friction included;
* the Assumption 1 margin sigma_min(A_p), and sigma_min of the excited coordinates' rows of
  the null-space basis Z (how well they determine the motion), above ``margin`` (away from
  singularities; by default half the smaller of the two at home).

Search: ``candidates`` random coefficient sets (seeded), each scaled to the largest feasible
amplitude by bisection, the best refined by Nelder-Mead on the same penalized objective.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize

from ..core.tolerance import SINGULAR_MARGIN
from ..errors import AssemblyError, IdentificationError, InputError
from ..model.drives import MotorFriction
from ..model.frames import JointTask
from ..model.mechanism import Mechanism
from .regressor import BaseParameters, ChainRegressor, base_parameters, standard_parameters


@dataclass
class Excitation:
    """A designed excitation.

    Attributes:
        coordinates: the indices (in q) of the excited coordinates; names: their joints.
        duration, ramp: [s]; harmonics: L; base_frequency: f_0 [Hz]; a, b: the coefficients
            (d x L) [rad] (m).
        home: x_home of the coordinates.
        condition: the condition number of the stacked regressor on it.
        max_torque: the nominal model's largest |tau_a| along it [N m]; max_speed [rad/s];
        min_margin: the smallest margin along it (Assumption 1's, or the excited coordinates').
    """

    coordinates: tuple[int, ...]
    names: list[str]
    duration: float
    ramp: float
    harmonics: int
    base_frequency: float
    a: np.ndarray
    b: np.ndarray
    home: np.ndarray
    condition: float
    max_torque: float
    max_speed: float
    min_margin: float

    @property
    def task(self) -> JointTask:
        """The joint task the trajectory is written for."""
        return JointTask(self.coordinates, name="excitation")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, xdot, xddot) at t [s] ([rad], [rad/s], [rad/s^2])."""
        return _evaluate(self.a, self.b, self.home, self.duration, self.ramp, np.atleast_1d(float(t)),
                         self.base_frequency)[0]

    def samples(self, rate: float = 200.0) -> tuple[np.ndarray, np.ndarray]:
        """(t, x) at ``rate`` [Hz] over [0, duration]."""
        t = np.linspace(0.0, self.duration, int(round(self.duration * rate)) + 1)
        x = np.array([self(ti)[0] for ti in t])
        return t, x

    def write(self, path: str | Path, rate: float = 200.0) -> Path:
        """The trajectory file: a CSV with a ``t`` column [s] and one column per excited joint,
        which ``SampledTrajectory.from_csv``, a robot file's ``trajectory:`` key and ``projctl
        simulate --trajectory`` read."""
        path = Path(path)
        t, x = self.samples(rate)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", *self.names])
            for ti, xi in zip(t, x):
                w.writerow([f"{ti:.6f}", *(f"{v:.12g}" for v in xi)])
        return path


def _window(t: np.ndarray, duration: float, ramp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic window (0 at rest at both ends, 1 in between) and its two derivatives."""
    w = np.ones_like(t)
    dw = np.zeros_like(t)
    ddw = np.zeros_like(t)
    for sign, s in ((1.0, t / ramp), (-1.0, (duration - t) / ramp)):
        inside = (s >= 0) & (s < 1)
        si = s[inside]
        w[inside] *= 10 * si**3 - 15 * si**4 + 6 * si**5
        dw[inside] = sign * (30 * si**2 - 60 * si**3 + 30 * si**4) / ramp
        ddw[inside] = (60 * si - 180 * si**2 + 120 * si**3) / ramp**2
        w[s < 0] = 0.0
    return w, dw, ddw


def _evaluate(a: np.ndarray, b: np.ndarray, home: np.ndarray, duration: float, ramp: float, t: np.ndarray,
              f0: float):
    """[(x, xdot, xddot)] at the times t."""
    L = a.shape[1]
    wf = 2.0 * math.pi * f0
    ell = np.arange(1, L + 1) * wf
    ph = np.outer(t, ell)
    s, c = np.sin(ph), np.cos(ph)
    f = s @ a.T + (c - 1.0) @ b.T
    df = (c * ell) @ a.T - (s * ell) @ b.T
    ddf = -(s * ell**2) @ a.T - (c * ell**2) @ b.T
    w, dw, ddw = _window(t, duration, ramp)
    x = home + w[:, None] * f
    v = dw[:, None] * f + w[:, None] * df
    acc = ddw[:, None] * f + 2 * dw[:, None] * df + w[:, None] * ddf
    return list(zip(x, v, acc))


class _Evaluator:
    """The regressor, torques and limits of the nominal model along a candidate."""

    def __init__(self, mech: Mechanism, base: BaseParameters, coords: tuple[int, ...], times: np.ndarray,
                 margin: float, torque_limit: np.ndarray | None, speed_limit: np.ndarray | None,
                 friction: MotorFriction | None) -> None:
        self.mech, self.base, self.coords, self.times = mech, base, coords, times
        self.margin, self.torque_limit, self.speed_limit = margin, torque_limit, speed_limit
        self.friction = friction
        self.pi = standard_parameters(mech)
        model = mech.model
        lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        bounded = np.isfinite(lo) & np.isfinite(hi) & (lo < hi)  # (a URDF without limits gives lower = upper)
        self.lower, self.upper = np.where(bounded, lo, -np.inf), np.where(bounded, hi, np.inf)
        self.reg = ChainRegressor(mech)

    def __call__(self, a: np.ndarray, b: np.ndarray, home: np.ndarray, duration: float, ramp: float, f0: float):
        """(condition number, worst violation >= 0 (0: feasible), max |tau|, max speed, min margin)."""
        mech = self.mech
        rows = []
        violation, max_tau, max_speed, min_margin = 0.0, 0.0, 0.0, np.inf
        self.reg.guess = mech.home.copy()
        for x, v, acc in _evaluate(a, b, home, duration, ramp, self.times, f0):
            try:
                cr, margin = self.reg.rows_at(self.coords, x, v, acc)
            except AssemblyError:
                return np.inf, np.inf, np.inf, np.inf, 0.0
            qd_a = cr.qdot[mech.active]
            tau = cr.Y @ self.pi
            if self.friction is not None:
                tau = tau + self.friction.torque(qd_a)
            over = [np.max(np.maximum(self.lower - cr.q, 0.0) + np.maximum(cr.q - self.upper, 0.0))]
            if self.torque_limit is not None:
                over.append(float(np.max(np.abs(tau) / self.torque_limit)) - 1.0)
            if self.speed_limit is not None:
                over.append(float(np.max(np.abs(qd_a) / self.speed_limit)) - 1.0)
            over.append((self.margin - margin) / self.margin if self.margin > 0 else 0.0)
            violation = max(violation, max(0.0, *over))
            max_tau, max_speed = max(max_tau, float(np.max(np.abs(tau)))), max(max_speed, float(np.max(np.abs(qd_a))))
            min_margin = min(min_margin, margin)
            cols = [cr.Y[:, self.base.independent], cr.Pi * qd_a, cr.Pi * np.tanh(qd_a / 1e-2)]
            rows.append(np.hstack(cols))
        W = np.vstack(rows)
        norms = np.linalg.norm(W, axis=0)
        if np.any(norms == 0.0):
            return np.inf, violation, max_tau, max_speed, min_margin
        s = np.linalg.svd(W / norms, compute_uv=False)
        cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
        return cond, violation, max_tau, max_speed, min_margin


def _limits(values: np.ndarray) -> np.ndarray | None:
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v) & (v > 0)
    if not ok.any():
        return None
    return np.where(ok, v, np.inf)


def design_excitation(mech: Mechanism, duration: float = 10.0, harmonics: int = 5, *, amplitude: float = 0.5,
                      base_frequency: float = 0.2,
                      ramp: float = 1.0, samples: int = 80, candidates: int = 12, refine: int = 150,
                      margin: float | None = None, seed: int = 0, torque_limit=None,
                      base: BaseParameters | None = None) -> Excitation:
    """Design an exciting trajectory for ``mech`` (see the module docstring).

    Args:
        duration: [s]; harmonics: L; amplitude: the largest deviation from home tried [rad] (m);
        base_frequency: f_0 [Hz];
        ramp: the rest-to-motion window at each end [s]; samples: instants the regressor and
            the limits are checked at; candidates, refine: the random starts and Nelder-Mead's
            evaluations; margin: the smallest margin allowed (see the module docstring; None:
            half its value at home, at least 3 x projctl.core.tolerance.SINGULAR_MARGIN);
            seed: the search's seed.
        torque_limit: the motors' limit [N m] (a scalar or one per motor; None: the mechanism's
            ``torque_limit``, else the URDF's effort limits where positive; inf: none).

    Raises:
        InputError: a setting out of range.
        IdentificationError: no feasible exciting motion found.
    """
    from ..model.files import default_task

    for name, value in (("duration", duration), ("amplitude", amplitude), ("ramp", ramp),
                        ("base_frequency", base_frequency)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number, got {value!r}")
    if 2 * ramp >= duration:
        raise InputError(f"duration ({duration} s) must exceed twice the ramp ({ramp} s)")
    for name, value in (("harmonics", harmonics), ("samples", samples), ("candidates", candidates)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"{name} must be a positive integer, got {value!r}")
    task = default_task(mech)["motors"]
    coords = tuple(int(c) for c in task.coordinates)
    home_proj = mech.projection(mech.home)
    at_home = min(home_proj.assumption1_margin, float(np.linalg.svd(home_proj.Z[list(coords)], compute_uv=False)[-1]))
    if margin is None:
        margin = max(3.0 * SINGULAR_MARGIN, 0.5 * at_home)
    if at_home < margin:
        raise IdentificationError(f"the home of {mech.name!r} is too near a singularity to excite from: its margin "
                                  f"{at_home:.3g} is below the {margin:.3g} required (Assumption 1's, or the motors' "
                                  "rows of Z): give the robot file a home clear of singularities")
    base = base or base_parameters(mech)
    if torque_limit is not None:
        limit = _limits(np.broadcast_to(np.asarray(torque_limit, dtype=float), (mech.n,)))
    else:
        limit = mech.torque_limit if mech.torque_limit is not None else _limits(mech.model.effortLimit[mech.active])
    if limit is not None:  # a limit the robot cannot keep at rest at home leaves no motion to design
        rest, _ = ChainRegressor(mech).rows_at(coords, mech.home[list(coords)], np.zeros(len(coords)),
                                               np.zeros(len(coords)))
        hold = np.abs(rest.Y @ standard_parameters(mech))
        if np.any(hold > limit):
            i = int(np.argmax(hold / limit))
            raise IdentificationError(f"{mech.name!r} needs {hold[i]:.4g} N m on motor {mech.active_names[i]} to hold "
                                      f"its home pose, above its torque limit {limit[i]:.4g} N m (the robot file's "
                                      "torque_limit, or the URDF's effort): correct the limit or the masses, or "
                                      "give the excitation its own limit")
    speed = _limits(mech.model.velocityLimit[mech.active])
    times = np.linspace(ramp, duration - ramp, samples)
    ev = _Evaluator(mech, base, coords, times, margin, limit, speed, mech.friction)
    home = mech.home[list(coords)]
    d, L = len(coords), harmonics
    rng = np.random.default_rng(seed)

    def shape(z: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        a, b = z[: d * L].reshape(d, L), z[d * L :].reshape(d, L)
        f = np.array([e[0] for e in _evaluate(a, b, np.zeros(d), duration, ramp, np.linspace(0, duration, 400),
                                base_frequency)])
        peak = float(np.max(np.abs(f))) or 1.0
        return a * (s * amplitude / peak), b * (s * amplitude / peak)

    def largest_feasible(z: np.ndarray):
        """(the largest feasible scale in (0, 1] found by bisection, its evaluation), or None."""
        a, b = shape(z, 1.0)
        out = ev(a, b, home, duration, ramp, base_frequency)
        if out[1] <= 0.0 and np.isfinite(out[0]):
            return 1.0, out
        lo, hi, best = 0.0, 1.0, None
        for _ in range(7):
            s = 0.5 * (lo + hi)
            a, b = shape(z, s)
            out = ev(a, b, home, duration, ramp, base_frequency)
            if out[1] <= 0.0 and np.isfinite(out[0]):
                best, lo = (s, out), s
            else:
                hi = s
        return best

    found = []
    for _ in range(candidates):
        z = rng.normal(0.0, 1.0, 2 * d * L) / np.tile(np.arange(1, L + 1), 2 * d)  # (weaker high harmonics)
        best = largest_feasible(z)
        if best is not None:
            found.append((best[1][0], z, best[0]))
    if not found:
        raise IdentificationError(f"no feasible exciting motion of {mech.name!r} found around its home within the "
                                  "joint, speed and torque limits and the singularity margin: lower --amplitude, "
                                  "or check the limits and the home")
    cond, z, s = min(found, key=lambda item: item[0])
    z = z * s

    def objective(zz: np.ndarray) -> float:
        c, viol, *_ = ev(zz[: d * L].reshape(d, L), zz[d * L :].reshape(d, L), home, duration, ramp, base_frequency)
        return math.log(c) + 1e3 * viol if np.isfinite(c) else 1e6

    a0, b0 = shape(z / s, s)
    z0 = np.concatenate([a0.ravel(), b0.ravel()])
    if refine > 0:
        sol = scipy.optimize.minimize(objective, z0, method="Nelder-Mead",
                                      options={"maxfev": refine, "xatol": 1e-4, "fatol": 1e-4})
        if sol.fun < objective(z0):
            z0 = sol.x
    a, b = z0[: d * L].reshape(d, L), z0[d * L :].reshape(d, L)
    cond, viol, max_tau, max_speed, min_margin = ev(a, b, home, duration, ramp, base_frequency)
    if viol > 0.0:  # (the refinement keeps feasibility by its penalty; never return a violating motion)
        a, b = shape(z / s, s)
        cond, viol, max_tau, max_speed, min_margin = ev(a, b, home, duration, ramp, base_frequency)
    return Excitation(coords, [mech.coordinate_names[i] for i in coords], float(duration), float(ramp), L, float(base_frequency), a, b, home,
                      cond, max_tau, max_speed, min_margin)
