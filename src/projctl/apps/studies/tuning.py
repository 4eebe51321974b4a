r"""Gain tuning: a multi-objective search over Kp, Kd and the estimator's rate, each point a
robust evaluation over drawn plants, on the studies' Dask cluster.

* **The objectives.** A point (kp, kd, estimator_rate) is run on ``plants`` plants drawn
  under the study's first scenario (its conditions: model error, friction, encoders, ...),
  the same plants for every point (common random numbers: the comparison between points is
  paired). Its objectives, both minimized: the robust tracking error, the median over the
  plants of each run's largest tracking error [m], and the peak motor torque, the largest
  over the plants [N m]. A point where a plant diverges or a run fails gets (1 m, 1e6 N m),
  so that no front goes through it.
* **The search.** Optuna's multi-objective TPE (seeded; a third of the points, at most 8,
  drawn at random first), by ask and tell from the client:
  each round asks as many points as there are workers, runs each point's plants as one Dask
  task, and tells the results. The Pareto front is Optuna's ``best_trials``.
* **Resuming.** The Optuna study lives in ``OUT/tune.db`` (SQLite), named by the hash of
  the spec and the settings (all but ``trials``); a rerun continues it up to ``trials``
  points, and a point left running by a killed run is marked failed.
* **The choice.** Of the front, the point of smallest robust error whose peak torque stays
  within the study's ``torque_limit`` where it fixes one; else the smallest robust error.
* **Outputs.** ``OUT/gains.yaml`` (the chosen gains as a robot-file snippet, the
  ``controller:`` key that ``projctl simulate`` takes its default gains from),
  ``OUT/trials.csv`` (every point), ``OUT/pareto.png``
  (every point, the front, the chosen one and the reference gains), and ``OUT/tune.json``.
* **The reference.** The paper's gains (kp 480, kd 45) with the estimator's default rate,
  on the same plants, for comparison.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InputError
from .spec import StudySpec

FAILED = (1.0, 1e6)
"""The objectives [m, N m] of a point where a plant diverges or a run fails."""


@dataclass(frozen=True)
class TuneSettings:
    """What the search varies and how long it runs: ``trials`` points, each on ``plants``
    drawn plants; kp [1/s^2], kd [1/s] and the estimator's rate [1/s] searched on a log
    scale within their bounds; the sampler's ``seed``."""

    trials: int = 24
    plants: int = 4
    kp: tuple[float, float] = (30.0, 4000.0)
    kd: tuple[float, float] = (5.0, 200.0)
    estimator_rate: tuple[float, float] = (20.0, 1000.0)
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("trials", "plants"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"tuning {name} must be a positive integer, got {v!r}")
        for name in ("kp", "kd", "estimator_rate"):
            lo, hi = getattr(self, name)
            if not (0 < lo < hi < math.inf):
                raise InputError(f"tuning {name} bounds must be 0 < low < high, finite, got {(lo, hi)}")


@dataclass(frozen=True)
class Point:
    """One evaluated point: its Optuna number, its gains, its objectives (robust error [m],
    peak torque [N m]) and its state ("complete" or "failed")."""

    number: int
    kp: float
    kd: float
    estimator_rate: float
    error: float
    torque: float
    state: str


@dataclass(frozen=True)
class TuneResult:
    """Every point, the Pareto front (their numbers), the chosen point, and the reference
    gains (kp 480, kd 45, the estimator's default rate 200) on the same plants."""

    points: tuple[Point, ...]
    front: tuple[int, ...]
    chosen: Point
    reference: Point


REFERENCE = {"kp": 480.0, "kd": 45.0, "estimator_rate": 200.0}
"""The gains a tuning is compared with: the paper's, and the estimator's default rate."""


CONDITIONS = {"mass_error": 0.10, "com_error": 0.005, "viscous": {"uniform": [0.0, 0.05]},
              "coulomb": {"uniform": [0.0, 0.05]}, "encoder_bits": 12, "velocity_filter_hz": 200, "delay": 1,
              "torque_constant_error": 0.05, "torque_noise": 0.01}
"""The conditions a mechanism is tuned under when no study names them: the robustness study's
combined scenario without its geometry and offsets (which need a built-in's link parameters
and the Python loop)."""


