r"""Identification on a simulated robot, and the study that says what it is worth.

A *drawn plant* is the nominal mechanism as a real robot built from its CAD model would be
(:class:`PlantErrors`): masses and inertias off by up to +-20 %, centres of mass by up to
5 mm, link lengths by up to 0.5 %, encoder zero offsets by up to 0.5 deg, and viscous and
Coulomb friction in the motors. On it, the workflow of docs/identification.md runs as on
hardware, through 12-bit encoders and a drive with 0.01 N m torque noise:

1. :func:`excitation_log`: the excitation (designed on the nominal model) tracked in
   joint space by the nominal controller, logged as encoder readings and commanded torques;
2. :func:`pose_measurements`: K static poses, each with its encoder readings and a tracker's
   measurement of the task frame (0.05 mm noise);
3. :func:`projctl.identification.workflow.identify`: calibration, then dynamics.

:func:`identification_trial` then runs three controllers on the same plant along the
mechanism's default path (the paper's, for its mechanism): the nominal model, the identified
model, and the plant's own model (the oracle), and returns each one's max tracking error [m].
:func:`run_identification_study` runs the trials on Dask and summarizes them with
bootstrap intervals (``projctl study aghili-identification``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ...errors import InputError, ProjctlError, SimulationError
from ...model.drives import MotorFriction
from ...model.frames import FrameTask
from ...model.mechanism import Mechanism
from ...model.perturbation import perturbed_geometry

IDENTIFICATION_STUDY = "aghili-identification"
"""The built-in study's name."""


@dataclass(frozen=True)
class PlantErrors:
    """How a drawn plant differs from the nominal model, and the sensors and drives on it.

    Attributes:
        mass, com: relative mass and inertia error, centre-of-mass offset [m] (uniform bounds).
        length: relative error of every placement's translation (uniform bound).
        offset: encoder zero offsets [rad] (uniform bound).
        viscous, coulomb: motor friction, each drawn uniformly in these bounds [N m s/rad], [N m].
        encoder_bits: the encoders' resolution 2 pi / 2^bits [rad].
        velocity_filter_hz: the drive's velocity filter [Hz] (velocities differentiated).
        torque_noise: white noise of the applied torque [N m].
        pose_noise: the tracker's noise [m]; poses: how many static poses are measured.
        excitation_s: the excitation's duration [s]; rate: the control rate [Hz].
    """

    mass: float = 0.2
    com: float = 0.005
    length: float = 0.005
    offset: float = math.radians(0.5)
    viscous: tuple[float, float] = (0.01, 0.05)
    coulomb: tuple[float, float] = (0.02, 0.08)
    encoder_bits: int = 12
    velocity_filter_hz: float = 200.0
    torque_noise: float = 0.01
    pose_noise: float = 5e-5
    poses: int = 60
    excitation_s: float = 10.0
    rate: float = 1000.0


@dataclass
class Plant:
    """A drawn plant: the true mechanism (friction and offsets set) and its seed."""

    mechanism: Mechanism
    seed: int


def draw_plant(nominal: Mechanism, errors: PlantErrors, seed: int) -> Plant:
    """The nominal mechanism as built (see :class:`PlantErrors`), seeded."""
    rng = np.random.default_rng([seed, 7])
    true = perturbed_geometry(nominal, errors.length, seed=int(rng.integers(2**31)))
    true = true.perturbed(errors.mass, seed=int(rng.integers(2**31)), com=errors.com)
    n = nominal.n
    true.friction = MotorFriction.checked(rng.uniform(*errors.viscous, n), rng.uniform(*errors.coulomb, n), n)
    true.encoder_offset = rng.uniform(-errors.offset, errors.offset, n)
    return Plant(true, seed)


def _step(errors: PlantErrors) -> float:
    return 2.0 * math.pi / 2**errors.encoder_bits if errors.encoder_bits else 0.0


def with_task(mech: Mechanism, name: str, task) -> Mechanism:
    """A copy of ``mech`` whose only task is ``task`` (the same model, closures, drives)."""
    return mech.with_model(mech.model, tasks={name: task})


