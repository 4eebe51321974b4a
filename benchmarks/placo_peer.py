"""The peer benchmark: projctl against PlaCo (Rhoban's task-space inverse dynamics with loop
closures, C++ with Python bindings), from Python, on the same robots and states.

    python benchmarks/placo_peer.py [--placo-python PY] [--json FILE] [--steps K] [--repeats R]

PlaCo pins its own Pinocchio, so it runs in an environment of its own: ``--placo-python`` names
its interpreter; without it one is made under benchmarks/.placo-venv (``pip install placo``).

The robots: the shared five-bars (../shared/models, where present) and the built-ins, each
written out by projctl as URDF + YAML (``projctl export NAME FOLDER --urdf``) so that both
libraries load the same model. Per robot, along K states of its default motion:

* projctl's ``update`` (encoders in, with its estimator) and ``torque`` (a new full state);
* PlaCo's step from a new state: the state in, ``update_kinematics``, the targets and its QP
  (``solve``), with the loop closures as hard relative tasks and their contact forces, zero
  torque on the passive joints, and the task hard with projctl's gains;
* the torques of both at the same states, compared.

Benchmarks are not tests: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg

HERE = Path(__file__).resolve().parent
SHARED = HERE.parent.parent / "shared" / "models"
KP, KD = 480.0, 45.0


def placo_python(given: str | None) -> str:
    """The interpreter of PlaCo's environment (made under benchmarks/.placo-venv if none is given)."""
    if given:
        return given
    venv = HERE / ".placo-venv"
    py = venv / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "placo"], check=True)
    return str(py)


def _independent(mech) -> list[dict]:
    """The closures as PlaCo's relative tasks: the components of each closure's rows that
    are independent at home (pivoted QR of A^T), so that its hard equalities have full rank."""
    _, A = mech.constraints(mech.home)
    rank = mech.projection(mech.home).rank
    keep = set(scipy.linalg.qr(A.T, pivoting=True)[2][:rank].tolist()) if A.size else set()
    out, row = [], 0
    for c in mech.closures:
        t = [i for j, i in enumerate(c.translation) if row + j in keep]
        row += len(c.translation)
        r = [i for j, i in enumerate(c.rotation) if row + j in keep]
        row += len(c.rotation)
        if not np.allclose(c.axes, np.eye(3)) or (c.frame_b is not None and not c.target.isIdentity(1e-12)):
            raise ValueError(f"closure {c.label!r}: only coincident frames, or a frame held in the world, in world "
                             "axes are compared")
        out.append({"name": c.label, "frame_a": c.frame_a, "frame_b": c.frame_b, "translation": t, "rotation": r,
                    "target": [float(x) for x in c.target.translation],
                    "rotation_target": np.asarray(c.target.rotation).tolist()})
    return out