def mechanism_spec(mechanism: str, duration: float = 3.0, seed: int = 0) -> StudySpec:
    """The tuning study of a mechanism (a built-in or a robot folder): the consistent law on
    its default motion (the paper's path for aghili-slider) under :data:`CONDITIONS`."""
    from .spec import parse

    return parse({"name": f"tune-{Path(mechanism).name}", "mechanism": mechanism,
                  "motion": "paper" if mechanism == "aghili-slider" else "default", "duration": duration,
                  "seed": seed, "controllers": [{"name": "consistent", "law": "consistent"}],
                  "scenarios": [{"name": "conditions", "vary": dict(CONDITIONS)}]})


def point_spec(spec: StudySpec, settings: TuneSettings, gains: dict[str, float]) -> StudySpec:
    """The study of one point: the spec's first controller and first scenario, its plants as
    draws, the gains fixed."""
    scenario = spec.scenarios[0]
    fixed = {k: v for k, v in spec.fixed.items() if k not in gains}
    return dataclasses.replace(spec, controllers=spec.controllers[:1], scenarios=(scenario,), sweep={},
                               draws=settings.plants, fixed={**fixed, **gains})


def objectives(rows: list[dict[str, Any]]) -> tuple[float, float, str]:
    """(robust error [m], peak torque [N m], state) of one point's rows."""
    if not rows or any(r["status"] in ("failed", "diverged") for r in rows):
        return (*FAILED, "failed")
    errors = [float(r["tracking_error_max_m"]) for r in rows]
    torques = [float(r.get("effort_peak_max", math.nan)) for r in rows]
    if not all(math.isfinite(v) for v in errors + torques):
        return (*FAILED, "failed")
    return float(np.median(errors)), float(max(torques)), "complete"


def pareto(points: list[Point]) -> list[Point]:
    """The points no other point dominates (at most as large in both objectives, smaller in
    one), among the complete ones."""
    done = [p for p in points if p.state == "complete"]
    return [p for p in done if not any((q.error <= p.error and q.torque <= p.torque)
                                       and (q.error < p.error or q.torque < p.torque) for q in done)]


def choose(front: list[Point], limit: float | None) -> Point:
    """The front's point of smallest error within the torque limit (if any), else of smallest
    error."""
    within = [p for p in front if limit is None or p.torque <= limit]
    return min(within or front, key=lambda p: (p.error, p.torque))


def tune(spec: StudySpec, out: str | Path, settings: TuneSettings = TuneSettings(), client=None,
         workers: int | None = None, scheduler: str | None = None, progress: bool = True) -> TuneResult:
    """Search the gains of ``spec``'s first controller (see the module docstring); write the
    outputs into ``out`` and return the points, the front and the choice."""
    try:
        import optuna
        from distributed import wait
    except ImportError as exc:
        raise InputError("tuning runs Optuna on Dask, which are not installed: pip install -e '.[studies]'") from exc
    import hashlib

    from ...simulation.storage import lock_folder
    from .runner import cluster, spec_hash
    from .trial import run_batch

    out = Path(out)
    # the study's name: the spec and the settings but the number of points, so that a rerun
    # with more points continues the same search
    searched = {k: v for k, v in dataclasses.asdict(settings).items() if k != "trials"}
    key = hashlib.sha256((spec_hash(spec) + json.dumps(searched)).encode()).hexdigest()[:16]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with lock_folder(out):
        study = optuna.create_study(directions=["minimize", "minimize"], study_name=f"tune-{key}",
                                    storage=f"sqlite:///{(out / 'tune.db').resolve()}", load_if_exists=True,
                                    sampler=optuna.samplers.TPESampler(
                                        seed=settings.seed, n_startup_trials=max(2, min(8, settings.trials // 3))))
        for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)  # left by a killed run
        with cluster(client, scheduler, workers, progress) as client:
            n_workers = max(1, len(client.scheduler_info().get("workers", {})) or (workers or 1))
            done = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,
                                                                optuna.trial.TrialState.FAIL)))
            bar = None
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=settings.trials, initial=done, desc=f"tune {spec.name}", unit="point")
            try:
                while done < settings.trials:
                    asked = [study.ask() for _ in range(min(n_workers, settings.trials - done))]
                    specs = []
                    for trial in asked:
                        gains = {name: trial.suggest_float(name, *getattr(settings, name), log=True)
                                 for name in ("kp", "kd", "estimator_rate")}
                        specs.append(point_spec(spec, settings, gains))
                    futures = client.map(run_batch, specs, [s.trials() for s in specs], pure=False)
                    wait(futures)
                    for trial, future in zip(asked, futures):
                        error, torque, state = objectives(future.result())
                        trial.set_user_attr("state", state)
                        study.tell(trial, [error, torque])
                    done += len(asked)
                    if bar is not None:
                        bar.update(len(asked))
            finally:
                if bar is not None:
                    bar.close()
        points = [Point(t.number, t.params["kp"], t.params["kd"], t.params["estimator_rate"], t.values[0],
                        t.values[1], t.user_attrs.get("state", "complete"))
                  for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))]
        front = pareto(points)
        if not front:
            raise InputError(f"tuning {spec.name}: no point ran on every plant without diverging; widen the "
                             "bounds or check the study's conditions")
        chosen = choose(front, spec.fixed.get("torque_limit") if not isinstance(spec.fixed.get("torque_limit"), dict)
                        else None)
        ref = point_spec(spec, settings, dict(REFERENCE))
        error, torque, state = objectives(run_batch(ref, ref.trials()))
        reference = Point(-1, REFERENCE["kp"], REFERENCE["kd"], REFERENCE["estimator_rate"], error, torque, state)
        result = TuneResult(tuple(points), tuple(p.number for p in sorted(front, key=lambda p: p.error)), chosen,
                            reference)
        _write(spec, settings, result, out)
    return result


