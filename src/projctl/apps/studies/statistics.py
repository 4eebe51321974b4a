r"""The statistics a study answers with: medians with bootstrap intervals, and paired ratios.

* :func:`median_interval`: the median of n values and its percentile-bootstrap interval at
  ``level`` (90 % by default): the median of each of ``resamples`` resamples of the n values
  drawn with replacement, and the (1 - level)/2 and (1 + level)/2 quantiles of those medians.
  Seeded: the same values give the same interval.
* :func:`paired_ratio`: two controllers met the same plant draws, so their comparison is the
  ratio per draw r_j = e_j(controller) / e_j(reference), summarized by its median with an
  interval, and by "wins in k of n" (r_j < 1: the controller's error is the smaller).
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
