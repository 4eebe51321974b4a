"""The studies' statistics (projctl.apps.studies.statistics): the bootstrap interval's
coverage on a distribution whose median is known, the paired ratio against its definition,
the precision warning, and a summary's intervals and ratios on a table built by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from projctl.apps.studies.statistics import (  # noqa: E402
    MIN_DRAWS,
    median_interval,
    paired_ratio,
    precision_warning,
)


def test_the_90_percent_interval_covers_the_true_median_about_90_percent_of_the_time():
    # exponential(1): the median is ln 2. 300 seeded samples of 40 values each.
    rng = np.random.default_rng(5)
    covered = 0
    for k in range(300):
        iv = median_interval(rng.exponential(1.0, 40), level=0.9, resamples=1000, seed=k)
        assert iv.low <= iv.median <= iv.high and iv.n == 40
        covered += iv.low <= math.log(2.0) <= iv.high
    assert 0.84 <= covered / 300 <= 0.96  # a percentile bootstrap of the median: near its nominal level


def test_the_interval_narrows_as_the_draws_grow():
    rng = np.random.default_rng(1)
    widths = [(lambda iv: iv.high - iv.low)(median_interval(rng.normal(0.0, 1.0, n))) for n in (20, 80, 320)]
    assert widths[0] > widths[1] > widths[2]
    # the width of a median's interval shrinks as 1/sqrt(n): four times the draws, half the width
    assert 0.35 < widths[2] / widths[1] < 0.7


def test_the_paired_ratio_is_the_median_of_the_ratios_per_draw():
    a = np.array([1.0, 2.0, 4.0, np.nan, 3.0])
    b = np.array([2.0, 2.0, 2.0, 2.0, 0.0])  # a zero or missing side leaves its pair out
    r = paired_ratio(a, b)
    assert r.n == 3 and r.wins == 1  # ratios 0.5, 1, 2: smaller only in the first
    assert r.ratio.median == 1.0 and r.ratio.low >= 0.5 and r.ratio.high <= 2.0


def test_the_precision_warning():
    rng = np.random.default_rng(2)
    few = median_interval(rng.normal(1.0, 0.1, MIN_DRAWS - 1))
    assert "too few" in precision_warning(few, "x")
    assert precision_warning(median_interval(np.full(5, 2.0)), "x") is None  # nothing varies
    assert precision_warning(median_interval(rng.normal(1.0, 0.05, 200)), "x") is None
    wide = median_interval(rng.normal(0.1, 1.0, 60))
    assert "wider than the median" in precision_warning(wide, "x")


def test_a_summary_gives_intervals_and_paired_ratios_by_draw():
    import pyarrow as pa

    from projctl.apps.studies import parse
    from projctl.apps.studies.report import summarize

    spec = parse({"name": "s", "mechanism": "aghili-slider", "draws": 30, "seed": 1,
                  "controllers": [{"name": "ref"}, {"name": "new", "law": "paper"}],
                  "scenarios": [{"name": "a", "vary": {"viscous": {"uniform": [0.0, 0.01]}}}]})
    rng = np.random.default_rng(3)
    base = rng.lognormal(0.0, 0.5, 30)
    factor = rng.uniform(0.4, 0.8, 30)  # the new controller's error: 0.4-0.8 of the reference's, draw by draw
    rows = []
    for d in range(30):
        rows.append({"trial": 2 * d, "scenario": "a", "grid": 0, "draw": d, "controller": "ref", "status": "ok",
                     "tracking_error_max_m": base[d]})
        rows.append({"trial": 2 * d + 1, "scenario": "a", "grid": 0, "draw": d, "controller": "new",
                     "status": "ok" if d != 7 else "diverged", "tracking_error_max_m": base[d] * factor[d]})
    summary = summarize(spec, pa.Table.from_pylist(rows))
    ratio = summary["ratios"]["a"]["new"]
    keep = np.arange(30) != 7  # the diverged draw has no pair
    assert ratio["reference"] == "ref" and ratio["n"] == 29 and ratio["wins"] == 29
    assert ratio["ratio"]["median"] == pytest.approx(float(np.median(factor[keep])), rel=1e-12)
    assert 0.4 <= ratio["ratio"]["low"] <= ratio["ratio"]["median"] <= ratio["ratio"]["high"] <= 0.8
    iv = summary["scenarios"]["a"]["ref"]["error_interval_m"]
    assert iv["median"] == pytest.approx(float(np.median(base)), rel=1e-12) and iv["n"] == 30
    assert summary["scenarios"]["a"]["new"]["error_interval_m"]["n"] == 29


def test_rank_regression_with_one_factor_is_spearmans_rho():
    from scipy.stats import spearmanr

    from projctl.apps.studies.statistics import rank_regression

    rng = np.random.default_rng(4)
    x = rng.uniform(0, 1, 50)
    y = np.exp(2 * x) + rng.normal(0, 0.5, 50)
    s = rank_regression({"x": x}, y)
    assert s.coefficients["x"].median == pytest.approx(spearmanr(x, y).statistic, rel=1e-12)


def test_rank_regression_ranks_the_factors_and_bounds_the_idle_one():
    from projctl.apps.studies.statistics import rank_regression

    rng = np.random.default_rng(6)
    n = 120
    x1, x2, x3 = rng.uniform(0, 1, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    y = np.exp(3 * x1) + 1.5 * x2 + rng.normal(0, 0.3, n)  # monotone in x1 and x2; x3 idle
    s = rank_regression({"idle": x3, "weak": x2, "strong": x1}, y)
    assert list(s.coefficients) == ["strong", "weak", "idle"]
    assert s.coefficients["strong"].low > 0 and s.coefficients["weak"].low > 0
    assert s.coefficients["idle"].low < 0 < s.coefficients["idle"].high
    assert 0.7 < s.r2 <= 1.0
    assert rank_regression({"x": x1[:6], "y": x2[:6]}, y[:6]) is None  # too few trials for two factors
    assert rank_regression({"constant": np.ones(n)}, y) is None


def test_a_sweep_is_summarized_point_by_point():
    import pyarrow as pa

    from projctl.apps.studies import parse
    from projctl.apps.studies.report import summarize

    spec = parse({"name": "s", "mechanism": "aghili-slider", "draws": 5, "controllers": [{"name": "c"}],
                  "sweep": {"kp": [100, 200, 400]}})
    rng = np.random.default_rng(8)
    rows, truth = [], {}
    for gi, kp in enumerate([100, 200, 400]):
        errors = rng.lognormal(-6.0 + gi, 0.3, 5)  # a different level at each point
        truth[kp] = float(np.median(errors))
        rows += [{"trial": 5 * gi + d, "scenario": "nominal", "grid": gi, "draw": d, "controller": "c", "status": "ok",
                  "kp": kp, "tracking_error_max_m": e} for d, e in enumerate(errors)]
    summary = summarize(spec, pa.Table.from_pylist(rows))
    points = summary["grid"]["nominal"]
    assert [p["point"] for p in points] == [{"kp": 100}, {"kp": 200}, {"kp": 400}]
    for p in points:
        assert p["c"]["error_interval_m"]["median"] == pytest.approx(truth[p["point"]["kp"]], rel=1e-12)
    pooled = summary["scenarios"]["nominal"]["c"]["error_median_m"]
    assert pooled == pytest.approx(float(np.median([r["tracking_error_max_m"] for r in rows])), rel=1e-12)
