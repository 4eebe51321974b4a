r"""One trial of a study: a closed-loop run under the trial's drawn conditions, and its row.

What each parameter does (:data:`.spec.PARAMETERS`):

* the controller's model: ``mass_error`` and ``com_error`` perturb a copy of the mechanism
  (:meth:`projctl.model.mechanism.Mechanism.perturbed`), ``geometry_error`` rebuilds a
  built-in with its links' lengths perturbed; the plant keeps the true one;
* the plant: ``viscous`` and ``coulomb`` joint friction (:class:`~projctl.simulation.plant.PlantSettings`,
  or MuJoCo's joint damping and frictionloss), and on MuJoCo the joints' ``armature``;
* the drives: ``torque_constant_error``, ``torque_noise`` and ``delay``
  (:class:`~projctl.simulation.actuators.Actuators`);
* the sensors: ``encoder_bits`` (resolution 2 pi / 2^bits), ``encoder_noise``, the plant's
  encoder zero offsets ``encoder_offset`` (per motor, unknown to the controller), and velocities
  differentiated from the quantized positions through a first-order filter of
  ``velocity_filter_hz`` (default 200 Hz) unless the study declares ``velocity: measured``
  (:class:`~projctl.simulation.loop.Encoder`);
* the loop: ``rate``, ``torque_limit``, the initial error of the passive estimate
  ``estimator_error`` (per joint, normal), the estimator's rate ``estimator_rate``, and the
  gains ``kp``, ``kd``.

A trial's row: its parameters and seed, the gains, every per-body and per-motor draw
(:data:`DRAWN`), the projctl version and the worker, the metrics of
:meth:`projctl.simulation.Results.metrics`,
and a status: "ok", "diverged", "clipped" (a limit clipped some step), "near-singular", "runaway", or
"failed" (the trial could not be set up; the reason in ``error``).
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_FILTER_HZ = 200.0
"""The drive's velocity filter when a study differentiates positions and names no cutoff [Hz]."""
DEFAULT_KP, DEFAULT_KD = 480.0, 45.0


_CACHE = threading.local()


def _mechanism(source: str, folder: str):
    """The study's mechanism, built once per worker thread: a mechanism's compiled evaluator
    keeps work buffers, so two threads of one worker must not share it."""
    from ... import mechanisms
    from ...model.files import load_robot

    cache = getattr(_CACHE, "mechanisms", None)
    if cache is None:
        cache = _CACHE.mechanisms = {}
    key = (source, folder)
    if key not in cache:
        if source in mechanisms.names():
            cache[key] = mechanisms.load(source)
        else:
            path = Path(source)
            cache[key] = load_robot(path if path.is_absolute() else Path(folder) / path)
    return cache[key]


def _geometry_error(source: str, mech, relative: float, rng: np.random.Generator, record: dict):
    """The built-in rebuilt with every link length of its parameters scaled by 1 + e, e drawn
    uniformly within +-relative (the controller's model; the plant keeps the true one)."""
    import dataclasses

    from ... import mechanisms
    from ...errors import InputError
    from ...mechanisms.planar import Link

    params = mech.params
    if source not in mechanisms.names() or params is None or not dataclasses.is_dataclass(params):
        raise InputError("geometry_error needs a built-in mechanism whose parameters have links")

    factors: list[float] = []

    def scaled(link: Link) -> Link:
        factors.append(float(1.0 + relative * rng.uniform(-1.0, 1.0)))
        return dataclasses.replace(link, length=link.length * factors[-1])

    changes: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if isinstance(value, Link):
            changes[f.name] = scaled(value)
        elif isinstance(value, tuple) and value and all(isinstance(v, Link) for v in value):
            changes[f.name] = tuple(scaled(v) for v in value)
    if not changes:
        raise InputError(f"geometry_error: the parameters of {source!r} have no links to perturb")
    record["length_factor"] = factors
    return mechanisms.load(source, dataclasses.replace(params, **changes))  # type: ignore[type-var]


def _motion(mech, motion: str):
    from ..motions import default_motion

    if motion == "paper" and mech.name == "aghili-slider":
        from ..experiments.paper import desired_path

        q0, qd0 = mech.initial_state()
        return desired_path(), q0, qd0
    m = default_motion(mech)
    return m.trajectory, m.q0, m.qdot0


def run_trial(spec, trial: dict[str, Any]) -> dict[str, Any]:
    """Run one trial of ``spec`` (a :class:`.spec.StudySpec`); the row, never an exception."""
    return _run(spec, trial)[1]