def _write(spec: StudySpec, settings: TuneSettings, result: TuneResult, out: Path) -> None:
    import pyarrow as pa
    import pyarrow.csv as pcsv

    from ...simulation.storage import write_atomic, write_text_atomic

    c = result.chosen
    write_text_atomic(out / "gains.yaml",
                      f"# projctl tune, {spec.name}: the chosen point of the Pareto front (robust error "
                      f"{c.error * 1e3:.4g} mm, peak torque {c.torque:.4g} N m over {settings.plants} plants)\n"
                      "# a robot-file snippet: paste it into robot.yaml, and projctl simulate takes these gains "
                      "when --kp, --kd are not given\n"
                      f"controller:\n  kp: {c.kp:.6g}\n  kd: {c.kd:.6g}\n  estimator_rate: {c.estimator_rate:.6g}\n")
    table = pa.Table.from_pylist([{**dataclasses.asdict(p), "pareto": p.number in result.front}
                                  for p in result.points])
    write_atomic(out / "trials.csv", lambda tmp: pcsv.write_csv(table, tmp))
    write_text_atomic(out / "tune.json", json.dumps({
        "study": spec.name, "settings": dataclasses.asdict(settings), "chosen": dataclasses.asdict(c),
        "reference": dataclasses.asdict(result.reference),
        "front": [dataclasses.asdict(p) for p in result.points if p.number in result.front],
        "points": len(result.points)}, indent=2))
    _figure(spec, result, out / "pareto.png")


def _figure(spec: StudySpec, result: TuneResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..experiments.figures import save_figure

    done = [p for p in result.points if p.state == "complete"]
    front = sorted((p for p in done if p.number in result.front), key=lambda p: p.error)
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    ax.scatter([p.error * 1e3 for p in done], [p.torque for p in done], s=22, color="0.6", label="points")
    ax.plot([p.error * 1e3 for p in front], [p.torque for p in front], "o-", color="C0", label="Pareto front")
    ax.plot([result.chosen.error * 1e3], [result.chosen.torque], "*", ms=16, color="C3",
            label=f"chosen: kp {result.chosen.kp:.4g}, kd {result.chosen.kd:.4g}")
    r = result.reference
    if r.state == "complete":
        ax.plot([r.error * 1e3], [r.torque], "D", ms=9, color="C2", label=f"reference: kp {r.kp:.4g}, kd {r.kd:.4g}")
    ax.set_xscale("log")
    ax.set_xlabel("robust tracking error: median over the plants of the max error [mm]", fontsize=10)
    ax.set_ylabel("peak motor torque over the plants [N m]", fontsize=10)
    ax.tick_params(labelsize=10)
    ax.legend(fontsize=10)
    ax.set_title(f"{spec.name}: which gains track best for the torque they take?", fontsize=11)
    return save_figure(fig, path, dpi=100)
