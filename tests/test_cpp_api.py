"""The C++ entry point: the example program (examples/cpp/track.cpp, installed with the
package) compiled against the installed library and CMake config, run on a logged path, gives
the Python controller's torques and statuses."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from projctl.control.trajectory import Constant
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
    biped = mechanisms.load("biped")
    with pytest.raises(InputError, match="stands on contacts"):
        description_text(TrackingController(biped, Constant(biped.task_value(biped.home)), Kp=100.0, Kd=20.0))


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