def projctl_case(mech, folder: Path, steps: int, repeats: int) -> tuple[dict, dict]:
    """The case handed to PlaCo, and projctl's own numbers on it."""
    from projctl import TrackingController, simulate
    from projctl.apps.bench import _update_step, measure
    from projctl.apps.motions import default_motion
    from projctl.identification.robotfile import write_robot
    from projctl.model.frames import FrameTask, JointTask

    write_robot(mech, folder)
    traj, _, q0, qd0 = default_motion(mech)
    ctrl = TrackingController(mech, traj, KP, KD)
    res = simulate(mech, TrackingController(mech, traj, KP, KD), steps / 1000.0, 1000.0, q0, qd0, measure="full")
    targets = [traj(t) for t in res.t]
    np.savez(folder / "states.npz", q=res.q, qdot=res.qdot, x_d=np.array([x for x, _, _ in targets]),
             xd_dot=np.array([v for _, v, _ in targets]), xdd_d=np.array([a for _, _, a in targets]))
    task = mech.tasks[ctrl.task]
    if isinstance(task, JointTask):
        spec_task = {"kind": "joints", "joints": [mech.coordinate_names[i] for i in task.coordinates]}
    elif (isinstance(task, FrameTask) and task.frame_b is None and len(task.rotation) <= 1
          and task.target.isIdentity(1e-12) and np.allclose(task.axes, np.eye(3))):
        # (one rotation component: the angle about that axis, whose rates are the angular velocity's)
        spec_task = {"kind": "frame", "frame": task.frame_a, "translation": list(task.translation),
                     "rotation": list(task.rotation)}
    else:
        raise ValueError(f"task {ctrl.task!r}: only a joint task, or a frame's position with at most one rotation "
                         "axis, is compared (a rotation vector's rates are not an angular velocity)")
    case = {"folder": str(folder), "states": str(folder / "states.npz"), "rate": 1000.0, "Kp": KP, "Kd": KD,
            "gravity": [float(x) for x in mech.model.gravity.linear],
            "closures": _independent(mech), "coordinates": list(mech.coordinate_names),
            "active": list(mech.active_names), "passive": [mech.coordinate_names[i] for i in mech.passive],
            "task": spec_task}
    readings = [(t, q[mech.active].copy(), qd[mech.active].copy()) for t, q, qd in zip(res.t, res.q, res.qdot)]
    ctrl.reset(res.q[0, mech.active], res.q[0, mech.passive])
    update = _update_step(ctrl, res, readings)
    it = {"k": 0}

    def torque_step():
        k = it["k"] % len(res.t)
        it["k"] += 1
        return ctrl.torque(res.t[k], res.q[k], res.qdot[k])

    def time_both() -> tuple[float, float]:
        """One batch of each [us a step]."""
        return measure(update, 1)["median_us"], measure(torque_step, 1)["median_us"]

    tau = np.array([ctrl.torque(t, q, qd).tau_a.copy() for t, q, qd in zip(res.t, res.q, res.qdot)])
    return case, {"time": time_both, "tau_a": tau}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--placo-python", default=None, help="the python of an environment with placo")
    ap.add_argument("--json", default=None, help="also write the results to this file")
    ap.add_argument("--steps", type=int, default=200, help="states along each default motion")
    ap.add_argument("--repeats", type=int, default=5, help="alternating rounds of timing")
    args = ap.parse_args(argv)
    logging.getLogger("projctl").setLevel(logging.ERROR)
    warnings.simplefilter("ignore")
    from projctl import mechanisms
    from projctl.model.files import load_robot

    robots = []
    for name in ("5bar_linkage", "5bar_linkage_iso3d", "5bar_linkage_iso6d"):
        if (SHARED / name).is_dir():
            robots.append((name, lambda name=name: load_robot(SHARED / name)))
    robots += [(name, lambda name=name: mechanisms.load(name)) for name in mechanisms.names()]
    rows, cases, skipped = {}, {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, load in robots:
            try:
                case, ours = projctl_case(load(), Path(tmp) / name, args.steps, args.repeats)
            except Exception as exc:  # a robot this comparison cannot take (or load): say why, go on
                skipped[name] = f"{type(exc).__name__}: {exc}"[:200]
                continue
            cases[name], rows[name] = case, ours
        spec = Path(tmp) / "cases.json"
        spec.write_text(json.dumps({"cases": cases, "repeats": 1}))
        out = Path(tmp) / "placo.json"
        python = placo_python(args.placo_python)
        # Rounds of one batch each, alternating (the machine's speed drifts): the ratios are
        # the medians of the per-round ratios.
        ours_t: dict[str, list] = {name: [] for name in rows}
        theirs_t: dict[str, list] = {name: [] for name in rows}
        for _ in range(args.repeats):
            for name in rows:
                ours_t[name].append(rows[name]["time"]())
            done = subprocess.run([python, str(HERE / "placo_side.py"), str(spec), str(out)], capture_output=True,
                                  text=True)
            if done.returncode != 0:
                print(f"placo side failed: {done.stderr.strip()[-2000:]}", file=sys.stderr)
                return 1
            theirs = json.loads(out.read_text())
            for name in rows:
                theirs_t[name].append(theirs["cases"][name].get("step_us", np.nan))
    print(f"projctl against PlaCo {theirs['placo']}, {args.steps} states a robot, from Python, per step [us] "
          f"(medians of {args.repeats} alternating rounds; ratios: medians of the per-round ratios)")
    print(f"{'robot':<20} {'update':>8} {'torque':>8} {'PlaCo':>8} {'update/PlaCo':>13} {'torque/PlaCo':>13} "
          f"{'max |dtau| / max |tau|':>23}")
    results = {}
    for name, ours in rows.items():
        p = theirs["cases"][name]
        if "error" in p:
            skipped[name] = "PlaCo: " + p["error"][:200]
            continue
        tau_p = np.array(p["tau_a"])
        scale = max(float(np.abs(ours["tau_a"]).max()), 1e-12)
        diff = float(np.abs(tau_p - ours["tau_a"]).max()) / scale
        u, tq = (np.array([x[i] for x in ours_t[name]]) for i in (0, 1))
        pl = np.array(theirs_t[name])
        r = {"update_us": float(np.median(u)), "torque_us": float(np.median(tq)), "placo_us": float(np.median(pl)),
             "update_over_placo": float(np.median(u / pl)), "torque_over_placo": float(np.median(tq / pl)),
             "torque_difference": diff, "placo_success": p["success"]}
        results[name] = r
        print(f"{name:<20} {r['update_us']:>8.1f} {r['torque_us']:>8.1f} {r['placo_us']:>8.1f} "
              f"{r['update_over_placo']:>13.2f} {r['torque_over_placo']:>13.2f} {100 * diff:>22.2f}%"
              + ("" if p["success"] else "  (PlaCo reported a failed solve)"))
    for name, why in skipped.items():
        print(f"  (not compared: {name}: {why})")
    if args.json:
        Path(args.json).write_text(json.dumps({"placo": theirs["placo"], "results": results, "skipped": skipped},
                                              indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
