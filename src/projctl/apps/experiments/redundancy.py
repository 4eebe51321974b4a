r"""The backlash study of ``projctl backlash``: minimum norm against preload on one path.

Four runs of the mechanism's default motion at 1 kHz, on the internal plant or MuJoCo, the same
tracking controller (law "consistent", Kp = 400, Kd = 40, the estimator of (28)):

* ``min-norm``: the minimum-norm torque (15), within the limits;
* ``preload``: the ``preload`` allocation with the sign schedule of
  :func:`~projctl.simulation.backlash.plan_preload`, floor = the band;
* both again with a backlash :class:`~projctl.simulation.backlash.DeadZone` of the same band
  in the plant's transmission, which the controller does not know of.

Measured per run: the zero crossings and the time inside the band of each motor, the torque
cost (the mean of ||tau_a||^2 [N^2 m^2]), and the tracking error.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...control import TrackingController  # noqa: E402
from ...core.validation import as_number  # noqa: E402
from ...errors import InputError  # noqa: E402
from ...model.mechanism import Mechanism  # noqa: E402
from ...simulation import Results, simulate  # noqa: E402
from ...simulation.backlash import DeadZone, PreloadPlan, plan_preload, time_in_band, zero_crossings  # noqa: E402
from ...simulation.storage import prepare_folder, write_text_atomic  # noqa: E402
from ..motions import default_motion  # noqa: E402
from .figures import save_figure  # noqa: E402

KP, KD = 400.0, 40.0
FILES = ("backlash.json", "backlash_torques.png", "backlash_tracking.png")
"""Every file :func:`backlash_study` writes."""


@dataclass
class BacklashStudy:
    """What :func:`backlash_study` measured.

    Attributes:
        mechanism, band [N m], torque_limit [N m] (per motor), duration [s].
        limit_source: "mechanism", "given", or "twice the minimum-norm peak".
        plan: the sign schedule of the preload runs.
        metrics: by run name, the measures of the module docstring.
        runs: by run name, the Results.
    """

    mechanism: str
    band: float
    torque_limit: list[float]
    limit_source: str
    duration: float
    plan: PreloadPlan
    plant: str = "internal"
    metrics: dict[str, dict] = field(default_factory=dict)
    runs: dict[str, Results] = field(default_factory=dict)


def _measures(res: Results, band: float, dt: float) -> dict:
    tau = res.tau_a
    err = np.linalg.norm(res.x - res.x_d, axis=1)
    return {
        "zero_crossings": zero_crossings(tau).tolist(),
        "time_in_band_s": time_in_band(tau, band, dt).tolist(),
        "torque_cost_Nm2": float(np.mean(np.sum(tau**2, axis=1))),
        "tracking_error_max": float(err.max()),
        "tracking_error_rms": float(np.sqrt(np.mean(err**2))),
        "preload_unmet_steps": int(np.count_nonzero(res.status == "preload-unmet")),
    }


def backlash_study(mech: Mechanism, band: float, duration: float | None = None, torque_limit=None,
                   rate: float = 1000.0, trajectory=None, plant: str = "internal",
                   progress: bool = False) -> BacklashStudy:
    """Run the four runs of the module docstring on ``mech``'s default motion.

    Args:
        band: the backlash band's half-width [N m] (the preload floor and the dead zone).
        duration: [s]; None: the motion's own length (the last waypoint), else 3 s.
        torque_limit: [N m]; None: the mechanism's, else twice each motor's minimum-norm peak.
        trajectory: the path (a Trajectory), started from the home pose at rest; None: the
            mechanism's default motion.
        plant: "internal" or "mujoco" (the plan is made from the run on that plant).
        progress: a progress bar over the runs and the plan.
    """
    band = as_number("band", band, positive=True)
    if mech.n <= mech.projection(mech.home).d:
        raise InputError(f"{mech.name!r} has no actuation redundancy (n = {mech.n} motors, d = "
                         f"{mech.projection(mech.home).d}): preload needs more motors than degrees of freedom")
    motion = default_motion(mech)
    if trajectory is not None:
        motion = motion._replace(trajectory=trajectory, q0=mech.home.copy(), qdot0=np.zeros(mech.N))
    if duration is None:
        durations = getattr(motion.trajectory, "durations", None)
        duration = float(np.sum(durations)) + 0.5 if durations is not None else 3.0
    duration = as_number("duration", duration, positive=True)
    dt = 1.0 / rate

    def controller(allocation: str, limit, preload=None) -> TrackingController:
        return TrackingController(mech, motion.trajectory, Kp=KP, Kd=KD, allocation=allocation, torque_limit=limit,
                                  preload=preload, rate=rate)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=6, desc=f"backlash {mech.name}", unit="step", leave=False)

    def run(ctrl: TrackingController, transmission=None) -> Results:
        out = simulate(mech, ctrl, duration, rate, motion.q0, motion.qdot0, plant=plant, transmission=transmission)
        if bar is not None:
            bar.update()
        return out

    # The plan reads the motion of the law, the unclipped minimum-norm run: a limit that clips
    # would plan the preload on another motion than the one it is meant for.
    free = run(controller("min-norm", None))
    if torque_limit is not None:
        limit, source = torque_limit, "given"
    elif mech.torque_limit is not None:
        limit, source = mech.torque_limit, "mechanism"
    else:
        limit, source = 2.0 * np.abs(free.tau_a).max(axis=0), "twice the minimum-norm peak"
    base = controller("min-norm", limit)
    runs = {"min-norm": run(base)}
    plan = plan_preload(base, free, band)
    if bar is not None:
        bar.update()
    pre = controller("preload", limit, plan.schedule)
    runs["preload"] = run(pre)
    dead = DeadZone(band)
    runs["min-norm, backlash"] = run(controller("min-norm", limit), dead)
    runs["preload, backlash"] = run(controller("preload", limit, plan.schedule), dead)
    if bar is not None:
        bar.close()
    assert base.torque_limit is not None  # set above
    study = BacklashStudy(mech.name, band, base.torque_limit.tolist(), source, duration, plan, plant)
    study.runs = runs
    study.metrics = {name: _measures(res, band, dt) for name, res in runs.items()}
    return study


def to_json(study: BacklashStudy) -> dict:
    """The study as plain data (what ``backlash.json`` holds)."""
    p = study.plan
    return {
        "mechanism": study.mechanism, "band_Nm": study.band, "torque_limit_Nm": study.torque_limit,
        "torque_limit_source": study.limit_source, "duration_s": study.duration, "plant": study.plant,
        "plan": {"starts_s": list(p.schedule.starts), "signs": p.schedule.signs.tolist(),
                 "feasible_fraction": p.feasible_fraction, "planned_crossings": p.crossings.tolist(),
                 "backlash_free": p.backlash_free, "search": p.search},
        "runs": study.metrics,
    }


def _verdict(study: BacklashStudy) -> str:
    """Whether the path is backlash-free, in words, with the preloaded run's unmet steps."""
    unmet = int(np.count_nonzero(study.runs["preload"].status == "preload-unmet")) if "preload" in study.runs else 0
    steps = len(study.runs["preload"]) if "preload" in study.runs else 0
    if study.plan.backlash_free and unmet == 0:
        return "verdict: the path is backlash-free: every motor keeps its side and its floor at every step"
    return (f"verdict: the path is NOT backlash-free: the planned pattern cannot keep every floor at "
            f"{100 * (1 - study.plan.feasible_fraction):.1f} % of the sampled steps, and the preloaded run missed a "
            f"floor at {unmet} of its {steps} steps (status preload-unmet); widen the limits or lower the floor")


