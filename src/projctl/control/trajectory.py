"""Desired task motions: the :class:`Trajectory` protocol and the library's trajectories.

Any callable ``t -> (x_d, xd_dot, xdd_d)`` is a trajectory. One that also has a method
``compiled()`` returning a :class:`~projctl._kernels.layout.Target` (or None) is evaluated
inside the compiled step and the compiled loop; :func:`sine_target`,
:func:`piecewise_target` and :func:`explicit_target` build the forms the kernels know
(``Sinusoid``, ``Constant``, ``MinimumJerk``, ``Waypoints`` and ``SampledTrajectory`` have one). A trajectory without a compiled
form still reaches the compiled loop of :func:`projctl.simulation.simulate`: it is sampled
once at the control instants before the loop, in one call where it has a ``sample(t)``
method or vectorises over t (:func:`sample_on_grid`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from .. import _core
from .._kernels.layout import Target, explicit_target, piecewise_target, sine_target
from ..core.validation import as_1d, as_number, as_vector

__all__ = ["Constant", "MinimumJerk", "SampledTrajectory", "Sinusoid", "Target", "Trajectory", "Waypoints",
           "explicit_target", "sine_target", "trajectory_from_spec"]


@runtime_checkable
class Trajectory(Protocol):
    """x_d, xd_dot, xdd_d [m or rad, /s, /s^2] at time t [s]; optionally ``compiled() -> Target | None``."""

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class Sinusoid:
    """x_d(t) = center + amplitude * sin(omega t + phase), per component ([m], [rad/s], [rad])."""

    center: npt.ArrayLike
    amplitude: npt.ArrayLike
    omega: npt.ArrayLike
    phase: npt.ArrayLike

    def __post_init__(self) -> None:
        c = as_1d("center", self.center)
        k = c.size
        for name in ("amplitude", "omega", "phase"):
            try:
                v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (k,)).copy()
            except (TypeError, ValueError) as exc:
                raise_input(name, k, exc)
            object.__setattr__(self, name, as_vector(name, v, k))
        object.__setattr__(self, "center", c)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # The function the compiled step evaluates: the same numbers on every path.
        return _function(self)(float(t))

    def __getstate__(self) -> dict:
        return _without_function(self)

    def compiled(self) -> Target:
        return sine_target(self.center, self.amplitude, self.omega, self.phase)  # type: ignore[arg-type]


def _function(trajectory) -> Target:
    """The trajectory's compiled form (a function of t), made once and kept on it."""
    fn = trajectory.__dict__.get("_function")
    if fn is None:
        fn = trajectory.compiled()
        object.__setattr__(trajectory, "_function", fn)
    return fn


def _without_function(trajectory) -> dict:
    """The trajectory's state for pickling, without its compiled function (made again on use)."""
    return {k: v for k, v in trajectory.__dict__.items() if k != "_function"}


def raise_input(name: str, k: int, exc: Exception) -> None:
    from ..errors import InputError

    raise InputError(f"{name} must be a number or a vector of length {k}") from exc


@dataclass(frozen=True)
class Constant:
    """A set point x_d, with zero velocity and acceleration."""

    x: npt.ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", as_1d("x", self.x))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(self.x)
        z = np.zeros_like(x)
        return x.copy(), z, z.copy()

    def compiled(self) -> Target:
        x = np.asarray(self.x, dtype=float)
        return explicit_target(x, np.zeros_like(x), np.zeros_like(x))


