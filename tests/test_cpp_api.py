"""The C++ entry point: the example program (examples/cpp/track.cpp, installed with the
package) compiled against the installed library and CMake config, run on a logged path, gives
the Python controller's torques and statuses."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import pytest

import projctl
from projctl import TrackingController, mechanisms
from projctl.apps.experiments.paper import desired_path
from projctl.control.description import description_text
from projctl.core.status import CODE
from projctl.errors import InputError
from projctl.simulation.storage import write_text_atomic

EXAMPLE = Path(projctl.cmake_dir()).parents[2] / "examples" / "cpp"  # installed with the package


def _tool(name: str) -> str | None:
    """A build tool on PATH or beside this Python (the test extras install cmake and ninja)."""
    return shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))


@pytest.fixture(scope="module")
def track(tmp_path_factory) -> Path:
    cmake = _tool("cmake")
    if cmake is None:
        pytest.skip("no cmake on this machine (pip install '.[test]' brings one)")
    build = tmp_path_factory.mktemp("track-build")
    generator = ["-G", "Ninja", f"-DCMAKE_MAKE_PROGRAM={_tool('ninja')}"] if _tool("ninja") else []
    configure = subprocess.run([cmake, "-S", str(EXAMPLE), "-B", str(build), *generator, "-DCMAKE_BUILD_TYPE=Release",
                                f"-DCMAKE_PREFIX_PATH={projctl.cmake_dir()}"], capture_output=True, text=True)
    assert configure.returncode == 0, configure.stdout[-3000:] + configure.stderr[-3000:]
    done = subprocess.run([cmake, "--build", str(build)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return build / "track"


def _logged_path(mech, ctrl, duration):
    q0, qd0 = mech.initial_state()
    res = projctl.simulate(mech, ctrl, duration, 1000.0, q0, qd0)
    return res.t, res.q[:, mech.active], res.qdot[:, mech.active]


def _compare(track: Path, tmp_path: Path, mech, make_controller, duration: float) -> None:
    t, qa, va = _logged_path(mech, make_controller(), duration)
    if mech.encoder_offset is not None:  # what the encoders read
        qa = qa + mech.encoder_offset
    ctrl = make_controller()
    description = write_text_atomic(tmp_path / "controller.txt", description_text(ctrl, duration=duration))
    readings = tmp_path / "readings.csv"
    np.savetxt(readings, np.column_stack([t, qa, va]), delimiter=",", fmt="%.17g")
    ctrl.reset(qa[0], mech.initial_state()[0][mech.passive])
    # (.copy(): each update's result is a view on the controller's buffers, overwritten by the next)
    expected = [ctrl.update(float(ti), a, v).copy() for ti, a, v in zip(t, qa, va)]
    done = subprocess.run([str(track), str(description), str(readings)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    rows = np.loadtxt(done.stdout.splitlines(), delimiter=",", ndmin=2)
    assert rows.shape == (t.size, 2 + mech.n)
    np.testing.assert_array_equal(rows[:, 0], t)
    assert [CODE[o.status] for o in expected] == rows[:, 1].astype(int).tolist()
    tau = np.array([o.tau_a for o in expected])
    # The same compiled code on the same readings: equal to rounding (1e-9 N m relative to the
    # torque's scale leaves room for a different compiler's contraction of products).
    np.testing.assert_allclose(rows[:, 2:], tau, rtol=0, atol=1e-9 * max(1.0, float(np.abs(tau).max())))


def test_the_cpp_example_tracks_the_paper_path_as_python_does(track, tmp_path):
    mech = mechanisms.load("aghili-slider")
    _compare(track, tmp_path, mech, lambda: TrackingController(mech, desired_path(), 480, 45), 0.3)


def test_the_cpp_example_follows_a_sampled_python_trajectory(track, tmp_path):
    mech = mechanisms.load("five-bar")
    x0 = mech.task_value(mech.initial_state()[0], mech.task_name(None))

    def circle(t):  # a user's trajectory without a compiled form: exported as samples
        w = 2.0
        c, s = np.cos(w * t), np.sin(w * t)
        return (x0 + 0.01 * np.array([c - 1.0, s]), 0.01 * w * np.array([-s, c]), -0.01 * w * w * np.array([c, s]))

    _compare(track, tmp_path, mech, lambda: TrackingController(mech, circle, 400, 40), 0.2)


def test_the_cpp_example_removes_the_offsets_and_compensates_the_friction_as_python_does(track, tmp_path):
    from projctl.model.drives import MotorFriction

    mech = mechanisms.load("aghili-slider")
    mech.friction = MotorFriction.checked([0.05, 0.04, 0.03], [0.1, 0.08, 0.02], mech.n)
    mech.encoder_offset = np.array([0.01, -0.005, 0.002])
    _compare(track, tmp_path, mech, lambda: TrackingController(mech, desired_path(), 480, 45), 0.3)
    # the description carries them
    text = description_text(TrackingController(mech, desired_path(), 480, 45))
    assert "encoder_offset 3 0.01 -0.005 0.002" in text and "coulomb 3 0.1 0.08 0.02" in text


def test_the_example_refuses_a_bad_description_in_one_line(track, tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("projctl-description 1\nsizes 1 2\n")
    done = subprocess.run([str(track), str(bad)], capture_output=True, text=True, timeout=30)
    assert done.returncode == 1 and done.stderr.startswith("track: ") and "sizes" in done.stderr


def test_the_example_names_a_bad_reading(track, tmp_path):
    mech = mechanisms.load("aghili-slider")
    description = write_text_atomic(tmp_path / "c.txt", description_text(TrackingController(mech, desired_path())))
    readings = tmp_path / "readings.csv"
    readings.write_text("0,1,2,3,0,0,0\n0.001,1,2,x,0,0,0\n")
    done = subprocess.run([str(track), str(description), str(readings)], capture_output=True, text=True, timeout=30)
    assert done.returncode == 1 and f"{readings}:2: 'x' is not a number" in done.stderr


def test_the_cpp_example_keeps_four_rrr_within_its_limits_as_python_does(track, tmp_path):
    """The bounded allocation in C++ (four motors, three degrees of freedom) with limits below
    the minimum-norm peak: the same torques and statuses as Python, every one within the limit."""
    mech = mechanisms.load("four-rrr")
    q0, _ = mech.initial_state()
    x0 = mech.task_value(q0)
    traj = projctl.Sinusoid(x0, 0.02, 3.0, 0.0)
    free = projctl.simulate(mech, TrackingController(mech, traj, 400, 40, torque_limit=1e3), 0.3, 1000.0)
    lim = 0.6 * np.abs(free.tau_a).max()
    make = lambda: TrackingController(mech, traj, 400, 40, allocation="bounded", torque_limit=lim)  # noqa: E731
    _compare(track, tmp_path, mech, make, 0.3)
    res = projctl.simulate(mech, make(), 0.3, 1000.0)
    assert np.abs(res.tau_a).max() <= lim
    assert np.isin(res.status, ["limited", "clipped"]).any()
    assert "allocation bounded" in description_text(make())


def test_the_cpp_example_keeps_the_biped_standing_as_python_does(track, tmp_path):
    """A legged robot in double support on its sway: the description carries its contacts, so
    the C++ loop plans the same torques and statuses, and the wrenches they give (the contact
    set rebuilt from the description's records) lie in the feet's cones as Python's do."""
    from projctl.apps.motions import sway
    from projctl.model.legged import contact_set

    mech = mechanisms.load("biped")
    _compare(track, tmp_path, mech, lambda: TrackingController(mech, sway(mech), 480, 45), 0.3)
    text = description_text(TrackingController(mech, sway(mech), 480, 45))
    records = [line.split() for line in text.splitlines() if line.startswith(("contacts ", "contact "))]
    assert records[0] == ["contacts", str(len(mech.contacts))] and len(records) == 1 + len(mech.contacts)
    for fields, c in zip(records[1:], contact_set(mech).contacts):
        assert (int(fields[1]), int(fields[2]), float(fields[3]), int(fields[6])) == (c.row, c.size, c.mu, int(c.flat))
        assert fields[-1] == c.name


def test_the_cpp_example_stands_the_two_leg_robot_on_its_flat_feet(track, tmp_path):
    """The same on a robot file's floating base with 6d contacts (soles, centre of pressure,
    torsion): the C++ controller reads the contacts' records and plans Python's torques."""
    from projctl.apps.motions import sway
    from projctl.model.files import load_robot
    from projctl.testing.robots import two_leg_robot

    mech = load_robot(two_leg_robot(tmp_path / "robot"))
    assert mech.floating and {c.kind for c in mech.contacts} == {"6d"}
    _compare(track, tmp_path, mech, lambda: TrackingController(mech, sway(mech), 480, 45), 0.2)


def test_a_description_with_a_bad_contact_is_refused_by_name(track, tmp_path):
    from projctl.apps.motions import sway

    mech = mechanisms.load("biped")
    text = description_text(TrackingController(mech, sway(mech), 480, 45))
    lines = text.split("\n")
    k = next(i for i, line in enumerate(lines) if line.startswith("contact "))
    fields = lines[k].split()
    fields[3] = "-0.5"  # a negative friction coefficient
    lines[k] = " ".join(fields)
    bad = write_text_atomic(tmp_path / "bad.txt", "\n".join(lines))
    readings = tmp_path / "r.csv"
    readings.write_text("0," + ",".join(["0"] * (2 * mech.n)) + "\n")
    done = subprocess.run([str(track), str(bad), str(readings)], capture_output=True, text=True, timeout=30)
    assert done.returncode == 1 and "record 'contacts'" in done.stderr and "mu" in done.stderr


def test_a_standing_description_carries_its_floating_base_as_the_hub(tmp_path):
    """The description gives the law its hub, the floating base's coordinates (the null space's
    route through them, as Python's law takes it), so that a C++ loop factors a standing
    robot leg by leg as Python does; a hub entry that is no passive coordinate is refused by
    the record's name, and by the binding's LawParams alike."""
    from projctl import _core
    from projctl.apps.motions import sway
    from projctl.model.legged import base_coordinates

    mech = mechanisms.load("biped")
    text = description_text(TrackingController(mech, sway(mech), 480, 45))
    hub = next(line.split() for line in text.splitlines() if line.startswith("hub "))
    assert [int(float(v)) for v in hub[2:]] == base_coordinates(mech) and int(hub[1]) == 3
    assert set(base_coordinates(mech)) <= set(mech.passive.tolist())
    good = write_text_atomic(tmp_path / "good.txt", text)
    assert _core.testing.description_info(str(good))[3] == len(mech.passive)
    bad = write_text_atomic(tmp_path / "bad.txt", text.replace(" ".join(hub), f"hub 1 {float(mech.active[0])!r}", 1))
    with pytest.raises(RuntimeError, match="record 'hub'.*passive coordinate"):
        _core.testing.description_info(str(bad))
    # (the binding takes the same rule as the loader)
    law = TrackingController(mech, sway(mech), 480, 45).law_params
    with pytest.raises(ValueError, match="hub: every entry must be a passive coordinate"):
        _core.LawParams(law.name, law.Kp, law.Kd, law.damping, law.rtol, law.active, law.passive, [law.active[0]])


def test_export_refuses_what_cpp_cannot_run():
    mech = mechanisms.load("aghili-slider")
    from projctl.core.allocation import Preload
    from projctl.control.preload import PreloadSchedule

    sched = PreloadSchedule.checked(np.array([0.0, 1.0]), np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 1.0]]), 0.1, 3,
                                    np.full(3, 5.0))
    with pytest.raises(InputError, match="schedule"):
        description_text(TrackingController(mech, desired_path(), allocation="preload", torque_limit=5.0,
                                            preload=sched))
    assert isinstance(sched.preloads[0], Preload)
    with pytest.raises(InputError, match="TrackingController"):
        description_text("not a controller")  # type: ignore[arg-type]


