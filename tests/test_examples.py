"""The examples run, and compute what they say (checked on the values they leave behind)."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name: str, monkeypatch, *args: str) -> dict:
    path = EXAMPLES / f"{name}.py"
    monkeypatch.setattr(sys, "argv", [str(path), *args])
    return runpy.run_path(str(path), run_name="__main__")


def test_every_example_is_tested():
    tested = {"projection_core", "paper_experiment", "custom_mechanism", "real_models", "mujoco_plant",
              "identification"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_projection_core(monkeypatch):
    g = _run("projection_core", monkeypatch)
    proj = g["proj"]
    # The third row is a combination of the first two: rank 2, d = N - 2 = 2.
    assert (proj.rank, proj.d, proj.redundancy) == (2, 2, 1)
    np.testing.assert_allclose(proj.P @ proj.P, proj.P, atol=1e-12)
    for (method, limit), alloc in g["allocations"].items():
        if limit is not None:
            assert np.all(np.abs(alloc.tau_a) <= limit + 1e-12)
        if alloc.status in ("ok", "limited"):  # exact: P1 tau_a = P tau_par
            np.testing.assert_allclose(proj.P1 @ alloc.tau_a, g["tau_par"], atol=1e-9)


def test_paper_experiment(monkeypatch):
    g = _run("paper_experiment", monkeypatch)
    consistent, paper = g["results"]["consistent"], g["results"]["paper"]
    assert consistent["tracking_error_max_m"] < 1e-3 < paper["tracking_error_max_m"]
    assert max(consistent["effort_peak"]) <= 3.2 + 1e-9


def test_custom_mechanism(monkeypatch):
    g = _run("custom_mechanism", monkeypatch)
    assert all(d.assumption1 for d in g["diagnoses"])
    assert g["res"].tracking_error[-1] < 1e-3  # [rad], the move ends at 0.5 s, the run at 0.8 s


def test_mujoco_plant(monkeypatch):
    pytest.importorskip("mujoco")
    g = _run("mujoco_plant", monkeypatch)
    assert np.abs(g["runs"]["mujoco"].x - g["runs"]["internal"].x).max() < 1e-3


def test_real_models_reports_every_robot_and_goes_on(monkeypatch, models_dir):
    g = _run("real_models", monkeypatch, str(models_dir))
    folders = {p.name for p in models_dir.iterdir() if (p / "robot.yaml").exists()}
    assert set(g["loaded"]) | set(g["refused"]) == folders
    assert not set(g["loaded"]) & set(g["refused"])
    for name, reason in g["refused"].items():
        assert reason, name


def test_real_models_goes_on_past_a_broken_robot(monkeypatch, tmp_path):
    """A folder with one broken and one good robot: the broken one is reported, the good one loads."""
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "robot.yaml").write_text("name_mot: [j1]\n")  # no robot.urdf beside it
    good = tmp_path / "good"
    good.mkdir()
    (good / "robot.urdf").write_text(
        '<robot name="r"><link name="base"/><link name="l1"><inertial><mass value="1"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>')
    (good / "robot.yaml").write_text("name_mot: [j1]\nclosed_loop: []\ntype: []\n")
    g = _run("real_models", monkeypatch, str(tmp_path))
    assert list(g["refused"]) == ["broken"] and "not found" in g["refused"]["broken"]
    assert list(g["loaded"]) == ["good"] and g["loaded"]["good"] == "assembled and controllable"


def test_identification(monkeypatch, tmp_path):
    g = _run("identification", monkeypatch, str(tmp_path))
    err = g["errors_mm"]
    # the drawn plant's nominal model misses by several times the oracle; the identified one not
    assert err["identified"] <= 1.5 * err["true"] and err["nominal"] >= 3.0 * err["true"]
    for f in ("log.csv", "poses.npz", "excitation.csv", "report.md", "torques.png", "robot/robot.urdf"):
        assert (tmp_path / f).is_file()
