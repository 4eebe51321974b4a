r"""Running a study on Dask: batches of trials, resumable, the same numbers on any cluster.

* **Engine.** With no scheduler, a ``distributed.LocalCluster`` of one single-threaded worker
  process per core (``workers=``) is started and closed around the study. With
  ``scheduler=ADDRESS`` (or the ``PROJCTL_SCHEDULER`` environment variable) the study runs on
  that existing cluster; its workers must have projctl installed.
* **Batches.** Trials go to the workers in batches (a Dask task each) of about
  ``total / (4 x workers)`` trials, at most :data:`MAX_BATCH`: four tasks a worker balance the
  load, and the scheduler's overhead (a few ms a task) stays small against the work (a
  trial is tens of ms to seconds).
* **Seeds.** Every trial's draws are made before it is sent, from the study's seed and the
  trial's indices (:meth:`.spec.StudySpec.trials`): a trial gives the same numbers wherever
  and whenever it runs.
* **Storage and resuming.** Each finished batch is written at once as one Parquet file of
  ``OUT/trials/`` (a partitioned table: ``pyarrow.dataset`` reads the folder as one), so the
  client never holds more than a batch and an interrupted study loses at most the batches
  in flight. Run again, a study skips every trial already in ``OUT/trials/``.
* **One spec per folder.** ``study.json`` records a hash of the spec (:func:`spec_hash`: every
  setting and the resolved mechanism; not the file's name or comments). A rerun into a folder
  whose trials came from another spec is refused (``fresh=True`` starts the table anew), so
  old and new rows never mix.
* **Retries.** A failed trial is done as far as resuming goes; ``retry_failed=True`` runs
  the failed ones again. Parts are numbered in the order they are written, and where a trial
  has several rows the table keeps its latest.
* **Failures.** A batch whose worker dies is retried on another (``retries``); a trial that
  raises cannot lose its batch, since a trial returns a row with status "failed" instead.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ...errors import InputError
from ...simulation.storage import clean_temporaries, lock_folder, write_atomic, write_text_atomic
from .spec import StudySpec
from .trial import run_batch

MAX_BATCH = 64
"""The most trials in one task."""
SCHEDULER_ENV = "PROJCTL_SCHEDULER"


@contextmanager
def cluster(client=None, scheduler: str | None = None, workers: int | None = None, progress: bool = True):
    """The Dask client a study or a tuning runs on: ``client`` as it is (not closed), else one
    on the scheduler at ``scheduler`` (or ``$PROJCTL_SCHEDULER``), else a local cluster of
    ``workers`` single-threaded processes (default one per core), closed at the end. Prints
    the dashboard's address with ``progress``."""
    from distributed import Client, LocalCluster

    if client is not None:
        yield client
        return
    address = scheduler or os.environ.get(SCHEDULER_ENV) or None
    local = None if address else LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                               processes=True, dashboard_address=":0", silence_logs=40)
    own = Client(address, timeout="30s") if address else Client(local)
    try:
        if progress:
            print(f"Dask dashboard: {own.dashboard_link}")
        yield own
    finally:
        own.close()
        if local is not None:
            local.close()


def spec_hash(spec: StudySpec) -> str:
    """A hash of what a study's trials depend on: every setting of the spec, with the
    mechanism resolved (a robot folder by its absolute path), not where the study file is."""
    import hashlib
    from dataclasses import asdict

    from ... import mechanisms

    d = asdict(spec)
    folder = d.pop("folder")
    if spec.mechanism not in mechanisms.names():
        path = Path(spec.mechanism)
        d["mechanism"] = str(path if path.is_absolute() else (Path(folder) / path).resolve())
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _sequence(part: Path) -> int:
    """A part's place in the order of writing (``part-SEQ-FIRST.parquet``); -1 for a part of
    the earlier ``part-FIRST.parquet`` naming, written before any numbered one."""
    fields = part.stem.split("-")
    return int(fields[1]) if len(fields) == 3 and fields[1].isdigit() else -1


def _parts(folder: Path) -> list[Path]:
    """The table's parts in the order they were written."""
    return sorted(folder.glob("part-*.parquet"), key=lambda p: (_sequence(p), p.name))


def _latest_statuses(folder: Path) -> dict[int, str]:
    """Each trial's latest status in the parts of ``folder``."""
    import pyarrow.parquet as pq

    latest: dict[int, str] = {}
    for part in _parts(folder):
        try:
            t = pq.read_table(part, columns=["trial", "status"])
        except Exception:  # a part that did not finish writing cannot exist (atomic), but a foreign file may
            continue
        latest.update(zip((int(x) for x in t.column("trial").to_pylist()), t.column("status").to_pylist()))
    return latest


def _write_part(folder: Path, rows: list[dict[str, Any]], sequence: int) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    first = min(int(r["trial"]) for r in rows)
    table = pa.Table.from_pylist(rows)
    return write_atomic(folder / f"part-{sequence:06d}-{first:08d}.parquet", lambda tmp: pq.write_table(table, tmp))


def batches_of(trials: list[dict], workers: int, batch: int | None = None) -> list[list[dict]]:
    """``trials`` cut into tasks (see the module docstring)."""
    if not trials:
        return []
    size = batch or max(1, min(MAX_BATCH, math.ceil(len(trials) / (4 * max(1, workers)))))
    return [trials[i : i + size] for i in range(0, len(trials), size)]