def _run(plant: Mechanism, controller, duration: float, errors: PlantErrors, seed: int, q0=None, qd0=None):
    from ...simulation import simulate
    from ...simulation.actuators import Actuators
    from ...simulation.loop import Encoder

    encoder = Encoder(resolution=_step(errors), seed=seed + 1, velocity="differentiate",
                      velocity_filter_hz=errors.velocity_filter_hz)
    actuators = Actuators((0.0,) * plant.n, 0, errors.torque_noise, seed=seed + 2) if errors.torque_noise else None
    return simulate(plant, controller, duration, errors.rate, q0, qd0, 
                    encoder=encoder, transmission=actuators)


def excitation_log(plant: Plant, nominal: Mechanism, excitation, errors: PlantErrors):
    """Track ``excitation`` on the plant with the nominal model's joint-space controller;
    the log of encoder readings (quantized, offset) and commanded torques."""
    from ...control import TrackingController
    from ...identification.data import ExperimentLog

    true = plant.mechanism
    model = with_task(nominal, "excitation", excitation.task)
    ctrl = TrackingController(model, excitation, 400.0, 40.0, law="consistent", rate=errors.rate)
    res = _run(with_task(true, "excitation", excitation.task), ctrl, errors.excitation_s, errors, plant.seed)
    q_a = res.q[:, true.active] + true.encoder_offset
    step = _step(errors)
    if step:
        q_a = np.round(q_a / step) * step
    return ExperimentLog(res.t, q_a, res.tau_a, source=f"excitation of plant {plant.seed}")


def measured_components(mech: Mechanism) -> tuple[str, tuple[int, ...], tuple[int, ...]]:
    """The frame a tracker measures and its components: the first frame task's, else the
    last frame of the model in 3-d."""
    for t in mech.tasks.values():
        if isinstance(t, FrameTask):
            return t.frame_a, t.translation, t.rotation
    return mech.model.frames[len(mech.model.frames) - 1].name, (0, 1, 2), ()


def pose_measurements(plant: Plant, errors: PlantErrors, spread: float = 0.6):
    """K static poses of the plant around its home (tangent moves, assembled), each with its
    quantized encoder readings and a noisy measurement of the tracked frame."""
    from ...identification.data import PoseData
    from ...identification.regressor import random_configurations

    true = plant.mechanism
    frame, translation, rotation = measured_components(true)
    rng = np.random.default_rng([plant.seed, 11])
    data = true.model.createData()
    fid = true.model.getFrameId(frame)
    readings, values = [], []
    step = _step(errors)
    for q in random_configurations(true, errors.poses, rng, spread, margin=0.05):
        pin.framesForwardKinematics(true.model, data, q)
        M = data.oMf[fid]
        x = np.concatenate([M.translation[list(translation)], pin.log3(M.rotation)[list(rotation)]])
        x[: len(translation)] += rng.normal(0.0, errors.pose_noise, len(translation))
        r = q[true.active] + true.encoder_offset
        readings.append(np.round(r / step) * step if step else r)
        values.append(x)
    return PoseData(np.array(readings), np.array(values), frame, translation, rotation, noise=errors.pose_noise,
                    encoder_noise=max(step / math.sqrt(12.0), 1e-6), source=f"poses of plant {plant.seed}")


