"""The command line, run in-process."""

from __future__ import annotations

import json

import pytest

from projctl.apps.cli import main



def test_mechanisms_lists_builtins(capsys):
    assert main(["mechanisms"]) == 0
    out = capsys.readouterr().out
    for name in ("aghili-slider", "five-bar", "three-leg", "delta"):
        assert name in out


def test_check_passes(capsys):
    assert main(["check", "aghili-slider", "--samples", "3"]) == 0
    assert "Assumption 1 holds" in capsys.readouterr().out


def test_check_fails_on_an_underactuated_robot(capsys, models_dir):
    assert main(["check", str(models_dir / "robot_delta"), "--samples", "2"]) == 1
    assert "underactuated" in capsys.readouterr().out


def test_simulate_writes_log_and_metrics(tmp_path, capsys):
    out = tmp_path / "sim"
    rc = main(["simulate", "five-bar", "--duration", "0.2", "--allocation", "bounded", "--torque-limit", "2",
               "--out", str(out), "--quiet"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["mechanism"] == "five-bar" and max(m["torque_peak_Nm"]) <= 2.0
    assert (out / "log.npz").exists() and (out / "log.csv").exists()


def test_bad_name_is_a_clear_error(capsys):
    assert main(["simulate", "hexapod", "--quiet"]) == 2
    assert "unknown mechanism" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["simulate", "five-bar", "--law", "magic"])


def test_check_along_a_simulation_log(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "aghili-slider", "--duration", "0.3", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["check", "aghili-slider", "--log", str(out / "log.npz"), "--every", "100"]) == 0
    table = capsys.readouterr().out
    assert "Assumption 1 holds at all 4 configurations" in table