def test_export_writes_the_readings_the_example_runs(track, tmp_path):
    """`projctl export NAME FILE --readings CSV` writes the example's input: the example runs it
    and its torques are Python's update on the same readings (the rows read back from the CSV)."""
    from projctl.apps.cli import main

    description, readings = tmp_path / "controller.txt", tmp_path / "readings.csv"
    assert main(["export", "five-bar", str(description), "--readings", str(readings), "--readings-duration",
                 "0.2", "--quiet"]) == 0
    rows = np.loadtxt(readings, delimiter=",", comments="#", ndmin=2)
    mech = mechanisms.load("five-bar")
    assert rows.shape == (201, 1 + 2 * mech.n) and readings.read_text().startswith("# the encoders")
    done = subprocess.run([str(track), str(description), str(readings)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    out = np.loadtxt(done.stdout.splitlines(), delimiter=",", ndmin=2)
    from projctl.apps.motions import default_motion

    ctrl = TrackingController(mech, default_motion(mech)[0], 480.0, 45.0)
    ctrl.reset(rows[0, 1:1 + mech.n], mech.initial_state()[0][mech.passive])
    tau = np.array([ctrl.update(float(r[0]), r[1:1 + mech.n], r[1 + mech.n:]).tau_a.copy() for r in rows])
    np.testing.assert_allclose(out[:, 2:], tau, rtol=0, atol=1e-9 * max(1.0, float(np.abs(tau).max())))


def test_export_builds_simulate_s_controller_from_the_options_and_the_robot_file(track, tmp_path):
    """`projctl export` takes simulate's controller: the robot file's `controller:` gains and
    singular margin, the allocation and limit options; and a legged robot's contacts, whose
    C++ loop gives Python's torques on the exported readings."""
    from projctl.apps.cli import main
    from projctl.apps.motions import sway
    from projctl.model.files import load_robot
    from projctl.testing.robots import two_leg_robot, two_leg_yaml

    folder = two_leg_robot(tmp_path / "robot")
    (folder / "robot.yaml").write_text(two_leg_yaml(extra="controller: {kp: 200, kd: 30, singular_margin: 0.002}\n"))
    description, readings = tmp_path / "legs.txt", tmp_path / "legs.csv"
    assert main(["export", str(folder), str(description), "--readings", str(readings), "--readings-duration", "0.1",
                 "--allocation", "bounded", "--torque-limit", "40", "--quiet"]) == 0
    text = description.read_text()
    mech = load_robot(folder)
    k = TrackingController(mech, sway(mech)).k
    assert f"Kp {k} {k} 200.0" in text and "singular_margin 0.002" in text
    assert "allocation bounded" in text and f"limit {mech.n} " + " ".join(["40.0"] * mech.n) in text
    assert f"contacts {len(mech.contacts)}" in text
    rows = np.loadtxt(readings, delimiter=",", comments="#", ndmin=2)
    done = subprocess.run([str(track), str(description), str(readings)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    out = np.loadtxt(done.stdout.splitlines(), delimiter=",", ndmin=2)
    ctrl = TrackingController(mech, sway(mech), 200.0, 30.0, allocation="bounded", torque_limit=40.0)
    ctrl.singular_margin = 0.002
    ctrl.reset(rows[0, 1:1 + mech.n], mech.initial_state()[0][mech.passive])
    tau = np.array([ctrl.update(float(r[0]), r[1:1 + mech.n], r[1 + mech.n:]).tau_a.copy() for r in rows])
    np.testing.assert_allclose(out[:, 2:], tau, rtol=0, atol=1e-9 * max(1.0, float(np.abs(tau).max())))
    assert np.abs(out[:, 2:]).max() <= 40.0