def point_task(mech: Mechanism) -> Mechanism:
    """``mech`` with a frame task: its own where its first task is one, else the measured
    frame's position (:func:`measured_components`), in the d world components it moves most
    independently in at home (the largest smallest singular value of their rows of Lambda Z).

    The tracking error that says whether a model is right is a point's [m]: a motor task's
    error depends on where the model puts each joint's zero, which a calibration may place
    differently (an offset traded for a rotation of the link's child placements) with the same
    kinematics."""
    import itertools

    first = next(iter(mech.tasks.values()))
    if isinstance(first, FrameTask):
        return mech
    frame, _, _ = measured_components(mech)
    data = mech.model.createData()
    J = pin.computeFrameJacobian(mech.model, data, mech.home, mech.model.getFrameId(frame),
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    proj = mech.projection(mech.home)
    LZ = J @ proj.Z
    d = min(proj.d, 3)
    best = max(itertools.combinations(range(3), d), key=lambda c: np.linalg.svd(LZ[list(c)], compute_uv=False)[-1])
    return with_task(mech, "point", FrameTask(frame, None, translation=tuple(best), name=f"point {frame}"))


def tracking_error(model: Mechanism, plant: Plant, errors: PlantErrors, duration: float | None = None) -> float:
    """The max task error [m] of the consistent law with ``model`` on the plant, along the
    mechanism's default motion (the paper's path for its mechanism) of its point task
    (:func:`point_task`)."""
    from ...control import TrackingController
    from ..motions import default_motion

    true = point_task(plant.mechanism)
    model = point_task(model)
    motion = default_motion(true)
    q0, qd0 = start_on_path(true, motion.trajectory, motion.q0)
    ctrl = TrackingController(model, motion.trajectory, 480.0, 45.0, law="consistent", rate=errors.rate)
    try:
        res = _run(true, ctrl, duration or 3.0, errors, plant.seed + 100, q0, qd0)
    except SimulationError:
        return float("inf")
    return float(res.metrics()["tracking_error_max_m"])


def start_on_path(mech: Mechanism, trajectory, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The consistent state whose task value and velocity are the trajectory's at t = 0 (Newton
    on the constraint manifold from ``guess``): a run that starts on its path, so that its
    error is the controller's and not the start's."""
    x_d, v_d, _ = trajectory(0.0)
    q = mech.project(guess).q
    for _ in range(30):
        st = mech.evaluate(q, np.zeros(mech.N))
        ts = st.task()
        Z = st.projection.Z
        gap = x_d - ts.x
        q = mech.project(q + Z @ np.linalg.lstsq(ts.Lambda @ Z, gap, rcond=None)[0]).q
        if float(np.linalg.norm(gap)) < 1e-13:
            break
    st = mech.evaluate(q, np.zeros(mech.N))
    Z = st.projection.Z
    qdot = Z @ np.linalg.lstsq(st.task().Lambda @ Z, v_d, rcond=None)[0]
    return q, qdot


def identification_trial(source: str, seed: int, errors: PlantErrors, excitation) -> dict[str, Any]:
    """One draw: the plant, its identification, and the three controllers' errors (a row)."""
    from ...identification.workflow import identify, torque_prediction
    from ..studies.trial import _mechanism

    start = time.perf_counter()
    row: dict[str, Any] = {"trial": seed, "seed": seed, "mechanism": source}
    try:
        nominal = _mechanism(source, ".")
        plant = draw_plant(nominal, errors, seed)
        log = excitation_log(plant, nominal, excitation, errors)
        poses = pose_measurements(plant, errors)
        t0 = time.perf_counter()
        ident = identify(nominal, log, poses)
        row["identify_s"] = time.perf_counter() - t0
        model = ident.mechanism
        for name, m in (("nominal", nominal), ("identified", model), ("true", plant.mechanism)):
            row[name] = tracking_error(m, plant, errors)
        row["torque_rms_nominal"] = float(np.sqrt(np.mean(torque_prediction(nominal, log)[2] ** 2)))
        row["torque_rms_identified"] = float(np.sqrt(np.mean(torque_prediction(model, log)[2] ** 2)))
        off_err = ident.mechanism.encoder_offset - plant.mechanism.encoder_offset
        row["offset_error_max_rad"] = float(np.max(np.abs(off_err)))
        row["status"], row["error"] = "ok", ""
    except (ProjctlError, ValueError, np.linalg.LinAlgError) as exc:
        row.update(status="failed", error=" ".join(str(exc).split())[:300])
    row["trial_wall_s"] = time.perf_counter() - start
    return row


def bootstrap_median(values: np.ndarray, level: float = 0.9, resamples: int = 2000, seed: int = 0):
    """(median, low, high): the median and its percentile-bootstrap interval at ``level``
    (:func:`projctl.apps.studies.statistics.median_interval`)."""
    from ..studies.statistics import median_interval

    iv = median_interval(values, level, resamples, seed)
    return iv.median, iv.low, iv.high


def summarize(rows: list[dict[str, Any]], level: float = 0.9) -> dict[str, Any]:
    """The study's answer: each controller's median max tracking error [m] with its bootstrap
    interval, and the paired ratios to the oracle's."""
    ok = [r for r in rows if r.get("status") == "ok"]
    out: dict[str, Any] = {"draws": len(rows), "ok": len(ok), "level": level, "unit": "m"}
    for key in ("nominal", "identified", "true"):
        med, lo, hi = bootstrap_median(np.array([r[key] for r in ok]), level)
        out[key] = {"median": med, "low": lo, "high": hi}
    for key in ("nominal", "identified"):
        ratio = np.array([r[key] / r["true"] for r in ok if r["true"] > 0])
        med, lo, hi = bootstrap_median(ratio, level)
        out[f"{key}_over_true"] = {"median": med, "low": lo, "high": hi}
    ids = np.array([r.get("identify_s", np.nan) for r in ok])
    out["identify_s_median"] = float(np.median(ids)) if ids.size else float("nan")
    out["failed"] = [{"trial": r["trial"], "error": r.get("error", "")} for r in rows if r.get("status") != "ok"]
    if 0 < len(ok) < 30:
        out["warning"] = f"{len(ok)} draws are too few for a 90 % interval of the median to be tight; run 30 or more"
    return out


def run_identification_study(out: str | Path, source: str = "aghili-slider", draws: int = 30,
                             errors: PlantErrors | None = None, workers: int | None = None,
                             scheduler: str | None = None, progress: bool = True, excitation=None) -> dict[str, Any]:
    """Run the identification study on Dask (one trial a task) and write ``OUT/trials.parquet``,
    ``OUT/summary.json`` and ``OUT/errors.png``. Returns the summary."""
    try:
        from distributed import as_completed
    except ImportError as exc:
        raise InputError("studies run on Dask, which is not installed: pip install -e '.[studies]'") from exc
    from ...identification.excitation import design_excitation
    from ...simulation.storage import write_atomic, write_text_atomic
    from ..studies.trial import _mechanism

    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise InputError(f"draws must be a positive integer, got {draws!r}")
    errors = errors or PlantErrors()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    nominal = _mechanism(source, ".")
    if excitation is None:
        excitation = design_excitation(nominal, duration=errors.excitation_s)
    excitation.write(out / "excitation.csv")
    from ..studies.runner import cluster

    rows: list[dict[str, Any]] = []
    bar = None
    with cluster(None, scheduler, workers, progress) as client:
        try:
            futures = client.map(identification_trial, [source] * draws, list(range(draws)), [errors] * draws,
                                 [excitation] * draws, pure=False)
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=draws, desc=f"study {IDENTIFICATION_STUDY}", unit="draw")
            for future in as_completed(futures):
                rows.append(future.result())
                if bar is not None:
                    bar.update()
        finally:
            if bar is not None:
                bar.close()
    rows.sort(key=lambda r: r["trial"])
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist(rows)
    write_atomic(out / "trials.parquet", lambda tmp: pq.write_table(table, tmp))
    summary = summarize(rows)
    summary.update(mechanism=source, errors=asdict(errors), excitation_condition=excitation.condition)
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2))
    _figure(rows, summary, out / "errors.png")
    return summary


def _figure(rows: list[dict[str, Any]], summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    keys = ("nominal", "identified", "true")
    for i, key in enumerate(keys):
        v = np.array([r[key] for r in ok]) * 1e3
        ax.scatter(np.full(v.size, i) + np.linspace(-0.15, 0.15, max(v.size, 1))[: v.size], v, s=10, alpha=0.6)
        s = summary[key]
        ax.errorbar([i + 0.3], [s["median"] * 1e3], yerr=[[(s["median"] - s["low"]) * 1e3],
                                                           [(s["high"] - s["median"]) * 1e3]], fmt="ks", capsize=4)
    ax.set_xticks(range(3), ["nominal model", "identified model", "true model (oracle)"])
    ax.set_yscale("log")
    ax.set_ylabel("max tracking error [mm]")
    ax.set_title(f"{summary['ok']} drawn plants; median and 90 % bootstrap interval")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    from ...simulation.storage import write_atomic

    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
