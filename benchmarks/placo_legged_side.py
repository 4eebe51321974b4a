"""The PlaCo side of benchmarks/placo_legged.py (run in PlaCo's own environment): the robot
on PlaCo's free flyer, a planar contact under each sole's frame task, the pelvis's frame task
hard; a whole step from a new state timed, the torques and the normal forces written.

    python placo_legged_side.py CASE.json OUT.json

Nothing here imports projctl.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import placo


def main(argv: list[str]) -> int:
    case = json.loads(open(argv[1]).read())
    robot = placo.RobotWrapper(case["folder"], placo.Flags.ignore_collisions)
    solver = placo.DynamicsSolver(robot)
    solver.dt = 1.0 / case["rate"]
    contacts = []
    for frame, sole in case["soles"].items():
        task = solver.add_frame_task(frame, np.array(sole["T"]))
        task.configure(frame, "hard", 1.0, 1.0)
        contact = solver.add_planar_contact(task)
        contact.length, contact.width, contact.mu = sole["length"], sole["width"], sole["mu"]
        contacts.append(contact)
    pelvis = solver.add_frame_task(case["pelvis"], np.eye(4))
    pelvis.configure("pelvis", "hard", 1.0, 1.0)
    pelvis.position().kp = pelvis.orientation().kp = case["Kp"]
    pelvis.position().kd = pelvis.orientation().kd = case["Kd"]
    data = np.load(case["states"])
    q, qdot, xd, vd, ad = (data[k] for k in ("q", "qdot", "x_d", "xd_dot", "xdd_d"))
    iq = np.array([robot.get_joint_offset(n) for n in case["joints"]])
    iv = np.array([robot.get_joint_v_offset(n) for n in case["joints"]])
    ia = np.array([robot.get_joint_v_offset(n) for n in case["active"]])
    full_q, full_v = robot.state.q.copy(), robot.state.qd.copy()

    def step(k: int):
        full_q[:7], full_v[:6] = q[k, :7], qdot[k, :6]
        full_q[iq], full_v[iv] = q[k, 7:], qdot[k, 6:]
        robot.state.q, robot.state.qd = full_q, full_v
        robot.update_kinematics()
        pelvis.position().target_world = xd[k, :3]
        pelvis.position().dtarget_world = vd[k, :3]
        pelvis.position().ddtarget_world = ad[k, :3]
        # (the sway moves the pelvis's position only: its orientation target stays the identity)
        return solver.solve(False)

    K = q.shape[0]
    taus, normals, ok = np.zeros((K, len(ia))), np.zeros(K), True
    for k in range(K):
        res = step(k)
        ok = ok and bool(res.success)
        taus[k] = np.asarray(res.tau)[ia]
        normals[k] = sum(float(np.asarray(c.wrench)[2]) for c in contacts)
    t0 = time.perf_counter()
    for k in range(K):
        step(k)
    step_us = (time.perf_counter() - t0) / K * 1e6
    from importlib.metadata import version

    with open(argv[2], "w") as fh:
        json.dump({"placo": version("placo"), "tau_a": taus.tolist(), "normal": normals.tolist(), "step_us": step_us,
                   "success": ok}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
