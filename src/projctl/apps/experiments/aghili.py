r"""Reproduction of the paper's experiment (section VI) on the reconstruction of docs/reproduction.md.

Runs (all on the internal constrained plant at 1 kHz, zero-order hold, RK4):

* ``paper``: law="paper" (eq. (18) as printed), minimum-norm allocation (15);
* ``consistent``: law="consistent" (docs/theory.md), minimum-norm allocation;
* ``bounded``: law="consistent", bounded allocation (16) with the 3.2 N m limit;
* ``estimator``: law="consistent", controller sees only q_a, q_a_dot, passive estimate
  (28) started 5 degrees off;
* ``setpoint``: the regulator (23)/(27) from the home pose, at rest, to x = (-0.10, 0.12) m.

In all runs but ``estimator`` the estimator starts from the true q_p(0).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...control import SetpointController, TrackingController
from ...control.baselines import unprojected_torque
from ...mechanisms import aghili_slider
from ...core.validation import as_number
from ...simulation import Results, simulate
from ...simulation.storage import prepare_folder, write_text_atomic
from .paper import (ESTIMATOR_OFFSET, KD, KP, SETPOINT, SETPOINT_KD, SETPOINT_KP, SETTLE_THRESHOLD, TORQUE_LIMIT,
                    desired_path)

@dataclass
class Run:
    name: str
    results: Results
    controller: object
    metrics: dict


def run_one(name: str, duration: float, rate: float, progress: bool, plant: str = "internal") -> Run:
    mech = aghili_slider.build()
    q0, qd0 = mech.initial_state()
    qhat_p0 = None
    ctrl: TrackingController | SetpointController
    if name == "setpoint":
        ctrl = SetpointController(mech, SETPOINT, Kp=SETPOINT_KP, Kd=SETPOINT_KD, rate=rate)
        qd0 = np.zeros(mech.N)
    else:
        bounded = name == "bounded"
        ctrl = TrackingController(mech, desired_path(), KP, KD, law="paper" if name == "paper" else "consistent",
                                  rate=rate, allocation="bounded" if bounded else "min-norm",
                                  torque_limit=TORQUE_LIMIT if bounded else None)
        if name == "estimator":
            qhat_p0 = q0[mech.passive] + ESTIMATOR_OFFSET
    res = simulate(mech, ctrl, duration, rate, q0, qd0, plant=plant, qhat_p0=qhat_p0, progress=progress)
    m = res.metrics()
    out = {
        "tracking_error_rms_m": m["tracking_error_rms_m"],
        "tracking_error_max_m": m["tracking_error_max_m"],
        "constraint_violation_max": m["constraint_violation_max"],
        "torque_peak_Nm": m["effort_peak"],  # the slider's motors are revolute: [N m]
        "torque_norm_rms_Nm": m["effort_norm_rms"],
        "passive_estimate_error_final_rad": m["passive_estimate_error_final_rad"],
        "wall_time_s": m["wall_time_s"],
    }
    if isinstance(ctrl, TrackingController) and name in ("paper", "consistent"):
        unproj = unprojected_torques(res, ctrl)
        out["unprojected_torque_norm_rms_Nm"] = float(np.sqrt(np.mean(np.sum(unproj**2, axis=1))))
        res.meta["unprojected_tau"] = unproj
    if name == "bounded":
        out["torque_limit_Nm"] = TORQUE_LIMIT
        out["limit_violation_max_Nm"] = float(max(0.0, np.abs(res.tau_a).max() - TORQUE_LIMIT))
        out["clipped_steps"] = m["clipped_steps"]
    if name == "estimator":
        out["passive_estimate_settle_s"] = res.settle_time(res.estimate_error, SETTLE_THRESHOLD)
        out["passive_estimate_error_max_after_settle_rad"] = float(
            res.estimate_error[res.t >= out["passive_estimate_settle_s"]].max())
    if name == "setpoint":
        out["final_error_m"] = m["tracking_error_final_m"]
        out["setpoint_m"] = list(SETPOINT)
        for k in ("tracking_error_rms_m", "tracking_error_max_m"):
            out.pop(k)
    return Run(name, res, ctrl, out)


def unprojected_torques(res: Results, ctrl: TrackingController) -> np.ndarray:
    """The "unprojected" torque (docs/reproduction.md) [N m] along the logged motion, (K, n)."""
    mech = ctrl.mechanism
    taus = np.zeros_like(res.tau_a)
    for i, (t, q, qdot) in enumerate(zip(res.t, res.q, res.qdot)):
        st = mech.evaluate(q, qdot)
        qdd = ctrl.torque(t, q, qdot).qdd
        taus[i] = unprojected_torque(st, st.M @ qdd + st.h)
    return taus


RUNS = ("paper", "consistent", "bounded", "estimator", "setpoint")


def reproduce(out: str | Path = "results/aghili-slider", duration: float = 3.0, rate: float = 1000.0,
              progress: bool = True, figures: bool = True, animation: bool = True,
              plant: str = "internal") -> dict:
    """Run every run, write DIR/metrics.json, the logs, the figures and the animation.

    Returns the metrics dict (as written to metrics.json).
    """
    from .figures import FIGURES

    duration = as_number("duration", duration, positive=True)  # before the previous results are cleared
    rate = as_number("rate", rate, positive=True)
    # A folder never mixes two reproductions: the previous one's files go first.
    out = prepare_folder(out, [*(f"{name}.npz" for name in RUNS), *(f"{name}.html" for name in RUNS), *FIGURES,
                               "metrics.json", "index.html"])
    try:  # (the folder is held for the run: released at its end, whatever happens)
        start = time.perf_counter()
        runs: dict[str, Run] = {}
        iterator = RUNS
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(RUNS, desc="reproduce", unit="run")
            iterator = bar
        for name in iterator:
            if bar is not None:
                bar.set_postfix_str(name)
            runs[name] = run_one(name, duration, rate, False, plant)
            runs[name].results.save_npz(out / f"{name}.npz")
        metrics = {
            "mechanism": "aghili-slider",
            "plant": plant,
            "duration_s": duration,
            "rate_Hz": rate,
            "runs": {name: r.metrics for name, r in runs.items()},
        }
        if figures:
            from . import figures as figs

            figs.write_all(runs, out, duration, animation=animation)
        metrics["wall_time_s"] = time.perf_counter() - start
        write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
        return metrics
    finally:
        out.release()


def summary_table(metrics: dict) -> str:
    """The terminal summary of a reproduction."""
    rows = [f"{'run':<11} {'rms err [mm]':>12} {'max err [mm]':>12} {'|phi| max':>10} {'peak tau [N m]':>22} "
            f"{'rms |tau|':>9} {'other':>s}"]
    for name, m in metrics["runs"].items():
        rms = f"{m['tracking_error_rms_m'] * 1e3:12.4f}" if "tracking_error_rms_m" in m else f"{'-':>12}"
        mx = f"{m['tracking_error_max_m'] * 1e3:12.4f}" if "tracking_error_max_m" in m else f"{'-':>12}"
        peak = " ".join(f"{v:5.2f}" for v in m["torque_peak_Nm"])
        other = []
        if "unprojected_torque_norm_rms_Nm" in m:
            other.append(f"unprojected rms |tau| {m['unprojected_torque_norm_rms_Nm']:.3f} N m")
        if "limit_violation_max_Nm" in m:
            other.append(f"limit {m['torque_limit_Nm']} N m, violation {m['limit_violation_max_Nm']:.1e}")
        if "passive_estimate_settle_s" in m:
            other.append(f"estimate < 1e-4 rad after {m['passive_estimate_settle_s']:.3f} s, "
                         f"final {m['passive_estimate_error_final_rad']:.1e} rad")
        if "final_error_m" in m:
            other.append(f"final error {m['final_error_m'] * 1e3:.3f} mm")
        rows.append(f"{name:<11} {rms} {mx} {m['constraint_violation_max']:>10.1e} {peak:>22} "
                    f"{m['torque_norm_rms_Nm']:>9.3f} {'; '.join(other)}")
    rows.append(f"wall time {metrics['wall_time_s']:.1f} s")
    return "\n".join(rows)
