"""The command line, run in-process."""

from __future__ import annotations

import json

import numpy as np
import pytest

import projctl
from projctl.apps.cli import main



def test_mechanisms_lists_builtins(capsys):
    assert main(["mechanisms"]) == 0
    out = capsys.readouterr().out
    for name in ("aghili-slider", "five-bar", "three-leg", "delta"):
        assert name in out


def test_check_passes(capsys):
    assert main(["check", "aghili-slider", "--samples", "3"]) == 0
    out = capsys.readouterr().out
    assert "Assumption 1 holds" in out and "verdict: assembled and controllable" in out


def test_check_fails_on_an_underactuated_robot(capsys, models_dir, tmp_path):
    # The robot as published, its rods' idle spins kept ('idle: keep'): underactuated.
    keep = tmp_path / "robot_delta"
    keep.mkdir()
    (keep / "robot.urdf").write_text((models_dir / "robot_delta" / "robot.urdf").read_text())
    (keep / "robot.yaml").write_text((models_dir / "robot_delta" / "robot.yaml").read_text() + "\nidle: keep\n")
    assert main(["check", str(keep), "--samples", "2"]) == 1
    out = capsys.readouterr().out
    assert "underactuated" in out and "verdict: underactuated (d = 5 > n = 2" in out
    # By default one joint per spin is locked, and Assumption 1 holds.
    assert main(["check", str(models_dir / "robot_delta"), "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "idle motions: 3, handled by locking" in out and "Assumption 1 holds" in out


def test_simulate_writes_log_and_metrics(tmp_path, capsys):
    out = tmp_path / "sim"
    rc = main(["simulate", "five-bar", "--duration", "0.2", "--allocation", "bounded", "--torque-limit", "2",
               "--out", str(out), "--quiet"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["mechanism"] == "five-bar" and max(m["effort_peak"]) <= 2.0
    assert (out / "log.npz").exists() and (out / "log.csv").exists()
    from PIL import Image

    for name in ("tracking", "torques", "margins"):  # the figures a user looks at first
        with Image.open(out / f"{name}.png") as img:
            assert img.size[0] > 300 and len(np.unique(np.asarray(img.convert("L")))) > 10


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


@pytest.mark.parametrize("argv, code, message", [
    (["simulate", "five-bar", "--duration", "inf", "--quiet"], 2, "duration must be a finite number"),
    (["simulate", "five-bar", "--kp", "0", "--quiet"], 2, "Kp must be positive definite"),
    (["check", "aghili-slider", "--log", "/no/such/log.npz"], 2, "no such file"),
    (["check", "no-such-robot"], 2, "unknown mechanism"),
])
def test_errors_are_one_line_with_the_exit_code(capsys, argv, code, message):
    assert main(argv) == code
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_out_naming_a_file_and_a_log_without_q(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["simulate", "five-bar", "--out", str(afile), "--quiet"]) == 2
    assert "is a file" in capsys.readouterr().err
    import numpy as np

    np.savez(tmp_path / "log.npz", t=np.zeros(3))
    assert main(["check", "aghili-slider", "--log", str(tmp_path / "log.npz")]) == 2
    assert "has no 'q' array" in capsys.readouterr().err


def test_debug_shows_the_traceback(capsys):
    assert main(["--debug", "simulate", "five-bar", "--duration", "inf", "--quiet"]) == 2
    assert "Traceback" in capsys.readouterr().err
    assert main(["simulate", "five-bar", "--duration", "inf", "--quiet", "--debug"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_check_refuses_a_robot_whose_home_is_not_assembled(tmp_path, capsys):
    urdf = ('<robot name="r"><link name="base"/><link name="l1"><inertial><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
            '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
            '<link name="l2"><inertial><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
            '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>'
            '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
            '<link name="tip"/><joint name="ft" type="fixed"><parent link="l2"/><child link="tip"/>'
            '<origin xyz="0.3 0 0"/></joint></robot>')
    (tmp_path / "robot.urdf").write_text(urdf)
    (tmp_path / "robot.yaml").write_text("name_mot: [j1]\nclosures:\n  - {frame: tip, translation: [1], "
                                         "target: {xyz: [0, 5, 0]}}\n")
    assert main(["check", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    # The verdict, the loop that stays open and by how much, and why (no weld to loosen: lengths).
    assert out.startswith("verdict: cannot be assembled") and "closure 0 ||phi|| = 4.4" in out
    assert "the geometry does not close" in out


def test_export_writes_a_description_the_core_reads(tmp_path, capsys):
    from projctl import _core

    out = tmp_path / "controller.txt"
    assert main(["export", "five-bar", str(out), "--kp", "300", "--kd", "30"]) == 0
    assert "description written" in capsys.readouterr().out
    assert out.read_text().startswith("projctl-description 6\n")
    assert _core.testing.description_info(str(out)) == (4, 4, 2, 2, 1000.0)  # read back by the C++ loader
    # A version-5 file (before the hub's record), a version-4 one (before the contacts') and a
    # version-3 one (the law by its code, before the core's registry of names) still load.
    assert "\nhub 0\n" in out.read_text() and "\ncontacts 0\n" in out.read_text()
    v5 = tmp_path / "v5.txt"
    v5.write_text(out.read_text().replace("projctl-description 6\n", "projctl-description 5\n", 1)
                  .replace("\nhub 0\n", "\n", 1))
    assert _core.testing.description_info(str(v5)) == (4, 4, 2, 2, 1000.0)
    text = v5.read_text().replace("projctl-description 5\n", "projctl-description 4\n", 1)
    v4 = tmp_path / "v4.txt"
    v4.write_text(text.replace("\ncontacts 0\n", "\n", 1))
    assert _core.testing.description_info(str(v4)) == (4, 4, 2, 2, 1000.0)
    old = tmp_path / "v3.txt"
    old.write_text(v4.read_text().replace("projctl-description 4\n", "projctl-description 3\n", 1)
                   .replace("\nlaw consistent ", "\nlaw 1 ", 1))
    assert _core.testing.description_info(str(old)) == (4, 4, 2, 2, 1000.0)
    bad = tmp_path / "bad.txt"
    bad.write_text(out.read_text().replace("\nlaw consistent ", "\nlaw nope ", 1))
    with pytest.raises(ValueError, match="law must be one of"):
        _core.testing.description_info(str(bad))


@pytest.mark.parametrize("name", ["aghili-slider", "stewart"])
def test_export_urdf_writes_robot_files_that_load_as_the_same_mechanism(tmp_path, capsys, name):
    """The robot files of a built-in load back as the same mechanism: the same dynamics and
    closures at a consistent state (M, h and phi compared to rounding)."""
    import projctl
    from projctl.model.files import load_robot

    assert main(["export", name, str(tmp_path / name), "--urdf"]) == 0
    assert "robot files written" in capsys.readouterr().out
    mech = projctl.mechanisms.load(name)
    back = load_robot(tmp_path / name)
    assert back.coordinate_names == mech.coordinate_names and back.active_names == mech.active_names
    q0, _ = mech.initial_state()
    qd = np.linspace(-0.3, 0.4, mech.N)
    a, b = mech.evaluate(q0, qd), back.evaluate(q0, qd)
    np.testing.assert_allclose(b.M, a.M, atol=1e-12)
    np.testing.assert_allclose(b.h, a.h, atol=1e-10)
    np.testing.assert_allclose(b.phi, a.phi, atol=1e-12)


def test_export_urdf_onto_a_file_is_refused_in_one_line(tmp_path, capsys):
    """The robot files go into a folder: a file at that path is refused by name, exit 2."""
    taken = tmp_path / "taken"
    taken.write_text("not a folder\n")
    assert main(["export", "biped", str(taken), "--urdf"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and f"{taken} is a file; give a folder" in err
    assert taken.read_text() == "not a folder\n"


def test_export_refuses_bad_options_in_one_line(tmp_path, capsys):
    assert main(["export", "no-such-robot", str(tmp_path / "c.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("projctl: error:") and len(err.strip().splitlines()) == 1
    # A mechanism with declared torque limits travels with them (the C++ controller keeps them).
    assert main(["export", "four-rrr", str(tmp_path / "c.txt")]) == 0
    assert "limit 4 5.0 5.0 5.0 5.0" in (tmp_path / "c.txt").read_text()


def test_cmake_dir_points_at_the_installed_config(capsys):
    from pathlib import Path

    assert main(["cmake-dir"]) == 0
    folder = Path(capsys.readouterr().out.strip())
    assert (folder / "projctlConfig.cmake").is_file()
    assert (folder.parents[2] / "include" / "projctl" / "controller.hpp").is_file()


def test_backlash_study_writes_its_table_and_figures(tmp_path, capsys):
    out = tmp_path / "bl"
    assert main(["backlash", "three-leg", "--band", "0.05", "--trajectory", "examples/three_leg_swing.yaml",
                 "--duration", "1.0", "--out", str(out)]) == 0
    data = json.loads((out / "backlash.json").read_text())
    runs = data["runs"]
    # The preload keeps every motor out of the band where the plan says it can.
    if data["plan"]["backlash_free"]:
        assert runs["preload"]["zero_crossings"] == [0, 0, 0]
        assert max(runs["preload"]["time_in_band_s"]) == 0.0
    assert sum(runs["preload"]["zero_crossings"]) <= sum(runs["min-norm"]["zero_crossings"])
    for name in ("backlash_torques.png", "backlash_tracking.png"):
        assert (out / name).stat().st_size > 10_000
    assert "crossings" in capsys.readouterr().out


def test_backlash_refuses_a_mechanism_without_redundancy(capsys):
    assert main(["backlash", "five-bar"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no actuation redundancy" in err


def test_simulate_with_weights(tmp_path, capsys):
    out = tmp_path / "w"
    assert main(["simulate", "three-leg", "--duration", "0.1", "--allocation", "weighted", "--weights", "1,4,1",
                 "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "metrics.json").read_text())["allocation"] == "weighted"
    with pytest.raises(SystemExit) as exc:  # argparse's own usage error
        main(["simulate", "three-leg", "--allocation", "weighted", "--weights", "1,x"])
    assert exc.value.code == 2
    capsys.readouterr()
    assert main(["simulate", "three-leg", "--allocation", "weighted", "--weights", "1,2", "--quiet",
                 "--out", str(out)]) == 2
    assert "weights" in capsys.readouterr().err


def test_check_samples_the_reachable_workspace_and_draws_it(tmp_path, capsys):
    plot = tmp_path / "margins.png"
    assert main(["check", "five-bar", "--samples", "60", "--plot", str(plot), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "60 motor positions drawn: controllable" in out and "out of reach" in out
    assert "smallest Assumption 1 margin" in out and "verdict: assembled and controllable" in out
    from PIL import Image

    with Image.open(plot) as img:
        assert img.size[0] > 300 and len(np.unique(np.asarray(img.convert("L")))) > 10


def test_version_is_one_number_everywhere(capsys):
    """`projctl --version`, `projctl.__version__`, the installed CMake config's version and
    pyproject.toml's: one number."""
    import re
    import tomllib
    from pathlib import Path

    import projctl

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    printed = capsys.readouterr().out.strip()
    root = Path(__file__).resolve().parents[1]
    declared = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    assert printed == f"projctl {declared}" and projctl.__version__ == declared
    config = (Path(projctl.cmake_dir()) / "projctlConfigVersion.cmake").read_text()
    assert re.search(r'set\(PACKAGE_VERSION "([^"]+)"\)', config).group(1) == declared


def test_every_subcommand_takes_quiet():
    from projctl.apps.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, __import__("argparse")._SubParsersAction)).choices
    for name, sub in commands.items():
        options = {s for a in sub._actions for s in a.option_strings}
        assert "--quiet" in options, name


def test_every_option_says_what_it_does_and_its_default():
    import argparse

    from projctl.apps.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    missing = []
    for name, sub in commands.items():
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
                continue
            if not action.help:
                missing.append(f"{name} {action.option_strings or action.dest}: no help")
            elif action.default not in (None, False, argparse.SUPPRESS) and "default" not in action.help:
                missing.append(f"{name} {action.option_strings}: default {action.default!r} not shown")
    assert not missing, missing


def test_a_robot_files_controller_gains_are_simulates_defaults(tmp_path, capsys):
    import json

    import yaml

    folder = tmp_path / "robot"
    assert main(["export", "five-bar", str(folder), "--urdf"]) == 0
    spec = yaml.safe_load((folder / "robot.yaml").read_text())
    spec["controller"] = {"kp": 900.0, "kd": 60.0, "estimator_rate": 150.0}  # what projctl tune writes
    (folder / "robot.yaml").write_text(yaml.safe_dump(spec))
    mech = projctl.load_robot(folder)
    assert mech.controller_gains == {"kp": 900.0, "kd": 60.0, "estimator_rate": 150.0}
    out = tmp_path / "run"
    assert main(["simulate", str(folder), "--duration", "0.1", "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["kp"], metrics["kd"]) == (900.0, 60.0)
    assert main(["simulate", str(folder), "--duration", "0.1", "--out", str(out), "--kp", "300", "--quiet"]) == 0
    assert json.loads((out / "metrics.json").read_text())["kp"] == 300.0  # an explicit option wins
    spec["controller"] = {"kp": -1}
    (folder / "robot.yaml").write_text(yaml.safe_dump(spec))
    with pytest.raises(projctl.ModelError, match=r"controller.kp must be > 0"):
        projctl.load_robot(folder)


def test_simulate_reports_positions_angles_and_efforts_in_their_units(tmp_path, capsys):
    """A joint-space task is in rad (printed in mrad, never mm); a pose task's positions and
    angles are reported apart; prismatic motors' efforts are in N (metrics.json says which)."""
    import json

    from projctl.testing.robots import two_leg_robot, two_leg_yaml

    folder = two_leg_robot(tmp_path / "legs")
    (folder / "robot.yaml").write_text(two_leg_yaml(floating=False, contacts=False))  # fixed base: x = q_a [rad]
    assert main(["simulate", str(folder), "--duration", "0.2", "--quiet", "--out", str(tmp_path / "a")]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert "mrad" in line and " mm" not in line
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert set(metrics["task_units"]) == {"rad"} and "tracking_error_max_rad" in metrics
    assert not [k for k in metrics if k.startswith("tracking_error") and k.endswith("_m")]  # no rad row called m
    assert set(metrics["motor_units"]) == {"N m"}
    assert main(["simulate", "biped", "--duration", "0.2", "--quiet", "--out", str(tmp_path / "b")]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert "(positions)" in line and "(angles)" in line
    metrics = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert {"tracking_error_rms_m", "tracking_error_rms_rad"} <= set(metrics)
    assert main(["simulate", "stewart", "--duration", "0.1", "--quiet", "--out", str(tmp_path / "c")]) == 0
    metrics = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert set(metrics["motor_units"]) == {"N"} and "] N," in capsys.readouterr().out


def test_simulate_preload_plans_the_signs_or_takes_them(tmp_path, capsys):
    """--allocation preload: 'auto' plans the patterns on a minimum-norm pass and says whether
    the path is backlash-free; given signs are taken; a missing floor or a wrong count of
    signs is one line."""
    import json

    argv = ["simulate", "four-rrr", "--allocation", "preload", "--torque-limit", "5", "--duration", "0.5",
            "--quiet"]
    assert main([*argv, "--preload-floor", "0.1", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "preload planned on a minimum-norm pass" in out and "backlash-free" in out
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert metrics["allocation"] == "preload" and sum(metrics["statuses"].values()) == 501
    assert main([*argv, "--preload-floor", "0.1", "--preload-signs", "1,1,1,1", "--out", str(tmp_path / "b")]) == 0
    for extra, message in ((["--out", str(tmp_path / "c")], "needs --preload-floor"),
                           (["--preload-floor", "0.1", "--preload-signs", "1,1", "--out", str(tmp_path / "d")],
                            "one sign per motor (4)")):
        capsys.readouterr()
        assert main([*argv, *extra]) != 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0]


def test_backlash_says_in_words_when_a_path_is_not_backlash_free(tmp_path, capsys):
    """A floor close to a tight limit cannot be kept everywhere on four-rrr's path: the verdict
    says NOT backlash-free, with the preloaded run's unmet steps counted from its log."""
    out = tmp_path / "bl"
    assert main(["backlash", "four-rrr", "--band", "0.9", "--torque-limit", "1.0", "--duration", "1.0", "--out",
                 str(out)]) == 0
    text = capsys.readouterr().out
    data = json.loads((out / "backlash.json").read_text())
    verdict = next(line for line in text.splitlines() if line.startswith("verdict:"))
    if data["plan"]["backlash_free"]:
        pytest.fail(f"the case must not be backlash-free: {verdict}")
    assert "NOT backlash-free" in verdict and "status preload-unmet" in verdict
