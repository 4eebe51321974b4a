r"""``projctl excite`` and ``projctl identify``: the identification workflow from the command line.

``identify`` writes into its output folder:

* ``robot/``: the identified robot folder (``robot.urdf``, ``robot.yaml``), which
  ``load_robot``, ``check``, ``simulate`` and ``export`` read;
* ``report.json``: every parameter, nominal -> identified +- sigma, with its unit; the
  identifiability (singular values, what is not identifiable); the residuals; the
  validation on a second log where one is given;
* ``report.md``: the same as tables;
* ``torques.png``: measured against predicted motor torques [N m] and the residuals,
  nominal and identified models, on the validation log (else on the identification log).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..identification.data import read_log, read_poses
from ..identification.robotfile import write_robot
from ..identification.workflow import Identification, identify, torque_prediction
from ..model.mechanism import Mechanism
from ..simulation.storage import write_atomic, write_text_atomic


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(float(x)) else None


def report(nominal: Mechanism, ident: Identification, validation: dict | None) -> dict:
    """The report's content (see the module docstring)."""
    out: dict = {"mechanism": nominal.name, "motors": nominal.active_names}
    kin = ident.kinematic
    if kin is not None:
        out["kinematic"] = {
            "parameters": kin.table(),
            "identified": int(kin.identified.sum()), "candidates": len(kin.names),
            "not_identifiable": [kin.names[i] for i in np.flatnonzero(~kin.identified)],
            "unidentifiable_combinations": [[{"parameter": nm, "coefficient": c} for nm, c in combo]
                                            for combo in kin.unidentifiable[:20]],
            "singular_values": [float(s) for s in kin.singular_values],
            "measurement_rms_before_m": kin.rms_before, "measurement_rms_after_m": kin.rms_after,
            "iterations": kin.iterations, "converged": kin.converged,
        }
    dyn = ident.dynamic
    out["dynamic"] = {
        "parameters": [{k: (_finite(v) if isinstance(v, float) else v) for k, v in row.items()} for row in dyn.table()],
        "base_expressions": dyn.base.expressions(),
        "never_identifiable": dyn.base.unidentifiable(),
        "condition_number": dyn.condition, "samples": dyn.samples,
        "torque_rms_N_m": [float(x) for x in dyn.rms],
        "friction": {"viscous_N_m_s_per_rad": dyn.friction.viscous.tolist(),
                     "coulomb_N_m": dyn.friction.coulomb.tolist()},
    }
    if dyn.mechanism.torque_constant is not None:
        out["dynamic"]["torque_constants_N_m_per_A"] = [float(k) for k in dyn.mechanism.torque_constant]
    if validation is not None:
        out["validation"] = validation
    return out


def _markdown(rep: dict) -> str:
    lines = [f"# Identification of {rep['mechanism']}", ""]
    kin = rep.get("kinematic")
    if kin:
        lines += ["## Kinematic calibration", "",
                  f"{kin['identified']} of {kin['candidates']} geometric parameters and offsets are identifiable from "
                  f"the poses; the others keep their nominal values. Measurement rms "
                  f"{kin['measurement_rms_before_m'] * 1e3:.4g} mm (nominal) -> {kin['measurement_rms_after_m'] * 1e3:.4g} "
                  "mm (calibrated).", "", "| parameter | nominal | identified | sigma | unit |", "|---|---|---|---|---|"]
        for r in kin["parameters"]:
            lines.append(f"| {r['parameter']} | {r['nominal']:.6g} | {r['identified']:.6g} | {r['sigma']:.2g} | "
                         f"{r['unit']} |")
        lines.append("")
    dyn = rep["dynamic"]
    lines += ["## Dynamic identification", "",
              f"{len(dyn['base_expressions'])} base parameters, condition number {dyn['condition_number']:.3g}, "
              f"{dyn['samples']} samples; torque rms per motor "
              + ", ".join(f"{x:.3g}" for x in dyn["torque_rms_N_m"]) + " N m.", "",
              "| parameter | nominal | identified (consistent) | least squares | sigma | sigma [%] | unit |",
              "|---|---|---|---|---|---|---|"]
    for r in dyn["parameters"]:
        lines.append(f"| {r['parameter']} | {r['nominal']:.5g} | {r['identified']:.5g} | {r['least_squares']:.5g} | "
                     f"{r['sigma']:.2g} | {r['relative_sigma_percent'] or float('nan'):.2g} | {r['unit']} |")
    val = rep.get("validation")
    if val:
        lines += ["", "## Validation", "", f"On {val['log']}: torque prediction rms per motor [N m]", "",
                  "| model | " + " | ".join(rep["motors"]) + " |", "|---" * (len(rep["motors"]) + 1) + "|"]
        for key in ("nominal", "identified"):
            lines.append(f"| {key} | " + " | ".join(f"{x:.4g}" for x in val[f"{key}_rms_N_m"]) + " |")
    return "\n".join(lines) + "\n"


def _figure(nominal: Mechanism, identified: Mechanism, log, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measured, pred_nom, _, t = torque_prediction(nominal, log)
    _, pred_id, _, _ = torque_prediction(identified, log)
    n = measured.shape[1]
    fig, axes = plt.subplots(n, 2, figsize=(11.0, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for i in range(n):
        ax, res = axes[i, 0], axes[i, 1]
        ax.plot(t, measured[:, i], "k", lw=1.0, label="measured")
        ax.plot(t, pred_nom[:, i], "C3", lw=0.8, label="nominal model")
        ax.plot(t, pred_id[:, i], "C0--", lw=0.8, label="identified model")
        ax.set_ylabel(f"{nominal.active_names[i]} [N m]")
        res.plot(t, measured[:, i] - pred_nom[:, i], "C3", lw=0.8, label="nominal model")
        res.plot(t, measured[:, i] - pred_id[:, i], "C0", lw=0.8, label="identified model")
        res.set_ylabel(f"residual {nominal.active_names[i]} [N m]")
        for a in (ax, res):
            a.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(title, fontsize=9)
    axes[0, 1].set_title("measured - predicted", fontsize=9)
    for a in axes[-1]:
        a.set_xlabel("t [s] (filtered, decimated)")
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def run_identify(mech: Mechanism, data: str, poses: str | None, out: str | Path, *, frame: str | None = None,
                 pose_noise: float | None = None, encoder_noise: float | None = None, validate: str | None = None,
                 cutoff_hz: float | None = None) -> tuple[Identification, dict]:
    """Read the files, identify, write the folder (see the module docstring); (result, report)."""
    log = read_log(data, mech)
    pose_data = read_poses(poses, mech, frame, pose_noise, encoder_noise) if poses else None
    ident = identify(mech, log, pose_data, cutoff_hz=cutoff_hz)
    validation = None
    check_log = log
    if validate:
        check_log = read_log(validate, mech)
        rms_nom = torque_prediction(mech, check_log, cutoff_hz)[2]
        rms_id = torque_prediction(ident.mechanism, check_log, cutoff_hz)[2]
        validation = {"log": str(validate), "nominal_rms_N_m": rms_nom.tolist(), "identified_rms_N_m": rms_id.tolist()}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_robot(ident.mechanism, out / "robot", header=f"identified by projctl identify from {data}"
                + (f" and {poses}" if poses else ""))
    rep = report(mech, ident, validation)
    write_text_atomic(out / "report.json", json.dumps(rep, indent=2))
    write_text_atomic(out / "report.md", _markdown(rep))
    _figure(mech, ident.mechanism, check_log, out / "torques.png",
            f"motor torques on {'the validation log' if validate else 'the identification log'}")
    return ident, rep