@dataclass(frozen=True)
class MinimumJerk:
    """A rest-to-rest minimum-jerk move from x0 to x1 in ``duration`` [s], then holding x1."""

    x0: npt.ArrayLike
    x1: npt.ArrayLike
    duration: float

    def __post_init__(self) -> None:
        x0 = as_1d("x0", self.x0)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "x1", as_1d("x1", self.x1, x0.size))
        object.__setattr__(self, "duration", as_number("duration", self.duration, positive=True))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = as_number("t", t)
        x0, x1 = np.asarray(self.x0, float), np.asarray(self.x1, float)
        s = min(max(t / self.duration, 0.0), 1.0)
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.duration if 0 < s < 1 else 0.0
        ddp = (60 * s - 180 * s**2 + 120 * s**3) / self.duration**2 if 0 < s < 1 else 0.0
        d = x1 - x0
        return x0 + p * d, dp * d, ddp * d

    def compiled(self) -> Target:
        """The quintic x0 + (x1 - x0)(10 s^3 - 15 s^4 + 6 s^5), s = t / duration, as one segment."""
        x0, T = np.asarray(self.x0, float), float(self.duration)
        d = np.asarray(self.x1, float) - x0
        z = np.zeros_like(x0)
        return piecewise_target(np.array([0.0, T]), np.array([[x0, z, z, 10 * d / T**3, -15 * d / T**4,
                                                                6 * d / T**5]]))

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, xd_dot, xdd_d at every time of ``t`` (one row each), in one vectorised call."""
        s = np.clip(np.asarray(t, dtype=float) / self.duration, 0.0, 1.0)[:, None]
        inside = (s > 0) & (s < 1)
        d = np.asarray(self.x1, float) - np.asarray(self.x0, float)
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = np.where(inside, (30 * s**2 - 60 * s**3 + 30 * s**4) / self.duration, 0.0)
        ddp = np.where(inside, (60 * s - 180 * s**2 + 120 * s**3) / self.duration**2, 0.0)
        return np.asarray(self.x0, float) + p * d, dp * d, ddp * d


def _rows(name: str, value: npt.ArrayLike, what: str) -> np.ndarray:
    """``value`` as a float array of rows (a 1-D array is one component per row), or InputError."""
    from ..errors import InputError

    try:
        X = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be {what} ({exc})") from exc
    return X.reshape(-1, 1) if X.ndim == 1 else X


def _quintic(p0, p1, v0, v1, a0, a1, T):
    """Coefficients (6, k) of the quintic with these boundary values over [0, T]."""
    T2, T3, T4, T5 = T * T, T**3, T**4, T**5
    c0, c1, c2 = p0, v0, a0 / 2.0
    # The three conditions at T solved in closed form (the standard quintic boundary problem).
    c3 = (20 * (p1 - p0) - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2) / (2 * T3)
    c4 = (30 * (p0 - p1) + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2) / (2 * T4)
    c5 = (12 * (p1 - p0) - 6 * (v1 + v0) * T - (a0 - a1) * T2) / (2 * T5)
    return np.array([c0, c1, c2, c3, c4, c5])


class Waypoints:
    """Quintic segments through task-space waypoints: position, velocity and acceleration
    continuous, at rest at the first and last waypoint.

    Args:
        points: K x k waypoints x_0 ... x_{K-1} [m or rad].
        durations: K - 1 segment durations [s], positive.
        start: the time of the first waypoint [s]; before it the trajectory holds x_0, after
            the last it holds x_{K-1}.

    At an interior waypoint the velocity is the average slope of its two segments,
    (x_{i+1} - x_{i-1}) / (T_i + T_{i+1}), and the acceleration is zero: each segment is then
    the quintic with those boundary values, so the three are continuous everywhere.
    """

    def __init__(self, points: npt.ArrayLike, durations: npt.ArrayLike, start: float = 0.0) -> None:
        from ..errors import InputError

        P = _rows("points", points, "a K x k array of waypoints")
        if P.ndim != 2 or P.shape[0] < 2 or not np.all(np.isfinite(P)):
            raise InputError(f"points must be at least two finite waypoints (a K x k array), got shape {P.shape}")
        T = as_vector("durations", np.atleast_1d(np.asarray(durations, dtype=float)), P.shape[0] - 1)
        if np.any(T <= 0):
            raise InputError(f"durations must be positive [s], got {T.tolist()}")
        self.points, self.durations, self.start = P, T, as_number("start", start)
        K = P.shape[0]
        V = np.zeros_like(P)
        for i in range(1, K - 1):
            V[i] = (P[i + 1] - P[i - 1]) / (T[i - 1] + T[i])
        self._knots = self.start + np.concatenate([[0.0], np.cumsum(T)])
        zero = np.zeros(P.shape[1])
        self._coeffs = [_quintic(P[i], P[i + 1], V[i], V[i + 1], zero, zero, T[i]) for i in range(K - 1)]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # The compiled segments, as the controller evaluates them.
        return _function(self)(as_number("t", t))

    def __getstate__(self) -> dict:
        return _without_function(self)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The segments evaluated in numpy (the oracle of the compiled form)."""
        t = as_number("t", t)
        knots = self._knots
        if t <= knots[0]:
            z = np.zeros(self.points.shape[1])
            return self.points[0].copy(), z, z.copy()
        if t >= knots[-1]:
            z = np.zeros(self.points.shape[1])
            return self.points[-1].copy(), z, z.copy()
        i = min(int(np.searchsorted(knots, t, side="right")) - 1, len(self._coeffs) - 1)
        s = t - knots[i]
        c = self._coeffs[i]
        x = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
        v = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
        a = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))
        return x, v, a

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, xd_dot, xdd_d at every time of ``t`` (one row each), in one vectorised call."""
        t = np.asarray(t, dtype=float)
        knots = self._knots
        C = np.array(self._coeffs)  # segments x 6 x k
        i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(self._coeffs) - 1)
        s = np.clip(t - knots[i], 0.0, self.durations[i])[:, None]
        c = C[i]  # len(t) x 6 x k
        x = c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * (c[:, 3] + s * (c[:, 4] + s * c[:, 5]))))
        v = c[:, 1] + s * (2 * c[:, 2] + s * (3 * c[:, 3] + s * (4 * c[:, 4] + s * 5 * c[:, 5])))
        a = 2 * c[:, 2] + s * (6 * c[:, 3] + s * (12 * c[:, 4] + s * 20 * c[:, 5]))
        before, after = t <= knots[0], t >= knots[-1]
        x[before], x[after] = self.points[0], self.points[-1]
        v[before | after] = 0.0
        a[before | after] = 0.0
        return x, v, a

    def compiled(self) -> Target:
        """The quintic segments between the knots, for the compiled controller."""
        return piecewise_target(self._knots, np.array(self._coeffs))

    @property
    def duration(self) -> float:
        """The time from the first waypoint to the last [s]."""
        return float(self._knots[-1] - self._knots[0])


class SampledTrajectory:
    """A trajectory from samples x(t_i), interpolated by a cubic spline (scipy's, C2: position,
    velocity and acceleration continuous; not-a-knot ends), held constant outside [t_0, t_end].

    Args:
        t: increasing sample times [s] (at least 4).
        x: the samples, one row per time (len(t) x k).
    """

    def __init__(self, t: npt.ArrayLike, x: npt.ArrayLike) -> None:
        from scipy.interpolate import CubicSpline

        from ..errors import InputError

        times = as_vector("t", t)
        X = _rows("x", x, "a numeric array of samples")
        if times.size < 4 or X.shape[0] != times.size or not np.all(np.isfinite(X)):
            raise InputError(f"need at least 4 finite samples, one row of x per time; got {times.size} times and "
                             f"x of shape {X.shape}")
        if np.any(np.diff(times) <= 0):
            raise InputError("t must be strictly increasing")
        self.t, self.x = times, X
        self._spline = CubicSpline(times, X, axis=0)
        self._d1, self._d2 = self._spline.derivative(1), self._spline.derivative(2)

    @classmethod
    def from_csv(cls, path: str | Path) -> SampledTrajectory:
        """Read a CSV with a header: a column ``t`` [s] and the task's components in the other
        columns, in order."""
        import csv

        from ..errors import InputError

        path = Path(path)
        try:
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise InputError(f"trajectory file {path}: {exc.strerror or exc}") from exc
        except (UnicodeDecodeError, csv.Error) as exc:
            raise InputError(f"trajectory file {path} is not a text CSV ({exc}): give a CSV with a 't' column "
                             "and the task's components") from exc
        if len(rows) < 2 or "t" not in [h.strip() for h in rows[0]]:
            raise InputError(f"trajectory file {path}: needs a header with a 't' column and at least 4 rows")
        header = [h.strip() for h in rows[0]]
        it = header.index("t")
        try:
            data = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
        except ValueError as exc:
            raise InputError(f"trajectory file {path}: every value must be a number ({exc})") from exc
        if data.ndim != 2 or data.shape[1] != len(header):
            raise InputError(f"trajectory file {path}: every row must have {len(header)} values")
        try:
            return cls(data[:, it], np.delete(data, it, axis=1))
        except InputError as exc:
            raise InputError(f"trajectory file {path}: {exc}") from exc

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = as_number("t", t)
        if t <= self.t[0] or t >= self.t[-1]:
            z = np.zeros(self.x.shape[1])
            return (self.x[0] if t <= self.t[0] else self.x[-1]).copy(), z, z.copy()
        return self._spline(t), self._d1(t), self._d2(t)

    def compiled(self) -> Target:
        """The spline's cubic segments (scipy's coefficients, in increasing powers)."""
        C = np.asarray(self._spline.c)  # 4 x segments x k, the highest power first
        return piecewise_target(self.t, np.transpose(C[::-1], (1, 0, 2)))

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, xd_dot, xdd_d at every time of ``t`` (one row each), in one vectorised call."""
        t = np.asarray(t, dtype=float)
        x, v, a = self._spline(t), self._d1(t), self._d2(t)
        before, after = t <= self.t[0], t >= self.t[-1]
        x[before], x[after] = self.x[0], self.x[-1]
        v[before | after] = 0.0
        a[before | after] = 0.0
        return x, v, a


