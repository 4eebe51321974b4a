"""Gain tuning (projctl.apps.studies.tuning): the Pareto front against its definition, the
choice within a torque limit, and a small search on an in-process cluster that writes its
outputs and resumes where it stopped."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

pytest.importorskip("optuna")
pytest.importorskip("distributed")

from projctl import InputError  # noqa: E402
from projctl.apps.studies.tuning import (  # noqa: E402
    Point,
    TuneSettings,
    choose,
    mechanism_spec,
    objectives,
    pareto,
    tune,
)


def _points(rng, n=40):
    return [Point(i, 1.0, 1.0, 1.0, float(rng.lognormal()), float(rng.lognormal()),
                  "complete" if i % 7 else "failed") for i in range(n)]


def test_the_front_is_every_point_no_other_dominates():
    rng = np.random.default_rng(0)
    points = _points(rng)
    front = pareto(points)
    done = [p for p in points if p.state == "complete"]

    def dominates(a, b):
        return a.error <= b.error and a.torque <= b.torque and (a.error < b.error or a.torque < b.torque)

    assert front and all(p.state == "complete" for p in front)
    for p in front:  # no point dominates a front point
        assert not any(dominates(q, p) for q in done)
    for p in done:  # every other point is dominated by one of the front
        if p not in front:
            assert any(dominates(q, p) for q in front)


def test_the_choice_is_the_smallest_error_within_the_limit():
    front = [Point(0, 1, 1, 1, 0.001, 9.0, "complete"), Point(1, 1, 1, 1, 0.002, 4.0, "complete"),
             Point(2, 1, 1, 1, 0.004, 2.0, "complete")]
    assert choose(front, None).number == 0
    assert choose(front, 5.0).number == 1
    assert choose(front, 1.0).number == 0  # nothing within: the smallest error, said by its torque


def test_a_point_with_a_diverged_plant_is_never_on_a_front():
    rows = [{"status": "ok", "tracking_error_max_m": 1e-3, "effort_peak_max": 2.0},
            {"status": "diverged", "tracking_error_max_m": 0.5, "effort_peak_max": 1e5}]
    assert objectives(rows)[2] == "failed"
    ok = objectives([rows[0], {**rows[0], "tracking_error_max_m": 3e-3, "effort_peak_max": 5.0}])
    assert ok == (pytest.approx(2e-3), 5.0, "complete")


def test_settings_are_checked():
    with pytest.raises(InputError, match="trials must be a positive integer"):
        TuneSettings(trials=0)
    with pytest.raises(InputError, match="kp bounds must be 0 < low < high"):
        TuneSettings(kp=(10.0, 5.0))


def test_a_small_search_writes_its_answer_and_resumes(tmp_path):
    from distributed import Client, LocalCluster

    spec = mechanism_spec("five-bar", duration=0.3)
    out = tmp_path / "tune"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        first = tune(spec, out, TuneSettings(trials=3, plants=2, seed=1), client=client, progress=False)
        assert len(first.points) == 3
        more = tune(spec, out, TuneSettings(trials=5, plants=2, seed=1), client=client, progress=False)
    # the same search, continued: the first three points are kept, two more are added
    assert [p.number for p in more.points] == [0, 1, 2, 3, 4]
    assert more.points[:3] == first.points
    gains = yaml.safe_load((out / "gains.yaml").read_text())["controller"]
    assert (gains["kp"], gains["kd"]) == (pytest.approx(more.chosen.kp, rel=1e-5), pytest.approx(more.chosen.kd,
                                                                                                  rel=1e-5))
    assert more.chosen.number in more.front
    record = json.loads((out / "tune.json").read_text())
    assert record["reference"]["kp"] == 480.0 and record["points"] == 5
    assert (out / "pareto.png").stat().st_size > 5_000 and (out / "trials.csv").is_file()
