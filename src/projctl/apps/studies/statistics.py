r"""The statistics a study answers with: medians with bootstrap intervals, and paired ratios.

* :func:`median_interval`: the median of n values and its percentile-bootstrap interval at
  ``level`` (90 % by default): the median of each of ``resamples`` resamples of the n values
  drawn with replacement, and the (1 - level)/2 and (1 + level)/2 quantiles of those medians.
  Seeded: the same values give the same interval.
* :func:`paired_ratio`: two controllers met the same plant draws, so their comparison is the
  ratio per draw r_j = e_j(controller) / e_j(reference), summarized by its median with an
  interval, and by "wins in k of n" (r_j < 1: the controller's error is the smaller).
* :func:`rank_regression`: the sensitivity of the error to every drawn factor at once (each
  body's mass factor, each offset, each drawn parameter), as standardized rank regression
  coefficients with bootstrap intervals, and the R^2 they explain.
* :func:`precision_warning`: a sentence when the draws are too few for the interval to mean
  much (fewer than :data:`MIN_DRAWS`, or an interval wider than the median itself); none where
  the values do not vary (a scenario that draws nothing).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

LEVEL = 0.9
"""The default confidence level of an interval."""
RESAMPLES = 2000
MIN_DRAWS = 20
"""Below this many values, an interval of the median is wide whatever their spread."""


@dataclass(frozen=True)
class Interval:
    """A median and its bootstrap interval [low, high] at ``level``, from ``n`` values."""

    median: float
    low: float
    high: float
    level: float
    n: int

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PairedRatio:
    """The paired ratio controller / reference: its median and interval, the pairs ``n``, and
    the pairs where the controller's error is the smaller (``wins``)."""

    ratio: Interval
    wins: int
    n: int

    def as_dict(self) -> dict:
        return {"ratio": self.ratio.as_dict(), "wins": self.wins, "n": self.n}


def median_interval(values, level: float = LEVEL, resamples: int = RESAMPLES, seed: int = 0) -> Interval:
    """The median of the finite ``values`` and its percentile-bootstrap interval at ``level``
    (NaN for no value)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return Interval(float("nan"), float("nan"), float("nan"), level, 0)
    rng = np.random.default_rng(seed)
    medians = np.median(rng.choice(v, size=(resamples, v.size), replace=True), axis=1)
    a = (1.0 - level) / 2.0
    return Interval(float(np.median(v)), float(np.quantile(medians, a)), float(np.quantile(medians, 1.0 - a)), level,
                    int(v.size))


def paired_ratio(values, reference, level: float = LEVEL, resamples: int = RESAMPLES, seed: int = 0) -> PairedRatio:
    """The ratio ``values[j] / reference[j]`` per pair j (pairs with a non-finite or zero side
    left out), its median with an interval, and the wins (ratio < 1)."""
    a = np.asarray(values, dtype=float)
    b = np.asarray(reference, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b) & (b > 0)
    r = a[ok] / b[ok]
    return PairedRatio(median_interval(r, level, resamples, seed), int(np.sum(r < 1.0)), int(r.size))


def precision_warning(interval: Interval, what: str) -> str | None:
    """A sentence when ``interval`` rests on too few values to be tight, else None."""
    if interval.n == 0 or interval.low == interval.high:  # (no value, or no spread: nothing drawn varies)
        return None
    if interval.n < MIN_DRAWS:
        return (f"{what}: {interval.n} values are too few for a tight {interval.level:.0%} interval of the median; "
                f"draw {MIN_DRAWS} or more")
    if np.isfinite(interval.median) and interval.high - interval.low > abs(interval.median):
        return (f"{what}: the {interval.level:.0%} interval [{interval.low:.3g}, {interval.high:.3g}] is wider than "
                f"the median {interval.median:.3g}; draw more")
    return None


@dataclass(frozen=True)
class Sensitivity:
    """Standardized rank regression coefficients of an outcome on its factors: ``coefficients``
    maps each factor, largest effect first, to an Interval whose ``median`` is the coefficient
    on all trials and whose ``low``, ``high`` bound its bootstrap interval; ``r2`` is the share
    of the ranks' variance the factors explain together, ``n`` the trials."""

    coefficients: dict[str, Interval]
    r2: float
    n: int

    def as_dict(self) -> dict:
        return {"r2": self.r2, "n": self.n, "factors": {k: v.as_dict() for k, v in self.coefficients.items()}}


def _ranks(a: np.ndarray) -> np.ndarray:
    from scipy.stats import rankdata

    return np.column_stack([rankdata(col) for col in a.T]) if a.ndim == 2 else rankdata(a)


def _srrc(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """The standardized regression coefficients of rank(y) on rank(X), and R^2."""
    R, r = _ranks(X), _ranks(y)
    Rs = (R - R.mean(axis=0)) / np.where(R.std(axis=0) > 0, R.std(axis=0), 1.0)
    rs = (r - r.mean()) / (r.std() if r.std() > 0 else 1.0)
    beta, *_ = np.linalg.lstsq(Rs, rs, rcond=None)
    residual = rs - Rs @ beta
    return beta, float(1.0 - residual @ residual / max(rs @ rs, 1e-300))


def rank_regression(factors: dict[str, np.ndarray], outcome, level: float = LEVEL, resamples: int = 500,
                    seed: int = 0) -> Sensitivity | None:
    """A global sensitivity of ``outcome`` to every factor at once: the standardized rank
    regression coefficients (SRRC; monotone effects, each factor's with the others held in the
    regression), with bootstrap intervals over the trials. None where there are too few trials
    for the factors (n <= p + 5) or no factor varies."""
    y = np.asarray(outcome, dtype=float)
    names = [k for k, v in factors.items() if np.ptp(np.asarray(v, dtype=float)[np.isfinite(y)]) > 0]
    ok = np.isfinite(y)
    if not names:
        return None
    X = np.column_stack([np.asarray(factors[k], dtype=float) for k in names])
    ok &= np.all(np.isfinite(X), axis=1)
    X, y = X[ok], y[ok]
    n, p = X.shape
    if n <= p + 5:
        return None
    beta, r2 = _srrc(X, y)
    rng = np.random.default_rng(seed)
    boots = np.empty((resamples, p))
    for b in range(resamples):
        idx = rng.integers(0, n, n)
        boots[b] = _srrc(X[idx], y[idx])[0]
    a = (1.0 - level) / 2.0
    coefficients = {name: Interval(float(beta[j]), float(np.quantile(boots[:, j], a)),
                                   float(np.quantile(boots[:, j], 1.0 - a)), level, n)
                    for j, name in enumerate(names)}
    order = sorted(coefficients, key=lambda k: -abs(coefficients[k].median))
    return Sensitivity({k: coefficients[k] for k in order}, r2, n)
