"""Studies on Dask (apps/studies): the description, the trials' seeds, and the runner on an
in-process cluster, on a real scheduler with worker processes, through a dead worker and an
interruption."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="the studies extra (dask[distributed]) is not installed")
pytest.importorskip("pyarrow", reason="the studies extra (pyarrow) is not installed")

import projctl  # noqa: E402
from projctl import InputError  # noqa: E402
from projctl.apps.studies import parse, read_table, run_study  # noqa: E402
from projctl.apps.studies.trial import run_trial  # noqa: E402

SMALL = {
    "name": "small", "mechanism": "aghili-slider", "motion": "paper", "duration": 0.05, "seed": 11, "draws": 3,
    "controllers": [{"name": "printed", "law": "paper"}, {"name": "consistent", "law": "consistent"}],
    "scenarios": [{"name": "ideal", "velocity": "measured"},
                  {"name": "rough", "vary": {"viscous": {"uniform": [0.0, 0.05]}, "encoder_bits": 12,
                                             "mass_error": 0.1, "delay": 1}}],
}


def _rows(table) -> dict[int, dict]:
    rows = table.to_pylist()
    return {r["trial"]: r for r in rows}


def _comparable(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("trial_wall_s", "wall_time_s", "worker")}


def test_description_errors_name_the_key():
    for bad, match in [({**SMALL, "colour": 1}, "unknown keys"),
                       ({**SMALL, "scenarios": [{"name": "x", "vary": {"gravity": 1}}]}, "unknown parameter"),
                       ({**SMALL, "scenarios": [{"name": "x", "vary": {"viscous": {"gauss": [0, 1]}}}]},
                        "distribution"),
                       ({**SMALL, "controllers": [{"name": "a", "law": "magic"}]}, "law"),
                       ({**SMALL, "draws": 0}, "draws"),
                       ({k: v for k, v in SMALL.items() if k != "mechanism"}, "mechanism")]:
        with pytest.raises(InputError, match=match):
            parse(bad)


def test_trials_are_seeded_by_their_indices_and_paired_across_controllers():
    spec = parse(SMALL)
    trials = spec.trials()
    assert len(trials) == 2 * 3 * 2
    again = parse(SMALL).trials()
    assert trials == again  # the same on any machine
    by_draw: dict = {}
    for t in trials:
        by_draw.setdefault((t["scenario"], t["draw"]), []).append(t)
    for group in by_draw.values():  # every controller meets the same draw
        assert len({(t["seed"], t["viscous"]) for t in group}) == 1
    # A different study seed draws differently.
    other = parse({**SMALL, "seed": 12}).trials()
    assert [t["viscous"] for t in other if t["scenario"] == "rough"] != \
        [t["viscous"] for t in trials if t["scenario"] == "rough"]


def test_a_trial_applies_its_conditions():
    spec = parse(SMALL)
    trials = spec.trials()
    ideal = next(t for t in trials if t["scenario"] == "ideal" and t["controller"] == "consistent")
    rough = next(t for t in trials if t["scenario"] == "rough" and t["controller"] == "consistent")
    a, b = run_trial(spec, ideal), run_trial(spec, rough)
    assert a["status"] == b["status"] == "ok"
    assert b["tracking_error_max_m"] > a["tracking_error_max_m"]
    again = run_trial(spec, rough)
    assert _comparable(again) == _comparable(b)  # deterministic


@pytest.fixture(scope="module")
def local_table(tmp_path_factory):
    from distributed import Client, LocalCluster

    out = tmp_path_factory.mktemp("local")
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_study(parse(SMALL), out, client=client, progress=False, batch=2)
    return read_table(out), out


def test_in_process_cluster_runs_every_trial_once(local_table):
    table, out = local_table
    trials = table.column("trial").to_pylist()
    assert sorted(trials) == list(range(12))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 12 and set(summary["scenarios"]) == {"ideal", "rough"}
    assert (out / "errors.png").stat().st_size > 5_000 and (out / "sensitivity.png").is_file()
    # The rows are what a direct call gives: the cluster changes nothing.
    spec = parse(SMALL)
    direct = run_trial(spec, spec.trials()[7])
    assert _comparable(_rows(table)[7]) == _comparable(direct)


def _start_cluster(tmp_path, workers: int = 2):
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]
    for _ in range(200):
        if sched_file.is_file() and sched_file.stat().st_size:
            break
        time.sleep(0.1)
    address = json.loads(sched_file.read_text())["address"]
    for _ in range(workers):
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                       "--no-dashboard", "--no-nanny"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(workers, timeout=60)
    return address, procs


def _stop(procs):
    for p in procs[::-1]:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def test_a_real_scheduler_gives_the_local_numbers_and_survives_a_dead_worker(tmp_path):
    import yaml
    from distributed import Client, LocalCluster

    from projctl.apps.cli import main

    # Trials long enough (0.4 s of motion) that batches are still running when a worker dies.
    data = {**SMALL, "duration": 0.4}
    spec = parse(data)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_study(spec, tmp_path / "local", client=client, progress=False, batch=2)
    local = _rows(read_table(tmp_path / "local"))
    study_file = tmp_path / "study.yaml"
    study_file.write_text(yaml.safe_dump(data))
    address, procs = _start_cluster(tmp_path)
    try:
        # The command line on the remote cluster: the same rows as the local run, same seeds.
        assert main(["study", str(study_file), "--scheduler", address, "--out", str(tmp_path / "cli"),
                     "--quiet"]) == 0
        remote = _rows(read_table(tmp_path / "cli"))
        assert sorted(remote) == list(range(12))
        for t, row in remote.items():
            assert _comparable(row) == _comparable(local[t])
        # Again, and one worker dies after the first batch: its batch is retried on the other.
        out = tmp_path / "remote"
        killed = []

        def kill_one(done: int) -> None:
            if done == 1 and not killed:
                procs[1].kill()
                procs[1].wait(timeout=10)
                killed.append(True)

        run_study(spec, out, scheduler=address, progress=False, batch=2, on_batch=kill_one)
        assert killed and procs[1].poll() is not None
        survived = read_table(out)
    finally:
        _stop(procs)
    trials = survived.column("trial").to_pylist()
    assert sorted(trials) == list(range(12))  # every trial exactly once
    for t, row in _rows(survived).items():
        assert _comparable(row) == _comparable(local[t])


def test_an_interrupted_study_resumes_where_it_stopped(tmp_path):
    from distributed import Client, LocalCluster

    out = tmp_path / "resume"
    spec = parse(SMALL)

    def interrupt(done: int) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        with pytest.raises(KeyboardInterrupt):
            run_study(spec, out, client=client, progress=False, batch=2, on_batch=interrupt)
        first = {p.name: p.stat().st_mtime_ns for p in (out / "trials").glob("part-*.parquet")}
        assert len(first) == 2
        counted = []
        run_study(spec, out, client=client, progress=False, batch=2, on_batch=counted.append)
    assert len(counted) == 4  # only the 8 trials left, in batches of 2
    after = {p.name: p.stat().st_mtime_ns for p in (out / "trials").glob("part-*.parquet")}
    assert all(after[name] == t for name, t in first.items())  # the first run's parts untouched
    assert sorted(read_table(out).column("trial").to_pylist()) == list(range(12))


def test_study_command_line(tmp_path, capsys):
    from projctl.apps.cli import main

    path = tmp_path / "s.yaml"
    import yaml

    path.write_text(yaml.safe_dump({**SMALL, "draws": 1}))
    out = tmp_path / "cli"
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--csv", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "bootstrap interval" in text and "ideal" in text and ", paired: " in text
    lines = (out / "trials.csv").read_text().splitlines()
    assert len(lines) == 1 + 4
    assert main(["study", "no-such-study"]) == 2
    assert "no study" in capsys.readouterr().err
    np.testing.assert_equal(json.loads((out / "summary.json").read_text())["trials"], 4)


def test_geometry_error_changes_the_controllers_model_only(tmp_path):
    from tests.conftest import _write_slider_robot

    spec = parse({**SMALL, "scenarios": [{"name": "geometry", "velocity": "measured",
                                          "vary": {"geometry_error": 0.02}}]})
    trial = next(t for t in spec.trials() if t["controller"] == "consistent")
    ideal = next(t for t in parse(SMALL).trials() if t["scenario"] == "ideal" and t["controller"] == "consistent")
    a, b = run_trial(spec, trial), run_trial(parse(SMALL), ideal)
    assert a["status"] in ("ok", "near-singular", "clipped") and a["error"] == ""
    assert a["tracking_error_max_m"] > 2 * b["tracking_error_max_m"]
    # a robot folder has no link parameters to perturb: its trial fails, saying why
    robot = parse({**SMALL, "mechanism": str(_write_slider_robot(tmp_path / "slider")),
                   "scenarios": [{"name": "g", "vary": {"geometry_error": 0.1}}]})
    row = run_trial(robot, robot.trials()[0])
    assert row["status"] == "failed" and "geometry_error" in row["error"]


def test_a_scenario_keeps_its_draws_when_another_is_added_before_it():
    spec = parse(SMALL)
    moved = parse({**SMALL, "scenarios": [{"name": "new", "vary": {"coulomb": {"uniform": [0.0, 0.01]}}},
                                          *SMALL["scenarios"]]})

    def rough(s):
        return [(t["draw"], t["controller"], t["seed"], t["viscous"]) for t in s.trials() if t["scenario"] == "rough"]

    assert rough(moved) == rough(spec)


def test_a_row_explains_itself():
    from projctl.apps.studies.trial import DRAWN

    spec = parse({**SMALL, "scenarios": [{"name": "all", "vary": {
        "mass_error": 0.1, "com_error": 0.005, "torque_constant_error": 0.05, "estimator_error": 0.01,
        "geometry_error": 0.01}}], "draws": 1})
    trial = next(t for t in spec.trials() if t["controller"] == "consistent")
    row = run_trial(spec, trial)
    assert row["status"] != "failed", row["error"]
    mech = projctl.mechanisms.load("aghili-slider")
    assert len(row["mass_factor"]) == mech.model.njoints - 1 and len(row["com_offset_m"]) == 3 * len(row["mass_factor"])
    assert all(0.9 <= f <= 1.1 for f in row["mass_factor"]) and max(map(abs, row["com_offset_m"])) <= 0.005
    assert len(row["torque_constant_factor"]) == mech.n and all(0.95 <= f <= 1.05 for f in row["torque_constant_factor"])
    assert len(row["estimator_offset_rad"]) == mech.m and row["length_factor"]
    assert set(DRAWN) <= set(row)
    assert (row["kp"], row["kd"]) == (480.0, 45.0)
    assert row["projctl_version"] == projctl.__version__ and row["worker"]
    # and the draws are the ones the model was built with: the same seed rebuilds the same model
    record: dict = {}
    seed = int(np.random.SeedSequence(int(trial["seed"])).spawn(7)[1].generate_state(1)[0])
    mech.perturbed(0.1, seed=seed, com=0.005, record=record)
    assert record["mass_factor"] == row["mass_factor"]
    assert len(record["mass_factor"]) == len(row["mass_factor"])
    # each kind of draw has its own stream: the first mass factor and the first length factor
    # are not the same uniform draw scaled
    u_mass = (row["mass_factor"][0] - 1.0) / 0.1
    u_length = (row["length_factor"][0] - 1.0) / 0.01
    assert abs(u_mass - u_length) > 1e-6


def test_report_and_rerun_work_from_the_folder_alone(tmp_path, capsys):
    from projctl.apps.cli import main
    import yaml

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**SMALL, "draws": 1}))
    out = tmp_path / "study"
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    first = json.loads((out / "summary.json").read_text())
    path.unlink()  # the folder alone
    (out / "summary.json").unlink()
    assert main(["study", "report", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text()) == first
    row = next(r for r in read_table(out).to_pylist() if r["scenario"] == "rough" and r["controller"] == "consistent")
    capsys.readouterr()
    assert main(["study", "rerun", str(out), "--trial", str(row["trial"])]) == 0
    again = json.loads((out / f"rerun-{row['trial']}" / "metrics.json").read_text())
    assert again["tracking_error_max_m"] == row["tracking_error_max_m"]  # the same draws, the same run
    assert main(["study", "rerun", str(out), "--trial", "99"]) == 2
    assert "--trial must be a trial's number, 0 to 3" in capsys.readouterr().err