# The times at which a vectorised call of a plain function is checked against its own
# pointwise values (as fractions of the grid).
_CHECKS = (0.0, 0.29, 0.5, 0.71, 1.0)


def _vectorised(trajectory: Trajectory, t: np.ndarray, k: int) -> list[np.ndarray] | None:
    """A plain function's values on the whole grid from one call, or None where it does not
    vectorise. Tried with t as a column (T x 1: per-component vectors broadcast to T x k), then
    as a vector (T,); kept only when the three parts have the shape (T, k) (or (k, T) from a
    vector t) and equal the function's own values at five of the times to 1e-12 relative."""
    T = len(t)
    picks = sorted({int(round(f * (T - 1))) for f in _CHECKS})
    expected: list[list[np.ndarray]] | None = None  # its pointwise values there, made once
    for arg in (t[:, None], t):
        try:
            with np.errstate(all="ignore"):
                out = trajectory(arg)  # type: ignore[arg-type]
            if not isinstance(out, (tuple, list)) or len(out) != 3:
                continue
            parts = [np.asarray(p, dtype=float) for p in out]
        except Exception:  # noqa: BLE001 - a user's scalar function may fail on an array in any way
            continue
        shaped = []
        for p in parts:
            if p.shape == (T, k):
                shaped.append(p)
            elif arg.ndim == 1 and p.shape == (k, T):
                shaped.append(p.T)
            elif arg.ndim == 1 and k == 1 and p.shape == (T,):
                shaped.append(p[:, None])
        if len(shaped) != 3:
            continue
        if expected is None:
            points = [trajectory(float(t[i])) for i in picks]
            expected = [[np.asarray(point[j], dtype=float).reshape(-1) for j in range(3)] for point in points]
        if all(v.shape == (k,) and np.allclose(shaped[j][i], v, rtol=1e-12,
                                               atol=1e-12 * max(1.0, float(np.max(np.abs(v), initial=0.0))))
               for i, point in zip(picks, expected) for j, v in enumerate(point)):
            return shaped
    return None


