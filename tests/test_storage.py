"""Result files (projctl.simulation.storage): written atomically, in a folder that never mixes
two runs; a failed write leaves no file that loads as if it were complete."""

from __future__ import annotations

import json

import numpy as np
import pytest

import projctl
from projctl import InputError
from projctl.simulation.storage import prepare_folder, write_atomic, write_text_atomic


@pytest.fixture
def short_run(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    return projctl.simulate(mech, projctl.TrackingController(mech, path), 0.02, q0=q0, qdot0=qd0)


def test_a_failed_write_leaves_the_previous_file_or_none(tmp_path, short_run, monkeypatch):
    target = tmp_path / "log.npz"
    short_run.save_npz(target)
    before = target.read_bytes()

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", full_disk)
    with pytest.raises(OSError, match="No space"):
        short_run.save_npz(target)
    assert target.read_bytes() == before  # the complete previous file, untouched
    assert [p.name for p in tmp_path.iterdir()] == ["log.npz"]  # no temporary left behind
    target.unlink()
    with pytest.raises(OSError):
        short_run.save_npz(target)
    assert not target.exists()


def test_the_files_load_back(tmp_path, short_run):
    short_run.save_npz(tmp_path / "log.npz")
    short_run.save_csv(tmp_path / "log.csv")
    short_run.save_metrics(tmp_path / "metrics.json")
    log = projctl.Results.load_npz(tmp_path / "log.npz")
    np.testing.assert_array_equal(log["tau_a"], short_run.tau_a)
    assert json.loads((tmp_path / "metrics.json").read_text())["samples"] == len(short_run)
    rows = (tmp_path / "log.csv").read_text().splitlines()
    assert len(rows) == len(short_run) + 1


def test_prepare_folder_clears_the_previous_run_and_refuses_a_file(tmp_path):
    (tmp_path / "log.npz").write_text("old")
    (tmp_path / "notes.txt").write_text("the user's")
    prepare_folder(tmp_path, ["log.npz", "metrics.json"]).release()
    # only the run's own files go (the lock's file stays: removing it would race a next run)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".projctl.lock", "notes.txt"]
    with pytest.raises(InputError, match="is a file"):
        prepare_folder(tmp_path / "notes.txt", [])


def test_write_atomic_removes_its_temporary_on_failure(tmp_path):
    def broken(path):
        path.write_text("half")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        write_atomic(tmp_path / "a.json", broken)
    assert list(tmp_path.iterdir()) == []
    write_text_atomic(tmp_path / "a.json", "{}")
    assert (tmp_path / "a.json").read_text() == "{}"
