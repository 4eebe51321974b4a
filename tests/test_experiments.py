"""The reproduction runs end to end (shortened) and writes every file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from projctl.apps.experiments import RUNS, reproduce

FIGURES = ["fig4_tracking.png", "tracking_error.png", "fig5_joints.png", "fig6_torques_projected.png",
           "fig7_torques_unprojected.png", "fig8_torque_norms.png", "bounded_allocation.png", "estimator.png",
           "setpoint.png"]
KEYS = {
    "paper": ["tracking_error_rms_m", "tracking_error_max_m", "constraint_violation_max", "torque_peak_Nm",
              "torque_norm_rms_Nm", "unprojected_torque_norm_rms_Nm"],
    "consistent": ["tracking_error_rms_m", "tracking_error_max_m", "constraint_violation_max", "torque_peak_Nm",
                   "torque_norm_rms_Nm", "unprojected_torque_norm_rms_Nm"],
    "bounded": ["tracking_error_rms_m", "tracking_error_max_m", "torque_peak_Nm", "torque_limit_Nm",
                "limit_violation_max_Nm"],
    "estimator": ["tracking_error_max_m", "passive_estimate_error_final_rad", "passive_estimate_settle_s"],
    "setpoint": ["final_error_m", "torque_peak_Nm", "constraint_violation_max"],
}


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    metrics = reproduce(out, duration=1.0, progress=False)
    return out, metrics


def test_every_file_is_written(reproduction):
    out, _ = reproduction
    for name in FIGURES:
        img = Image.open(out / name)
        assert img.size[0] > 300 and img.size[1] > 200
        arr = np.asarray(img.convert("L"))
        assert arr.std() > 5  # not a blank image
    gif = Image.open(out / "animation.gif")
    assert gif.n_frames > 10
    for run in RUNS:
        assert (out / f"{run}.npz").stat().st_size > 0


def test_metrics_json(reproduction):
    out, metrics = reproduction
    data = json.loads((out / "metrics.json").read_text())
    assert data["mechanism"] == "aghili-slider" and data["wall_time_s"] > 0
    assert set(data["runs"]) == set(RUNS)
    for run, keys in KEYS.items():
        for key in keys:
            assert key in data["runs"][run], (run, key)
    assert len(data["runs"]["bounded"]["torque_peak_Nm"]) == 3


def test_claims_hold_on_the_short_run(reproduction):
    _, m = reproduction
    runs = m["runs"]
    assert runs["bounded"]["limit_violation_max_Nm"] == 0.0
    assert max(runs["bounded"]["torque_peak_Nm"]) <= 3.2
    assert runs["bounded"]["tracking_error_max_m"] < 1e-3
    assert runs["consistent"]["tracking_error_max_m"] < 0.1 * runs["paper"]["tracking_error_max_m"]
    assert runs["consistent"]["unprojected_torque_norm_rms_Nm"] > runs["consistent"]["torque_norm_rms_Nm"]
    assert runs["estimator"]["passive_estimate_settle_s"] < 0.25
    assert runs["estimator"]["passive_estimate_error_final_rad"] < 1e-4