def run_study(spec: StudySpec, out: str | Path, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, batch: int | None = None, retries: int = 3,
              on_batch: Callable[[int], None] | None = None, client=None, report: bool = True,
              retry_failed: bool = False, fresh: bool = False) -> Path:
    """Run the trials of ``spec`` not yet in ``OUT/trials/``, then write the table, the
    summary and the figures (:mod:`.report`). Returns ``OUT``.

    Args:
        scheduler: the address of an existing Dask scheduler (default: ``$PROJCTL_SCHEDULER``,
            else a local cluster of ``workers`` processes, default one per core).
        batch: trials per task (default: see the module docstring).
        on_batch: called with the number of batches done after each one is stored (a hook for
            progress reports and for tests that interrupt a study).
        client: an existing ``distributed.Client`` to use (it is not closed).
        report: write the summary and the figures at the end (:func:`.report.write_report`).
        retry_failed: run the trials whose latest row says "failed" again.
        fresh: start the table anew, removing the trials a previous run left in ``OUT``.

    Raises:
        InputError: ``OUT`` holds trials of another spec (and not ``fresh``), or is in use.
    """
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise InputError("studies run on Dask, which is not installed: pip install 'projctl[studies]' "
                         "(dask[distributed] and pyarrow)") from exc

    from .report import write_report

    out = Path(out)
    with lock_folder(out):  # one run at a time into a study folder
        parts = out / "trials"
        try:
            parts.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot write the study into {out}: {exc.strerror or exc}") from exc
        clean_temporaries(out)
        clean_temporaries(parts)
        _check_same_spec(spec, out, parts, fresh)
        _run_trials(spec, out, parts, scheduler, workers, progress, batch, retries, on_batch, client, retry_failed)
        if report:
            write_report(spec, out)
    return out


def _check_same_spec(spec: StudySpec, out: Path, parts: Path, fresh: bool) -> None:
    """Refuse to add trials of ``spec`` to a table of another spec; ``fresh``: remove it."""
    here = spec_hash(spec)
    existing = _parts(parts)
    if existing and not fresh:
        try:
            recorded = json.loads((out / "study.json").read_text()).get("spec_hash")
        except (OSError, ValueError):
            recorded = None
        if recorded != here:
            what = "another spec" if recorded else "a spec it did not record"
            raise InputError(f"{out} holds {len(existing)} part(s) of trials of {what} (hash {recorded or '-'}, this "
                             f"one {here}): the spec changed since; rerun with --fresh to start its table anew, or "
                             "choose another --out")
    if fresh:
        for part in existing:
            part.unlink()


def _run_trials(spec: StudySpec, out: Path, parts: Path, scheduler, workers, progress, batch, retries, on_batch,
                client, retry_failed: bool) -> None:
    """The trials of ``spec`` not yet in ``parts``, on Dask (see :func:`run_study`)."""
    from distributed import as_completed

    write_text_atomic(out / "study.json", json.dumps(_describe(spec), indent=2))
    trials = spec.trials()
    latest = _latest_statuses(parts)
    done = {t for t, status in latest.items() if not (retry_failed and status == "failed")}
    todo = [t for t in trials if t["trial"] not in done]
    sequence = 1 + max([0, *(_sequence(p) for p in _parts(parts))])
    if not todo:
        return
    with cluster(client, scheduler, workers, progress) as client:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})) or (workers or 1))
        tasks = batches_of(todo, n_workers, batch)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(trials), initial=len(done), desc=f"study {spec.name}", unit="trial")
        try:
            futures = client.map(run_batch, [spec] * len(tasks), tasks, retries=retries, pure=False)
            finished = 0
            for future in as_completed(futures):
                rows = future.result()
                _write_part(parts, rows, sequence)
                sequence += 1
                finished += 1
                if bar is not None:
                    bar.update(len(rows))
                if on_batch is not None:
                    on_batch(finished)
        finally:
            if bar is not None:
                bar.close()


def read_table(out: str | Path):
    """The study's table (one row per trial), as a pyarrow Table sorted by trial."""
    import pyarrow.dataset as ds

    import numpy as np
    import pyarrow as pa

    folder = Path(out) / "trials"
    parts = _parts(folder) if folder.is_dir() else []
    if not parts:
        raise InputError(f"{out} holds no finished trial (no {folder}/part-*.parquet)")
    tables = [ds.dataset(str(p), format="parquet").to_table() for p in parts]
    tables = [t.append_column("_written", pa.array(np.full(t.num_rows, k))) for k, t in enumerate(tables)]
    # (permissive: a column that is an integer in one part and a float in another is a float)
    table = pa.concat_tables(tables, promote_options="permissive").sort_by([("trial", "ascending"),
                                                                          ("_written", "ascending")])
    trial = table.column("trial").to_numpy()
    latest = np.append(trial[1:] != trial[:-1], True) if len(trial) else np.zeros(0, dtype=bool)
    return table.filter(pa.array(latest)).drop_columns(["_written"])


def _describe(spec: StudySpec) -> dict:
    from dataclasses import asdict

    d = asdict(spec)
    d["trials"] = len(spec.controllers) * len(spec.scenarios) * len(spec.grid()) * spec.draws
    d["spec_hash"] = spec_hash(spec)
    d["written"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    return d
