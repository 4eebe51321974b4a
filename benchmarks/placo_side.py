"""The PlaCo side of the peer benchmark (benchmarks/placo_peer.py runs it in PlaCo's own
environment: PlaCo pins another Pinocchio). Reads the cases the projctl side wrote, builds one
PlaCo DynamicsSolver per robot, times a whole step from a new state (the state in, its
kinematics update, the targets, the QP) and writes the torques and times.

    python placo_side.py CASES.json OUT.json

Nothing here imports projctl.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import placo

AXES = "xyz"


def _solver(case: dict):
    robot = placo.RobotWrapper(case["folder"], placo.Flags.ignore_collisions)
    robot.set_gravity(np.array(case["gravity"]))  # (a URDF has none; projctl's robot file carries it)
    solver = placo.DynamicsSolver(robot)
    solver.mask_fbase(True)
    solver.dt = 1.0 / case["rate"]
    def hard(task, components, name):  # a closure's rows: hard, with the contact force that keeps them
        task.mask.set_axises("".join(AXES[i] for i in components))
        task.configure(name, "hard", 1.0)
        solver.add_task_contact(task)

    for c in case["closures"]:
        a, b = c["frame_a"], c["frame_b"]
        if c["translation"]:  # a frame held at a world position, or two frames together
            task = (solver.add_position_task(a, np.array(c["target"])) if b is None
                    else solver.add_relative_position_task(a, b, np.zeros(3)))
            hard(task, c["translation"], c["name"] + " position")
        if c["rotation"]:
            task = (solver.add_orientation_task(a, np.array(c["rotation_target"])) if b is None
                    else solver.add_relative_orientation_task(a, b, np.eye(3)))
            hard(task, c["rotation"], c["name"] + " orientation")
    torque = solver.add_torque_task()  # the passive joints carry no torque
    for name in case["passive"]:
        torque.set_torque(name, 0.0)
    torque.configure("passive torque", "hard", 1.0)
    task = case["task"]
    if task["kind"] == "joints":
        tracking = solver.add_joints_task()
        for name in task["joints"]:
            tracking.set_joint(name, 0.0)
        tracking.configure("task", "hard", 1.0)
        tracking.kp, tracking.kd = case["Kp"], case["Kd"]
        return robot, solver, (tracking, None)
    position = solver.add_position_task(task["frame"], np.zeros(3))
    position.mask.set_axises("".join(AXES[i] for i in task["translation"]))
    position.configure("task position", "hard", 1.0)
    position.kp, position.kd = case["Kp"], case["Kd"]
    turn = None
    if task["rotation"]:  # one axis: the rotation vector's component is the angle about it
        turn = solver.add_orientation_task(task["frame"], np.eye(3))
        turn.mask.set_axises(AXES[task["rotation"][0]])
        turn.configure("task orientation", "hard", 1.0)
        turn.kp, turn.kd = case["Kp"], case["Kd"]
    return robot, solver, (position, turn)


def _about(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def run_case(case: dict, repeats: int) -> dict:
    robot, solver, (tracking, turn) = _solver(case)
    data = np.load(case["states"])
    q, qdot, xd, vd, ad = (data[k] for k in ("q", "qdot", "x_d", "xd_dot", "xdd_d"))
    names = case["coordinates"]
    iq = np.array([robot.get_joint_offset(nm) for nm in names])
    iv = np.array([robot.get_joint_v_offset(nm) for nm in names])
    ia = np.array([robot.get_joint_v_offset(nm) for nm in case["active"]])
    full_q, full_v = robot.state.q.copy(), robot.state.qd.copy()
    task = case["task"]
    comps = task.get("translation", [])

    def step(k: int):
        full_q[iq] = q[k]
        full_v[iv] = qdot[k]
        robot.state.q = full_q
        robot.state.qd = full_v
        robot.update_kinematics()
        if task["kind"] == "joints":
            for j, nm in enumerate(task["joints"]):
                tracking.set_joint(nm, xd[k, j], vd[k, j], ad[k, j])
        else:
            m = len(comps)
            p, v, a = np.zeros(3), np.zeros(3), np.zeros(3)
            p[comps], v[comps], a[comps] = xd[k, :m], vd[k, :m], ad[k, :m]
            tracking.target_world, tracking.dtarget_world, tracking.ddtarget_world = p, v, a
            if turn is not None:
                axis = task["rotation"][0]
                w, dw = np.zeros(3), np.zeros(3)
                w[axis], dw[axis] = vd[k, m], ad[k, m]
                turn.R_world_frame, turn.omega_world, turn.domega_world = _about(axis, xd[k, m]), w, dw
        return solver.solve(False)

    K = q.shape[0]
    taus, ok = np.zeros((K, len(ia))), True
    for k in range(K):
        res = step(k)
        tau = np.asarray(res.tau)
        if not res.success or tau.size == 0:
            raise RuntimeError(f"PlaCo's solve failed at state {k}")
        taus[k] = tau[ia]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(K):
            step(k)
        times.append((time.perf_counter() - t0) / K * 1e6)
    return {"tau_a": taus.tolist(), "step_us": float(np.median(times)), "success": ok}


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("placo")
    except PackageNotFoundError:
        return "unknown"


def main(argv: list[str]) -> int:
    spec = json.loads(open(argv[1]).read())
    out = {"placo": _version(), "cases": {}}
    for name, case in spec["cases"].items():
        try:
            out["cases"][name] = run_case(case, spec["repeats"])
        except Exception as exc:  # a robot PlaCo cannot take: say why, go on
            out["cases"][name] = {"error": f"{type(exc).__name__}: {exc}"}
    with open(argv[2], "w") as fh:
        json.dump(out, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
