"""The second reliability contract (docs/reliability.md): deterministic assembly, logs checked
against the manifold, robot physics checked at load, options validated where they enter."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import projctl
from projctl.apps.cli import main

# Each child loads robot files and prints the bytes of each home, after one of three ways of
# disturbing the process: another import order (scipy first), another heap layout (arrays
# allocated first, so every later array lands at another alignment), one BLAS thread.
_CHILD = """
import sys, warnings
warnings.simplefilter("ignore")
mode = sys.argv[1]
if mode == "scipy":
    import scipy.optimize, scipy.linalg
import numpy as np
junk = [np.empty(k) for k in range(1, 400, 7)] if mode == "heap" else []
from projctl.model.files import load_robot
for path in sys.argv[2:]:
    print(load_robot(path).home.tobytes().hex())
"""


def _homes(mode: str, paths: list[str], env: dict | None = None) -> list[str]:
    import os

    done = subprocess.run([sys.executable, "-c", _CHILD, mode, *paths], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.split()


def _without_home(tmp_path: Path, name: str) -> str:
    """A built-in exported as a robot file (URDF + YAML) without its home: the loader must
    assemble it from the neutral pose."""
    folder = tmp_path / name
    assert main(["export", name, str(folder), "--urdf"]) == 0
    spec = yaml.safe_load((folder / "robot.yaml").read_text())
    spec.pop("home")
    (folder / "robot.yaml").write_text(yaml.safe_dump(spec))
    return str(folder)


def test_assembly_is_the_same_bit_for_bit_whatever_the_process(tmp_path, request):
    paths = [_without_home(tmp_path, name) for name in ("delta", "five-bar")]
    models = Path(__file__).resolve().parents[1].parent / "shared" / "models"
    # disney_robot's neutral pose is singular (margin 1e-15): its home is the search's answer,
    # which moved by 1.8 rad with the import order before the search was made deterministic.
    paths += [str(models / n) for n in ("disney_robot", "cassie_like") if (models / n).is_dir()]
    plain = _homes("plain", paths)
    assert len(plain) == len(paths)
    assert _homes("scipy", paths) == plain
    assert _homes("heap", paths) == plain
    assert _homes("plain", paths, {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}) == plain
    for path, home in zip(paths, plain):  # and each is an assembly
        mech = projctl.load_robot(path)
        q = np.frombuffer(bytes.fromhex(home))
        assert np.linalg.norm(mech.phi(q)) < 1e-9, path


def test_check_refuses_a_log_off_the_manifold(tmp_path, capsys):
    mech = projctl.mechanisms.load("five-bar")
    q0 = mech.initial_state().q
    log = tmp_path / "log.npz"
    q = np.tile(q0, (5, 1))
    np.savez(log, q=q)
    assert main(["check", "five-bar", "--log", str(log), "--every", "1"]) == 0
    assert "Assumption 1 holds" in capsys.readouterr().out
    q[:, mech.passive] += 0.3  # another mechanism's configurations: loops open by ~0.1
    np.savez(log, q=q)
    assert main(["check", "five-bar", "--log", str(log), "--every", "1"]) == 1
    out = capsys.readouterr().out
    assert "verdict: the log is off the constraint manifold at 5 of 5 rows" in out
    assert "Assumption 1 holds" not in out
    phi = float(np.linalg.norm(mech.phi(q[0])))
    assert f"largest |phi| {phi:.3g}" in out


@pytest.fixture(scope="module")
def five_bar_files(tmp_path_factory) -> Path:
    """The five-bar exported as a robot file (URDF + YAML), to be edited by each test."""
    folder = tmp_path_factory.mktemp("five-bar")
    assert main(["export", "five-bar", str(folder), "--urdf"]) == 0
    return folder


def _edited(five_bar_files: Path, tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    """A copy of the five-bar's robot files with the first ``count`` occurrences of ``old``
    in its URDF replaced by ``new``."""
    folder = tmp_path / "robot"
    folder.mkdir()
    text = (five_bar_files / "robot.urdf").read_text()
    assert old in text
    (folder / "robot.urdf").write_text(text.replace(old, new, count))
    (folder / "robot.yaml").write_text((five_bar_files / "robot.yaml").read_text())
    return folder


@pytest.mark.parametrize("old, new, match", [
    ('<mass value="0.34999999999999998" />', '<mass value="-0.35" />', r"link '\w+' has mass -0.35 kg"),
    ('<mass value="0.34999999999999998" />', '<mass value="nan" />', r"mass nan kg: a mass must be finite"),
    # eigenvalues of [[1e-3, 2e-3], [2e-3, 1e-3]]: -1e-3 and 3e-3
    ('ixx="0.0010000000000000002" ixy="0"', 'ixx="0.0010000000000000002" ixy="0.002"',
     "not positive semi-definite"),
    # 1e-3 + 1e-3 < 5e-3: no rigid body
    ('izz="0.0010000000000000002"', 'izz="0.005"', "triangle inequality"),
    ('<mass value="0.34999999999999998" />', '<mass value="0" />', "no mass but a rotational inertia"),
    ('<limit effort="0" velocity="0" />', '<limit effort="0" velocity="0" /><mimic joint="m1" multiplier="1" />',
     r"mimic joints \['m1'\] are not supported"),
])
def test_robot_physics_is_checked_at_load(five_bar_files, tmp_path, old, new, match):
    folder = _edited(five_bar_files, tmp_path, old, new)
    with pytest.raises(projctl.ModelError, match=match) as info:
        projctl.load_robot(folder)
    assert "robot.urdf" in str(info.value)  # the file is named
    assert main(["check", str(folder)]) == 2  # one line, no traceback


def test_a_principal_moment_of_a_real_body_passes(five_bar_files, tmp_path):
    # a thin rod's moments (0, I, I) sit on the triangle inequality's edge: accepted
    folder = _edited(five_bar_files, tmp_path, 'ixx="0.0010000000000000002" ixy="0" ixz="0"',
                     'ixx="0" ixy="0" ixz="0"')
    assert projctl.load_robot(folder).N == 4


def test_a_home_outside_the_joint_limits_is_warned_about(five_bar_files, tmp_path):
    home = yaml.safe_load((five_bar_files / "robot.yaml").read_text())["home"]["m1"]  # 2.16 rad
    folder = _edited(five_bar_files, tmp_path, '<limit effort="0" velocity="0" />',
                     '<limit effort="0" velocity="0" lower="-1" upper="1" />')
    with pytest.warns(UserWarning, match=rf"outside the URDF's joint limits at 1 joint\(s\): m1 = {home:.4g} "
                                         r"outside \[-1, 1\]"):
        projctl.load_robot(folder)


def test_a_duplicate_yaml_key_is_refused_with_both_lines(five_bar_files, tmp_path):
    folder = tmp_path / "robot"
    folder.mkdir()
    (folder / "robot.urdf").write_text((five_bar_files / "robot.urdf").read_text())
    text = (five_bar_files / "robot.yaml").read_text()
    lines = text.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("name_mot:")) + 1
    (folder / "robot.yaml").write_text(text + "name_mot: [m2]\n")
    with pytest.raises(projctl.ModelError,
                       match=rf"robot.yaml:{len(lines) + 1}: .*'name_mot' is given twice, on lines {first} and "
                             rf"{len(lines) + 1}"):
        projctl.load_robot(folder)
    # nested mappings too
    (folder / "robot.yaml").write_text(text.replace("home:\n  m1:", "home:\n  m2: 0.5\n  m2:", 1))
    with pytest.raises(projctl.ModelError, match="'m2' is given twice"):
        projctl.load_robot(folder)


def test_a_duplicate_key_in_a_trajectory_or_study_file_is_refused(tmp_path, capsys):
    traj = tmp_path / "path.yaml"
    traj.write_text("waypoints: [[0.0, 0.0]]\ndurations: [1.0]\ndurations: [2.0]\n")
    assert main(["simulate", "five-bar", "--trajectory", str(traj), "--out", str(tmp_path / "out")]) == 2
    assert "'durations' is given twice, on lines 2 and 3" in capsys.readouterr().err
    study = tmp_path / "study.yaml"
    study.write_text("name: a\nname: b\n")
    with pytest.raises(projctl.InputError, match="'name' is given twice, on lines 1 and 2"):
        from projctl.apps.studies.spec import load

        load(study)


def test_a_binary_trajectory_file_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "samples.csv"
    path.write_bytes(bytes(range(256)) * 4)
    assert main(["simulate", "five-bar", "--trajectory", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "is not a text CSV" in err and "Traceback" not in err and err.count("\n") == 1


def test_a_controller_says_when_its_allocation_reads_a_setting_not(recwarn):
    import warnings

    mech = projctl.mechanisms.load("four-rrr")
    x = mech.task_value(mech.home)
    hold = lambda t: (x, 0 * x, 0 * x)  # noqa: E731
    with pytest.warns(UserWarning, match=r"weights is set but allocation='bounded' does not read it"):
        ctrl = projctl.TrackingController(mech, hold, allocation="bounded", torque_limit=5.0, weights=[1, 2, 3, 4])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ctrl.allocation = "weighted"  # now read: nothing to say
    with pytest.warns(UserWarning, match=r"internal_preload is set but allocation='min-max'"):
        projctl.TrackingController(mech, hold, allocation="min-max", torque_limit=5.0, internal_preload=[1, 2, 3, 4])
    with pytest.warns(UserWarning, match=r"preload is set but allocation='bounded' does not read it"):
        projctl.TrackingController(mech, hold, allocation="bounded", torque_limit=5.0, preload=([1, 1, 1, 1], 0.1))


def _simulate(out: Path, duration: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "projctl.apps.cli", "simulate", "five-bar", "--duration", str(duration),
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_run_into_a_folder_in_use_is_refused_in_one_line(tmp_path):
    from projctl.simulation.storage import lock_folder

    out = tmp_path / "run"
    with lock_folder(out):
        done = _simulate(out, 0.2)
        _, err = done.communicate(timeout=300)
        assert done.returncode == 2
        assert err.count("\n") == 1 and "Traceback" not in err
        assert f"is in use by another projctl run (pid {__import__('os').getpid()})" in err
    done = _simulate(out, 0.2)  # released: the next run goes in
    done.communicate(timeout=300)
    assert done.returncode == 0


def test_two_runs_at_once_into_one_folder_never_mix(tmp_path):
    out = tmp_path / "run"
    runs = [_simulate(out, duration) for duration in (0.3, 0.6)]
    codes = [run.wait(timeout=300) for run in runs]
    assert 0 in codes and set(codes) <= {0, 2}  # the one that came second waits for nothing: refused
    metrics = json.loads((out / "metrics.json").read_text())
    with np.load(out / "log.npz") as log:
        samples = log["t"].shape[0]
    assert metrics["samples"] == samples  # the log and the metrics of one run
    assert not list(out.glob(".projctl-tmp-*"))


def test_a_killed_run_leaves_no_lock_and_its_temporaries_are_cleaned(tmp_path):
    import os
    import signal
    import time

    out = tmp_path / "run"
    run = _simulate(out, 60.0)
    lock = out / ".projctl.lock"
    deadline = time.monotonic() + 120
    while not (lock.is_file() and lock.read_text().strip() == str(run.pid)):
        assert time.monotonic() < deadline and run.poll() is None, "the run never took its folder"
        time.sleep(0.05)
    os.kill(run.pid, signal.SIGKILL)
    run.wait(timeout=60)
    (out / ".projctl-tmp-log-x1y2.npz").write_bytes(b"half a log")  # what a write killed midway leaves
    done = _simulate(out, 0.2)
    done.communicate(timeout=300)
    assert done.returncode == 0  # the system dropped the killed run's lock
    assert not list(out.glob(".projctl-tmp-*"))
    assert (out / "log.npz").is_file()


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_result_files_get_the_umask_mode(tmp_path, umask, mode):
    import os

    from projctl.simulation.storage import write_text_atomic

    old = os.umask(umask)
    try:
        path = write_text_atomic(tmp_path / "metrics.json", "{}")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == mode


def test_assemble_says_when_it_lands_in_another_assembly_mode():
    from projctl.model.assembly import assembly_mode

    mech = projctl.mechanisms.load("five-bar")
    # a closed guess, and motors whose continuation from it crosses det A_p = 0 (found by a
    # seeded search; the sign of det A_p, the single 2 x 2 block here, flips)
    guess = mech.project(np.array([1.272, -0.5937, 2.1845, -1.3543])).q
    q_a = np.array([2.3816, 1.2765])
    with pytest.warns(projctl.errors.AssemblyModeWarning, match=r"landed in another assembly mode than its guess's: the sign of det A_p "
                                         r"changed on the leg block\(s\) \[0\]"):
        state = mech.assemble(q_a, guess=guess)
    assert assembly_mode(mech, state.q) == tuple(-s for s in assembly_mode(mech, guess))
    assert np.linalg.norm(mech.phi(state.q)) < 1e-9
    import warnings

    with warnings.catch_warnings():  # a short move in the same mode says nothing
        warnings.simplefilter("error")
        near = mech.assemble(guess[mech.active] + 0.01, guess=guess)
    assert assembly_mode(mech, near.q) == assembly_mode(mech, guess)


# ---------------------------------------------------------------- studies validate before they run
STUDY = {"name": "s", "mechanism": "aghili-slider", "motion": "paper", "duration": 0.05, "seed": 3, "draws": 2,
         "controllers": [{"name": "c", "law": "consistent"}]}


@pytest.mark.parametrize("change, match", [
    ({"fixed": {"viscous": -0.1}}, r"fixed.viscous = -0.1 lies outside its domain \[0, inf\)"),
    ({"fixed": {"delay": -1}}, r"fixed.delay = -1 lies outside its domain an integer in \[0, 1000\]"),
    ({"fixed": {"kp": -480}}, r"fixed.kp = -480 lies outside its domain \(0, inf\)"),
    ({"fixed": {"encoder_bits": 12.5}}, r"fixed.encoder_bits must be an integer, got 12.5"),
    ({"fixed": {"mass_error": 1.5}}, r"fixed.mass_error = 1.5 lies outside its domain \[0, 1\)"),
    ({"duration": float("inf")}, r"duration must be a finite positive number \[s\], got inf"),
    ({"duration": 1e-5}, r"shorter than one control period"),
    ({"mechanism": "no-such-robot"}, r"mechanism: 'no-such-robot' is neither a built-in \(aghili-slider"),
    ({"scenarios": [{"name": "a", "vary": {"viscous": {"uniform": [0.05, 0.0]}}}]}, r"bounds \[0.05, 0.0\] are reversed"),
    ({"scenarios": [{"name": "a", "vary": {"viscous": {"normal": [0.01, -0.002]}}}]},
     r"standard deviation must be > 0, got -0.002"),
    ({"scenarios": [{"name": "a", "vary": {"viscous": {"uniform": [-0.1, 0.1]}}}]},
     r"the bound -0.1 lies outside viscous's domain"),
    ({"scenarios": [{"name": "a"}, {"name": "a", "vary": {"viscous": 0.01}}]}, r"two are named 'a'.*would merge"),
    ({"sweep": {"kp": [100, 200]}, "fixed": {"kp": 300}}, r"sweep.kp: 'kp' is also in fixed"),
    ({"scenarios": [{"name": "a", "vary": {"kp": 100}}], "sweep": {"kp": [100, 200]}}, r"'kp' is also swept"),
    # a normal whose draws leave the domain: refused with the count, never dropped
    ({"draws": 50, "scenarios": [{"name": "a", "vary": {"viscous": {"normal": [0.001, 0.01]}}}]},
     r"scenarios\[0\].vary.viscous: \d+ of 50 draws lie outside its domain \[0, inf\)"),
])
def test_a_study_is_checked_before_it_runs(change, match):
    from projctl.apps.studies import parse

    with pytest.raises(projctl.InputError, match=match):
        parse({**STUDY, **change})


def test_every_error_of_a_study_gets_its_line():
    from projctl.apps.studies import parse

    with pytest.raises(projctl.InputError) as info:
        parse({**STUDY, "duration": -1, "fixed": {"viscous": -1, "delay": 0.5}, "mechanism": "nowhere"})
    lines = str(info.value).splitlines()
    assert lines[0].endswith("4 errors:") and len(lines) == 5


@pytest.fixture(scope="module")
def dask_client():
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        yield client


def test_a_changed_spec_is_refused_in_a_folder_of_another(tmp_path, dask_client):
    from projctl.apps.studies import parse, read_table, run_study

    out = tmp_path / "study"
    run_study(parse(STUDY), out, client=dask_client, progress=False, report=False)
    changed = parse({**STUDY, "fixed": {"viscous": 0.02}})
    with pytest.raises(projctl.InputError, match=r"holds \d+ part\(s\) of trials of another spec .* --fresh"):
        run_study(changed, out, client=dask_client, progress=False, report=False)
    run_study(changed, out, client=dask_client, progress=False, report=False, fresh=True)
    rows = read_table(out).to_pylist()
    assert len(rows) == 2 and {r["viscous"] for r in rows} == {0.02}  # the new spec's rows only
    run_study(changed, out, client=dask_client, progress=False, report=False)  # the same spec resumes: nothing to do
    assert len(read_table(out).to_pylist()) == 2


def test_failed_trials_are_retried_on_request_and_an_all_failed_study_exits_nonzero(tmp_path, capsys):
    from projctl.apps.cli import main
    from tests.conftest import _write_slider_robot

    # geometry_error needs a built-in with link parameters: on a robot folder every trial fails
    robot = _write_slider_robot(tmp_path / "slider")
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**STUDY, "mechanism": str(robot), "fixed": {"geometry_error": 0.1}}))
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 1
    text = capsys.readouterr().out
    assert "2 trials: failed 2" in text and "verdict: every trial failed; the first:" in text
    from projctl.apps.studies import read_table

    # fixed in the robot: not possible here, so a retry fails again, but it runs again
    parts = sorted((out / "trials").glob("part-*.parquet"))
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--quiet", "--retry-failed"]) == 1
    capsys.readouterr()
    retried = sorted((out / "trials").glob("part-*.parquet"))
    assert len(retried) > len(parts) and set(parts) < set(retried)  # retried: new parts beside the old
    assert len(read_table(out).to_pylist()) == 2  # each trial's latest row only
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 1  # no retry: no new part
    assert sorted((out / "trials").glob("part-*.parquet")) == retried


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "five-bar"
    assert main(["simulate", "five-bar", "--duration", "0.2", "--out", str(out), "--quiet"]) == 0
    return out


def _folder_with_log(simulated: Path, tmp_path: Path, write_log) -> Path:
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(simulated, folder)
    write_log(folder / "log.npz")
    return folder


@pytest.mark.parametrize("case, match", [
    ("truncated", "is not a readable .npz log"),
    ("not-npz", "is not a readable .npz log"),
    ("nan", "q holds non-finite or non-numeric values"),
    ("other-mechanism", "is a log of the mechanism 'four-rrr', but its folder's metrics.json names 'five-bar'"),
    ("short-rows", "tau_a has shape"),
    ("missing", r"lacks the arrays \['phi'\]"),
])
def test_view_checks_the_log_it_draws(simulated, tmp_path, capsys, case, match):
    with np.load(simulated / "log.npz") as f:
        arrays = {k: f[k] for k in f.files}

    def write(path: Path) -> None:
        if case == "truncated":
            data = (simulated / "log.npz").read_bytes()
            path.write_bytes(data[: len(data) // 2])
        elif case == "not-npz":
            path.write_text("t,q\n0,1\n")
        else:
            a = dict(arrays)
            if case == "nan":
                a["q"] = a["q"].copy()
                a["q"][3, 1] = np.nan
            elif case == "other-mechanism":
                a["mechanism"] = np.array("four-rrr")
            elif case == "short-rows":
                a["tau_a"] = a["tau_a"][:-5]
            elif case == "missing":
                del a["phi"]
            np.savez(path, **a)

    folder = _folder_with_log(simulated, tmp_path, write)
    assert main(["view", str(folder)]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err) and err.count("\n") == 1 and "internal error" not in err
    assert main(["view", str(simulated)]) == 0  # the intact folder draws


def test_check_verdicts_are_one_short_line_with_details_below(tmp_path, capsys):
    # a robot whose loop cannot close: a two-link arm whose tip must reach 5 m away
    folder = tmp_path / "robot"
    assert main(["export", "five-bar", str(folder), "--urdf"]) == 0
    (folder / "robot.yaml").write_text("name_mot: [m1, m2]\nclosures:\n  - {frame: p1_tip, translation: [1], "
                                       "target: {xyz: [0, 5, 0]}}\n")
    assert main(["check", str(folder)]) == 1
    out = capsys.readouterr().out
    verdicts = [line for line in out.splitlines() if line.startswith("verdict:")]
    assert verdicts and all(len(line) <= 200 for line in verdicts)
    assert "cannot be assembled" in verdicts[0] and "open loops" in out  # the details follow, indented
    assert main(["check", "five-bar", "--samples", "30"]) == 0
    out = capsys.readouterr().out
    assert all(len(line) <= 200 for line in out.splitlines() if line.startswith(("verdict:", "Assumption 1")))


# ---------------------------------------------------------------- property-based (Hypothesis, derandomized)
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_PROPERTY = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
_numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.integers(-3, 3),
                     st.sampled_from([0.0, -0.0, 1e-300, -1e-3, 1e300]))
_junk = st.one_of(st.none(), st.booleans(), _numbers, st.text(max_size=4), st.lists(_numbers, max_size=5),
                  st.dictionaries(st.text(max_size=3), _numbers, max_size=2))


@_PROPERTY
@given(mass=_numbers, moments=st.lists(_numbers, min_size=6, max_size=6))
def test_any_urdf_inertia_loads_as_physics_or_is_refused(five_bar_files, tmp_path_factory, mass, moments):
    import pinocchio as pin

    folder = tmp_path_factory.mktemp("robot")
    text = (five_bar_files / "robot.urdf").read_text()
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    inertia = "<inertia " + " ".join(f'{k}="{v!r}"' for k, v in zip(keys, moments)) + " />"
    start = text.index("<mass", text.index("<inertial>", text.index("<inertial>") + 1))
    end = text.index("</inertial>", start)
    (folder / "robot.urdf").write_text(text[:start] + f'<mass value="{mass!r}" />{inertia}' + text[end:])
    (folder / "robot.yaml").write_text((five_bar_files / "robot.yaml").read_text())
    try:
        mech = projctl.load_robot(folder)
    except projctl.ModelError as exc:
        assert "robot.urdf" in str(exc)
        return
    except projctl.AssemblyError:
        return
    # loaded: every body is a rigid body, so M(home) is positive semi-definite
    data = mech.model.createData()
    M = pin.crba(mech.model, data, mech.home)
    M = np.triu(M) + np.triu(M, 1).T
    assert np.linalg.eigvalsh(M).min() >= -1e-9 * max(1.0, np.abs(M).max())


_study_values = st.one_of(_numbers, st.dictionaries(st.sampled_from(["uniform", "normal", "loguniform", "choice",
                                                                      "gauss"]),
                                                     st.lists(_numbers, max_size=3), min_size=1, max_size=2))
_parameters = st.sampled_from(["viscous", "kp", "delay", "encoder_bits", "mass_error", "rate", "colour"])


@_PROPERTY
@given(fixed=st.dictionaries(_parameters, _study_values, max_size=3),
       vary=st.dictionaries(_parameters, _study_values, max_size=3),
       top=st.dictionaries(st.sampled_from(["duration", "rate", "draws", "seed", "mechanism", "plant"]), _junk,
                           max_size=3))
def test_any_study_spec_parses_into_trials_within_their_domains_or_is_refused(fixed, vary, top):
    from projctl.apps.studies.spec import DOMAINS, _in_domain, parse

    data = {**STUDY, "fixed": fixed, "scenarios": [{"name": "a", "vary": vary}], **top}
    try:
        spec = parse(data)
    except projctl.InputError as exc:
        assert str(exc)
        return
    for trial in spec.trials():
        for name in DOMAINS:
            if name in trial:
                assert _in_domain(name, float(trial[name])), (name, trial[name])
        for name in ("encoder_bits", "delay"):
            assert float(trial[name]) == int(trial[name])


@_PROPERTY
@given(signs=_junk, floor=_junk, weights=_junk, internal=_junk)
def test_any_option_object_is_valid_when_made_or_refused(signs, floor, weights, internal):
    from projctl.core.allocation import AllocationOptions, Preload

    try:
        pre = Preload(signs, floor)
    except projctl.InputError:
        pre = None
    else:
        assert set(pre.signs.tolist()) <= {1.0, -1.0} and np.all(np.isfinite(pre.floor)) and np.all(pre.floor >= 0)
        assert pre.signs.shape == pre.floor.shape
    try:
        opts = AllocationOptions(weights=weights, preload=pre, internal=internal)
    except projctl.InputError:
        return
    assert opts.weights is None or (np.all(np.isfinite(opts.weights)) and np.all(opts.weights > 0))
    assert opts.internal is None or np.all(np.isfinite(opts.internal))


@_PROPERTY
@given(keys=st.lists(st.sampled_from(["a", "b", "home", "name_mot"]), min_size=1, max_size=5),
       nested=st.booleans())
def test_yaml_with_a_key_twice_is_refused_and_without_is_read(keys, nested):
    from projctl.core import yamlfile

    body = "".join(f"{'  ' if nested else ''}{k}: {i}\n" for i, k in enumerate(keys))
    text = ("outer:\n" + body) if nested else body
    if len(set(keys)) < len(keys):
        with pytest.raises(yamlfile.DuplicateKeyError, match="is given twice, on lines"):
            yamlfile.parse(text)
    else:
        data = yamlfile.parse(text)
        assert (data["outer"] if nested else data) == {k: i for i, k in enumerate(keys)}


def test_the_probes_last_finds_are_refused_in_one_line(five_bar_files, tmp_path, simulated, capsys):
    # reversed joint limits; a study named by a list; metrics.json that is not an object;
    # an empty log given to check --log; numbers where a log's statuses belong
    folder = _edited(five_bar_files, tmp_path, '<limit effort="0" velocity="0" />',
                     '<limit effort="0" velocity="0" lower="1" upper="-1" />')
    with pytest.raises(projctl.ModelError, match=r"joint 'm1' has the limits lower 1 > upper -1"):
        projctl.load_robot(folder)
    from projctl.apps.studies import parse

    with pytest.raises(projctl.InputError, match=r"name must be a text"):
        parse({**STUDY, "name": [1, 2]})
    import shutil

    run = tmp_path / "run"
    shutil.copytree(simulated, run)
    (run / "metrics.json").write_text("[1, 2]")
    assert main(["view", str(run)]) == 2
    assert "must hold a JSON object" in capsys.readouterr().err
    with np.load(simulated / "log.npz") as f:
        arrays = {k: f[k] for k in f.files}
    np.savez(tmp_path / "empty.npz", **{k: v[:0] if v.ndim else v for k, v in arrays.items()})
    assert main(["check", "five-bar", "--log", str(tmp_path / "empty.npz")]) == 2
    assert "must be one row of finite numbers per sample" in capsys.readouterr().err
    shutil.copytree(simulated, tmp_path / "run2")
    np.savez(tmp_path / "run2" / "log.npz", **{**arrays, "status": np.zeros(len(arrays["t"]))})
    assert main(["view", str(tmp_path / "run2")]) == 2
    assert "not the status names" in capsys.readouterr().err


def test_a_command_more_than_a_period_can_take_is_runaway():
    mech = projctl.mechanisms.load("five-bar")
    state = mech.initial_state()
    x = mech.task_value(state.q)
    far = x + np.array([0.05, 0.0])

    def hold(target):
        return lambda t: (target, 0 * x, 0 * x)

    # K_P e = 1e8 * 0.05 = 5e6 m/s^2: (1/2) |qdd| T^2 > 0.1 rad at 1 kHz, margins all fine
    ctrl = projctl.TrackingController(mech, hold(far), Kp=1e8, Kd=2e4)
    out = ctrl.torque(0.0, state.q, state.qdot)
    assert out.runaway and not out.near_singular and out.status == "runaway"
    assert 0.5 * np.abs(out.qdd).max() * 1e-6 > 0.1  # the rule, from the law's own acceleration
    ctrl.singular_torque_cap = 2.0
    assert np.abs(ctrl.torque(0.0, state.q, state.qdot).tau_a).max() <= 2.0  # the cap applies to it
    # at 10 kHz the same command fits a period: (1/2) |qdd| T^2 is 100 times smaller
    fast = projctl.TrackingController(mech, hold(far), Kp=1e8, Kd=2e4, rate=1e4)
    if 0.5 * np.abs(out.qdd).max() * 1e-8 <= 0.1:
        assert fast.torque(0.0, state.q, state.qdot).status != "runaway"
    # the gains of every day, at the target: ok
    assert projctl.TrackingController(mech, hold(x)).torque(0.0, state.q, state.qdot).status == "ok"


def test_a_fixed_distribution_whose_draws_leave_the_domain_is_refused_too():
    from projctl.apps.studies import parse

    with pytest.raises(projctl.InputError, match=r"fixed.viscous: \d+ of 100 draws lie outside its domain"):
        parse({**STUDY, "draws": 50, "scenarios": [{"name": "a"}, {"name": "b"}],
               "fixed": {"viscous": {"normal": [0.001, 0.01]}}})