def summary(study: BacklashStudy) -> str:
    """A table of the study, for the terminal."""
    lines = [f"{study.mechanism} on the {study.plant} plant: band ±{study.band:g} N m, limits "
             f"{np.round(study.torque_limit, 3).tolist()} N m ({study.limit_source}), {study.duration:g} s",
             f"plan: {len(study.plan.schedule.preloads)} sign pattern(s), feasible at "
             f"{100 * study.plan.feasible_fraction:.1f} % of the sampled steps, planned crossings "
             f"{study.plan.crossings.tolist()}" + (" (backlash-free)" if study.plan.backlash_free else ""),
             _verdict(study),
             f"{'run':22s} {'crossings':>16s} {'in band [s]':>26s} {'cost [N²m²]':>12s} {'err max':>10s}"]
    for name, m in study.metrics.items():
        lines.append(f"{name:22s} {str(m['zero_crossings']):>16s} {str(np.round(m['time_in_band_s'], 3).tolist()):>26s}"
                     f" {m['torque_cost_Nm2']:12.4g} {m['tracking_error_max']:10.3g}")
    return "\n".join(lines)


def figures(study: BacklashStudy, out: Path) -> list[Path]:
    """The motor torques under both allocations with the band shaded, and the tracking error with
    and without the dead zone."""
    paths = []
    a, b = study.runs["min-norm"], study.runs["preload"]
    n = a.tau_a.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.axhspan(-study.band, study.band, color="tab:red", alpha=0.15, lw=0,
                   label=f"backlash band ±{study.band:g} N m" if i == 0 else None)
        ax.plot(a.t, a.tau_a[:, i], color="tab:blue", lw=1.1, label="minimum norm (15)" if i == 0 else None)
        ax.plot(b.t, b.tau_a[:, i], color="tab:green", lw=1.1, label="preload" if i == 0 else None)
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.set_ylabel(f"motor {i + 1} [N m]")
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[0, 0].set_title(f"{study.mechanism}: motor torques, minimum norm against preload")
    axes[-1, 0].set_xlabel("t [s]")
    paths.append(save_figure(fig, out / "backlash_torques.png"))
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for name, style in (("min-norm", "tab:blue"), ("preload", "tab:green")):
        for suffix, ls in (("", "-"), (", backlash", "--")):
            res = study.runs[name + suffix]
            ax.semilogy(res.t, np.maximum(np.linalg.norm(res.x - res.x_d, axis=1), 1e-12), color=style, ls=ls,
                        lw=1.0, label=name + (" with the dead zone" if suffix else ""))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||x - x_d|| [m, rad]")
    ax.set_title("tracking error, without and with the backlash dead zone in the plant")
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, out / "backlash_tracking.png"))
    return paths


def write_study(study: BacklashStudy, out: str | Path) -> list[Path]:
    """Write ``backlash.json`` and the two figures into the folder ``out``."""
    with prepare_folder(out, FILES) as folder:  # (held while it writes)
        paths = [write_text_atomic(folder / "backlash.json", json.dumps(to_json(study), indent=2))]
        return paths + figures(study, folder.path)