def sample_on_grid(trajectory: Trajectory, t: np.ndarray, k: int) -> np.ndarray:
    """The rows [x_d, xd_dot, xdd_d] (len(t) x 3k) of a trajectory at the times ``t`` [s]: one
    vectorised call where it has a ``sample`` method or, for a plain function, where one call
    on the whole grid gives its own pointwise values (see :func:`_vectorised`; the function is
    then called a few more times, on an array and at five times); else one call per time.
    Checked once.

    Raises:
        InputError: a value of the wrong size, or not finite (the first such time is named).
    """
    from ..errors import InputError

    sample = getattr(trajectory, "sample", None)
    try:
        if callable(sample):
            parts = [np.asarray(p, dtype=float) for p in sample(t)]
        else:
            vectorised = _vectorised(trajectory, np.asarray(t, dtype=float), k) if len(t) > 1 else None
            if vectorised is not None:
                parts = vectorised
            else:
                rows = [trajectory(float(ti)) for ti in t]
                parts = [np.asarray([row[j] for row in rows], dtype=float) for j in range(3)]
        parts = [p.reshape(len(t), -1) for p in parts]
    except (TypeError, ValueError, IndexError) as exc:
        raise InputError(f"trajectory(t) must return (x_d, xd_dot, xdd_d) of the task's size {k}: {exc}") from exc
    if any(p.shape[1] != k for p in parts):
        raise InputError(f"trajectory(t) must return (x_d, xd_dot, xdd_d) of the task's size {k}, got "
                         f"{[p.shape[1] for p in parts]} components")
    table = np.hstack(parts)
    bad = ~np.isfinite(table).all(axis=1)
    if bad.any():
        raise InputError(f"trajectory(t) is not finite at t = {t[np.argmax(bad)]:g} s")
    return table


def trajectory_from_spec(spec: object, base: Path | None = None) -> Trajectory:
    """A trajectory from a robot file's ``trajectory:`` entry or the CLI's ``--trajectory``.

    Accepted: a CSV path (``samples.csv``: a ``t`` column and the task's components), or a
    mapping ``{csv: path}``, or ``{waypoints: [[...], ...], durations: [...], start: t0}``.
    Relative paths are taken from ``base``.
    """
    from ..errors import InputError

    if isinstance(spec, (str, Path)):
        spec = {"csv": str(spec)}
    if not isinstance(spec, dict):
        raise InputError(f"trajectory must be a CSV path or a mapping (csv: or waypoints: + durations:), got {spec!r}")
    if "csv" in spec:
        path = Path(str(spec["csv"]))
        return SampledTrajectory.from_csv(path if path.is_absolute() or base is None else base / path)
    if "waypoints" in spec:
        if "durations" not in spec:
            raise InputError("trajectory: waypoints need durations (one per segment) [s]")
        return Waypoints(spec["waypoints"], spec["durations"], spec.get("start", 0.0))
    raise InputError(f"trajectory needs 'csv: PATH' or 'waypoints:' with 'durations:', got keys {list(spec)}")
