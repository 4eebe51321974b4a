"""The legged peer benchmark: projctl against PlaCo's dynamics solver on the same standing
task, from Python: a spatial two-leg robot (``projctl.testing.robots``) on both flat feet,
its pelvis swaying.

    python benchmarks/placo_legged.py [--placo-python PY] [--json FILE] [--steps K] [--repeats R]

Both take the robot's URDF. projctl stands it on its contacts (``floating: true``,
``contacts:``); PlaCo puts it on its own free flyer, with a frame task on each sole held by a
planar contact (the same sole, μ), and the pelvis's frame task hard with the same gains. At K
states of projctl's sway (on the internal plant) each computes its torques from the full
state: projctl's ``torque`` (its law, the allocation that keeps every contact wrench in its
pyramid and its CoP in its sole), and PlaCo's step (the state in, ``update_kinematics``, the
targets, ``solve``). Compared: the motor torques, the total normal force, and the time per
step. PlaCo's soft regularisation and its own cone (it treats the sole's wrench its way) make
the torques differ by design; the normal forces must agree with the weight and the motion.

Benchmarks are not tests: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
KP, KD = 100.0, 20.0


def projctl_side(folder: Path, steps: int) -> tuple[dict, dict]:
    """The case handed to PlaCo, and projctl's own torques, normal forces and timing."""
    import pinocchio as pin

    from projctl import TrackingController, simulate
    from projctl.apps.bench import measure
    from projctl.apps.motions import sway
    from projctl.model.files import load_robot
    from projctl.testing.robots import two_leg_robot

    two_leg_robot(folder)
    mech = load_robot(folder)
    traj = sway(mech)
    res = simulate(mech, TrackingController(mech, traj, KP, KD), steps / 1000.0, 1000.0)
    ctrl = TrackingController(mech, traj, KP, KD)
    model, data = mech.model, mech.model.createData()
    base = model.getFrameId("base_body")
    joints = [n for n in mech.coordinate_names if not n.startswith("base_")]
    index = [mech.coordinate_names.index(n) for n in joints]
    q_pl, v_pl, targets = [], [], []
    for t, q, qd in zip(res.t, res.q, res.qdot):
        pin.forwardKinematics(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        M = data.oMf[base]
        twist = pin.getFrameVelocity(model, data, base, pin.LOCAL)  # the free flyer's velocity
        q_pl.append(np.concatenate([M.translation, pin.Quaternion(M.rotation).coeffs(), q[index]]))
        v_pl.append(np.concatenate([twist.linear, twist.angular, qd[index]]))
        targets.append([np.asarray(x) for x in traj(t)])
    soles = {}
    pin.framesForwardKinematics(model, data, mech.home)
    for c in mech.contacts:
        soles[c.frame] = {"T": data.oMf[model.getFrameId(c.frame)].homogeneous.tolist(), "length": c.sole[0],
                          "width": c.sole[1], "mu": c.mu}
    np.savez(folder / "states.npz", q=np.array(q_pl), qdot=np.array(v_pl), x_d=np.array([x for x, _, _ in targets]),
             xd_dot=np.array([v for _, v, _ in targets]), xdd_d=np.array([a for _, _, a in targets]))
    case = {"folder": str(folder), "states": str(folder / "states.npz"), "rate": 1000.0, "Kp": KP, "Kd": KD,
            "joints": joints, "active": list(mech.active_names), "soles": soles, "pelvis": "pelvis"}
    outs = [ctrl.torque(t, q, qd) for t, q, qd in zip(res.t, res.q, res.qdot)]
    tau = np.array([o.tau_a.copy() for o in outs])
    normal = np.array([o.contact_wrench[2::6].sum() for o in outs])
    statuses = sorted({o.status for o in outs})
    it = {"k": 0}

    def torque_step():
        k = it["k"] % len(res.t)
        it["k"] += 1
        return ctrl.torque(res.t[k], res.q[k], res.qdot[k])

    return case, {"time": lambda: measure(torque_step, 1)["median_us"], "tau_a": tau, "normal": normal,
                  "statuses": statuses, "weight_N": float(pin.computeTotalMass(model) * 9.81)}


def main(argv: list[str] | None = None) -> int:
    from placo_peer import placo_python

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--placo-python", default=None, help="the python of an environment with placo")
    ap.add_argument("--json", default=None, help="also write the results to this file")
    ap.add_argument("--steps", type=int, default=200, help="states along the sway")
    ap.add_argument("--repeats", type=int, default=5, help="alternating rounds of timing")
    args = ap.parse_args(argv)
    logging.getLogger("projctl").setLevel(logging.ERROR)
    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory() as tmp:
        case, ours = projctl_side(Path(tmp) / "legs", args.steps)
        spec = Path(tmp) / "case.json"
        spec.write_text(json.dumps(case))
        out = Path(tmp) / "placo.json"
        python = placo_python(args.placo_python)
        ours_t, theirs_t = [], []
        for _ in range(args.repeats):  # alternating rounds (the machine's speed drifts)
            ours_t.append(ours["time"]())
            done = subprocess.run([python, str(HERE / "placo_legged_side.py"), str(spec), str(out)],
                                  capture_output=True, text=True)
            if done.returncode != 0:
                print(f"placo side failed: {done.stderr.strip()[-2000:]}", file=sys.stderr)
                return 1
            theirs = json.loads(out.read_text())
            theirs_t.append(theirs["step_us"])
    tau_p, normal_p = np.array(theirs["tau_a"]), np.array(theirs["normal"])
    scale = float(np.abs(ours["tau_a"]).max())
    ours_us, placo_us = np.array(ours_t), np.array(theirs_t)
    result = {"placo": theirs["placo"], "steps": args.steps, "torque_us": float(np.median(ours_us)),
              "placo_us": float(np.median(placo_us)), "torque_over_placo": float(np.median(ours_us / placo_us)),
              "torque_difference": float(np.abs(tau_p - ours["tau_a"]).max() / scale),
              "normal_force_difference_N": float(np.abs(normal_p - ours["normal"]).max()),
              "weight_N": ours["weight_N"], "projctl_statuses": ours["statuses"],
              "placo_success": theirs["success"]}
    print(f"projctl against PlaCo {theirs['placo']} on the two-leg robot standing on both feet, {args.steps} "
          f"states of its sway, from Python (medians of {args.repeats} alternating rounds):")
    print(f"  per step from a new state: projctl torque {result['torque_us']:.1f} us, PlaCo {result['placo_us']:.1f} "
          f"us, ratio {result['torque_over_placo']:.2f}")
    print(f"  motor torques: largest difference {100 * result['torque_difference']:.1f} % of the largest torque")
    print(f"  total normal force: largest difference {result['normal_force_difference_N']:.3f} N (weight "
          f"{result['weight_N']:.1f} N); projctl statuses {ours['statuses']}, PlaCo solved every step: "
          f"{theirs['success']}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