def rerun_trial(spec, number: int, out: str | Path):
    """Trial ``number`` of ``spec`` again, the same draws (its seed), with its log written to the
    folder ``out`` (``log.npz``, ``log.csv``, ``metrics.json``: a run folder ``projctl view``
    reads). Returns (the Results, or None where it could not be set up; the row)."""
    import json

    from ...errors import InputError
    from ...simulation.storage import prepare_folder, write_text_atomic

    trials = spec.trials()
    if isinstance(number, bool) or not isinstance(number, int) or not 0 <= number < len(trials):
        raise InputError(f"--trial must be a trial's number, 0 to {len(trials) - 1}, got {number!r}")
    res, row = _run(spec, trials[number])
    if res is None:
        raise InputError(f"trial {number} could not run: {row['error']}")
    from ... import mechanisms

    controller = next(c for c in spec.controllers if c.name == row["controller"])
    source = spec.mechanism if spec.mechanism in mechanisms.names() else str(
        (Path(spec.folder) / spec.mechanism).resolve())
    metrics = {**res.metrics(), "mechanism": res.mechanism, "source": source, "study": spec.name,
               "trial": number, "status": row["status"], "controller": controller.name, "law": controller.law,
               "allocation": controller.allocation, "effort_limit": row.get("torque_limit")}
    with prepare_folder(out, ["log.npz", "log.csv", "metrics.json", "replay.html"]) as folder:
        res.save_npz(folder / "log.npz")
        res.save_csv(folder / "log.csv")
        write_text_atomic(folder / "metrics.json", json.dumps(metrics, indent=2))
    return res, row


def _run(spec, trial: dict[str, Any]):
    """(the Results or None, the row) of one trial."""
    from ...control import TrackingController
    from ...errors import InputError, ProjctlError, SimulationError
    from ...simulation import simulate
    from ...simulation.actuators import Actuators
    from ...simulation.loop import Encoder
    from ...simulation.plant import PlantSettings

    row = dict(trial)
    row.update(_provenance())
    start = time.perf_counter()
    drawn: dict[str, list[float]] = {}
    res: Any = None
    try:
        mech = _mechanism(spec.mechanism, spec.folder)
        controller_spec = next(c for c in spec.controllers if c.name == trial["controller"])
        seed = int(trial["seed"])
        # One independent stream per kind of draw: the link lengths, the masses and offsets, the
        # torque constants, the estimate's offsets, the encoder offsets, the encoders' noise and
        # the drives' noise. (A shared stream made, e.g., the first mass factor and the first
        # length factor the same uniform draw: correlated factors, confounded sensitivities.)
        streams = np.random.SeedSequence(seed).spawn(7)
        geometry_rng, constant_rng, estimate_rng, offset_rng = (np.random.default_rng(streams[i]) for i in (0, 2, 3, 4))

        def child_seed(i: int) -> int:
            return int(streams[i].generate_state(1)[0])

        model = mech
        if trial.get("geometry_error"):
            model = _geometry_error(spec.mechanism, mech, float(trial["geometry_error"]), geometry_rng, drawn)
        if trial["mass_error"] or trial["com_error"]:
            model = model.perturbed(float(trial["mass_error"]), seed=child_seed(1), com=float(trial["com_error"]),
                                    record=drawn)
        traj, q0, qd0 = _motion(mech, spec.motion)
        rate = float(trial.get("rate", spec.rate))
        limit = trial.get("torque_limit")
        row["kp"], row["kd"] = float(trial.get("kp", DEFAULT_KP)), float(trial.get("kd", DEFAULT_KD))
        estimator = None
        if trial.get("estimator_rate") is not None:
            from ...control import PassiveJointEstimator

            estimator = PassiveJointEstimator(model, "dynamic", rate=float(trial["estimator_rate"]), dt=1.0 / rate)
        ctrl = TrackingController(model, traj, row["kp"], row["kd"], law=controller_spec.law, estimator=estimator,
                                  allocation=controller_spec.allocation if limit is not None else "min-norm",
                                  torque_limit=limit, form=controller_spec.form, rate=rate)
        bits = int(trial["encoder_bits"])
        encoder = None
        velocity = trial.get("velocity", spec.velocity)
        if bits or trial["encoder_noise"] or velocity == "differentiate":
            encoder = Encoder(resolution=2.0 * math.pi / 2**bits if bits else 0.0, noise=float(trial["encoder_noise"]),
                              seed=child_seed(5), velocity=velocity,
                              velocity_filter_hz=float(trial["velocity_filter_hz"]) or DEFAULT_FILTER_HZ)
        kappa = float(trial["torque_constant_error"])
        actuators = None
        if kappa or trial["torque_noise"] or trial["delay"]:
            errors = kappa * constant_rng.uniform(-1.0, 1.0, mech.n)
            drawn["torque_constant_factor"] = [float(1.0 + e) for e in errors]
            actuators = Actuators(tuple(errors), int(trial["delay"]), float(trial["torque_noise"]), seed=child_seed(6))
        settings = PlantSettings(viscous=float(trial["viscous"]), coulomb=float(trial["coulomb"]))
        qhat_p0 = None
        if trial["estimator_error"]:
            offsets = estimate_rng.normal(0.0, float(trial["estimator_error"]), mech.m)
            drawn["estimator_offset_rad"] = [float(v) for v in offsets]
            qhat_p0 = q0[mech.passive] + offsets
        plant: Any = "internal"
        mjcf_settings = None
        if spec.plant == "mujoco":
            from ...simulation.mjcf import MjcfSettings

            plant = "mujoco"
            mjcf_settings = MjcfSettings(joint_damping=float(trial["viscous"]),
                                         joint_frictionloss=float(trial["coulomb"]),
                                         joint_armature=float(trial["armature"]))
        plant_mech = mech
        if trial.get("encoder_offset"):
            offsets = float(trial["encoder_offset"]) * offset_rng.uniform(-1.0, 1.0, mech.n)
            drawn["encoder_offset_rad"] = [float(v) for v in offsets]
            plant_mech = mech.with_model(mech.model)
            plant_mech.encoder_offset = offsets
        try:
            res = simulate(plant_mech, ctrl, spec.duration, rate, q0, qd0, plant=plant, settings=settings,
                           mjcf_settings=mjcf_settings, encoder=encoder, qhat_p0=qhat_p0, transmission=actuators)
            status = "ok"
        except SimulationError as exc:
            res, status = getattr(exc, "results", None), "diverged"
        metrics = res.metrics() if res is not None and len(res) else {}
        if status == "ok":
            statuses = set(np.asarray(res.status).astype(str).tolist())
            status = next((s for s in ("clipped", "near-singular", "runaway") if s in statuses), "ok")
        if status != "diverged" and "tracking_error_max_m" not in metrics:
            raise InputError(f"a study compares the task's position error [m], and the task of {res.mechanism!r} "
                             "has no position rows: give the robot file a frame task (docs/robot-files.md)")
        for key, value in metrics.items():
            if isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
                row[f"{key}_max"] = float(max(value)) if value else float("nan")
            elif isinstance(value, (int, float)):
                row[key] = float(value)
        row["status"], row["error"] = status, ""
    except (ProjctlError, ValueError) as exc:
        row["status"], row["error"] = "failed", " ".join(str(exc).split())[:300]
    for key in DRAWN:  # every row has every column (a list, empty where nothing was drawn)
        row[key] = drawn.get(key, [])
    row["trial_wall_s"] = time.perf_counter() - start
    return (res if res is not None and len(res) else None), row


DRAWN = ("mass_factor", "com_offset_m", "length_factor", "torque_constant_factor", "estimator_offset_rad",
         "encoder_offset_rad")
"""The per-body, per-link and per-motor draws a row stores, as lists: each body's mass
factor and centre-of-mass offset (x, y, z per body) of the controller's model, each link's
length factor, each motor's torque-constant factor, the passive estimate's initial offset
per joint, and each motor encoder's zero offset in the plant."""


@functools.lru_cache(maxsize=1)
def _version() -> str:
    """The installed projctl's version (read from its metadata once per process)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("projctl")
    except PackageNotFoundError:  # pragma: no cover (a source tree without metadata)
        return "unknown"


def _provenance() -> dict[str, str]:
    """Where a row was computed: the projctl version and the worker (Dask's name, or the
    host and process)."""
    import os
    import socket

    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        from distributed import get_worker

        worker = str(get_worker().name)
    except (ImportError, ValueError):
        pass
    return {"projctl_version": _version(), "worker": worker}


def run_batch(spec, trials: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Run a batch of trials (a Dask task) and return their rows. The controllers' warnings
    (a near-singular step, once per run) are held back: each row's status records them."""
    log = logging.getLogger("projctl")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        return [run_trial(spec, t) for t in trials]
    finally:
        log.setLevel(level)
