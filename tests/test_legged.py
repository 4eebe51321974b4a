"""Legs on the ground: the floating base's chart, contacts as closures to the world, and the
allocation that keeps every contact wrench feasible, each against an independent result
(Pinocchio's own free flyer, a KKT solve written here, an LP and a QP by scipy, the closed
forms of the cone and of the weight)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize

import projctl
from projctl.control.laws import TrackingController
from projctl.control.trajectory import Constant, MinimumJerk, Sinusoid, Waypoints
from projctl.errors import InputError, ModelError
from projctl.mechanisms import biped
from projctl.model.legged import Contact, base_coordinates, floating, stand, switch
from projctl.simulation.gait import Phase, phase_mechanism, simulate_gait
from projctl.simulation.loop import simulate
from projctl.testing.robots import two_leg_robot, two_leg_yaml

G = 9.81


def _pinocchio_floating(fixed: pin.Model) -> pin.Model:
    root = pin.Model()
    joint = root.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "ff")
    root.appendBodyToJoint(joint, pin.Inertia.Zero(), pin.SE3.Identity())
    frame = root.addFrame(pin.Frame("ff_body", joint, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    out = pin.appendModel(root, fixed, frame, pin.SE3.Identity())
    out.gravity = fixed.gravity
    return out


def _reference_configuration(q: np.ndarray) -> np.ndarray:
    """Pinocchio's free-flyer configuration (p, quaternion x y z w, joints) of projctl's
    chart (p, yaw, pitch, roll, joints), R = Rz(yaw) Ry(pitch) Rx(roll)."""
    R = pin.rpy.rpyToMatrix(q[5], q[4], q[3])
    return np.concatenate([q[:3], pin.Quaternion(R).coeffs(), q[6:]])


def test_the_floating_chart_gives_pinocchios_free_flyer_placements_and_velocities():
    """Every frame's placement and spatial velocity agree with a tree on Pinocchio's own free
    flyer, whose velocity is the Lie-group derivative (pin.difference) of the same path."""
    fixed = projctl.mechanisms.load("delta")
    mech = floating(fixed)
    ref = _pinocchio_floating(fixed.model)
    assert mech.N == fixed.N + 6 and base_coordinates(mech) == list(range(6))
    names = [f.name for f in fixed.model.frames][1:]
    rng = np.random.default_rng(7)
    for _ in range(4):
        q = np.concatenate([rng.normal(size=3), rng.uniform(-1.2, 1.2, size=3), fixed.home + 0.1 * rng.normal(size=fixed.N)])
        qdot = rng.normal(size=mech.N)
        eps = 1e-6
        v_ref = pin.difference(ref, _reference_configuration(q - eps * qdot), _reference_configuration(q + eps * qdot))
        v_ref /= 2 * eps
        d1, d2 = mech.model.createData(), ref.createData()
        pin.forwardKinematics(mech.model, d1, q, qdot)
        pin.forwardKinematics(ref, d2, _reference_configuration(q), v_ref)
        pin.updateFramePlacements(mech.model, d1)
        pin.updateFramePlacements(ref, d2)
        for name in names:
            i, j = mech.model.getFrameId(name), ref.getFrameId(name)
            np.testing.assert_allclose(d1.oMf[i].homogeneous, d2.oMf[j].homogeneous, atol=1e-12)
            w1 = pin.getFrameVelocity(mech.model, d1, i, pin.LOCAL_WORLD_ALIGNED).vector
            w2 = pin.getFrameVelocity(ref, d2, j, pin.LOCAL_WORLD_ALIGNED).vector
            np.testing.assert_allclose(w1, w2, atol=1e-7)


def _kkt(mech, q, qdot, task, a_task):
    """min 1/2 ||tau_a||^2 over (qdd, tau_a, lambda) with M qdd + h = S^T tau_a + A^T lambda,
    A qdd = -Adot qdot and Lambda qdd = a_task - Lambdadot qdot, by its KKT system."""
    st = mech.evaluate(q, qdot)
    N, n, r = mech.N, mech.n, mech.r
    S = np.zeros((n, N))
    S[np.arange(n), mech.active] = 1.0
    ts = st.task(task)
    k = ts.x.size
    nz = N + n + r
    E = np.zeros((N + r + k, nz))
    f = np.zeros(N + r + k)
    E[:N, :N], E[:N, N:N + n], E[:N, N + n:] = st.M, -S.T, -st.A.T
    f[:N] = -st.h
    E[N:N + r, :N], f[N:N + r] = st.A, -st.Adot_qdot
    E[N + r:, :N], f[N + r:] = ts.Lambda, a_task - ts.Lambdadot_qdot
    H = np.zeros((nz, nz))
    H[N:N + n, N:N + n] = np.eye(n)
    K = np.block([[H, E.T], [E, np.zeros((E.shape[0], E.shape[0]))]])
    sol = np.linalg.lstsq(K, np.concatenate([np.zeros(nz), f]), rcond=None)[0]
    return sol[N:N + n], sol[N + n:nz], st


def _planar_wrenches(lam: np.ndarray, mech) -> np.ndarray:
    """The biped's contact wrenches by hand: each foot's rows are (x, world y, rotation about
    world z); in the contact's axes (x, -z, y) that is f = (lam_x, 0, lam_y), m = (0, -lam_r, 0)."""
    out = []
    start = mech.r - 3 * len(mech.contacts)
    for k in range(len(mech.contacts)):
        lx, ly, lr = lam[start + 3 * k:start + 3 * k + 3]
        out += [lx, 0.0, ly, 0.0, -lr, 0.0]
    return np.array(out)


def test_standing_torques_and_contact_wrenches_match_a_kkt_solve_and_the_weight():
    mech = biped.build()
    q, qdot = mech.home, np.zeros(mech.N)
    ctrl = TrackingController(mech, Constant(mech.task_value(q)), Kp=100.0, Kd=20.0)
    out = ctrl.torque(0.0, q, qdot)
    tau, lam, _ = _kkt(mech, q, qdot, "pelvis", np.zeros(3))
    assert out.status == "ok"
    np.testing.assert_allclose(out.tau_a, tau, atol=1e-8)
    np.testing.assert_allclose(out.contact_wrench, _planar_wrenches(lam, mech), atol=1e-7)
    weight = pin.computeTotalMass(mech.model) * G
    assert out.contact_wrench[2] + out.contact_wrench[8] == pytest.approx(weight, rel=1e-10)
    assert abs(out.contact_wrench[0] + out.contact_wrench[6]) < 1e-8  # no net sideways force at rest


@pytest.mark.parametrize("law", ["consistent", "paper"])
def test_planned_wrenches_are_the_constrained_dynamics_of_the_torques_while_moving(law):
    """At a moving state (A q_dot = 0, Adot q_dot != 0) the wrenches a controller plans are
    those of its own torques through M q_dd + h = S^T tau_a + A^T lambda, A q_dd = -Adot q_dot
    (solved here): the drift's A^+ Adot q_dot enters the map, whichever law computed it."""
    import scipy.linalg

    mech = biped.build()
    q = mech.home
    Z = scipy.linalg.null_space(mech.evaluate(q, np.zeros(mech.N)).A)
    qdot = Z @ np.linspace(0.4, -0.3, Z.shape[1])
    st = mech.evaluate(q, qdot)
    assert np.linalg.norm(st.A @ qdot) < 1e-10 and np.linalg.norm(st.Adot_qdot) > 1e-3
    ctrl = TrackingController(mech, Constant(mech.task_value(q)), Kp=100.0, Kd=20.0, law=law)
    out = ctrl.torque(0.0, q, qdot)
    S = np.zeros((mech.n, mech.N))
    S[np.arange(mech.n), mech.active] = 1.0
    K = np.block([[st.M, -st.A.T], [st.A, np.zeros((mech.r, mech.r))]])
    sol = np.linalg.lstsq(K, np.concatenate([S.T @ out.tau_a - st.h, -st.Adot_qdot]), rcond=None)[0]
    np.testing.assert_allclose(out.contact_wrench, _planar_wrenches(sol[mech.N:], mech), atol=1e-7)


def _conditions(w: np.ndarray, contacts, tol: float = 1e-7) -> float:
    """The largest violation [N] of the exact cone (planar: |f_x| <= mu f_z), the floor and the
    sole (|m_y| <= L/2 f_z), by hand."""
    worst = -np.inf
    for k, c in enumerate(contacts):
        fx, fz, my = w[6 * k], w[6 * k + 2], w[6 * k + 4]
        worst = max(worst, abs(fx) - c.mu * fz, c.min_normal - fz, abs(my) - c.sole[0] / 2 * fz)
    return worst


def _feasibility(mech, q, a_task, limit, objective=False, weight=0.0):
    """Whether some (qdd, tau_a, lambda) gives the task acceleration a_task with every foot's
    wrench feasible and |tau_a| <= limit (an LP), and with ``objective`` the least
    ||tau_a||^2 + weight (f_x^2 + m_y^2 / l^2) of those (SLSQP on the same constraints; l the
    sole's half length), with its ||tau_a||."""
    st = mech.evaluate(q, np.zeros(mech.N))
    N, n, r = mech.N, mech.n, mech.r
    S = np.zeros((n, N))
    S[np.arange(n), mech.active] = 1.0
    ts = st.task("pelvis")
    nz = N + n + r
    E = np.vstack([np.hstack([st.M, -S.T, -st.A.T]), np.hstack([st.A, np.zeros((r, n + r))]),
                   np.hstack([ts.Lambda, np.zeros((3, n + r))])])
    f = np.concatenate([-st.h, -st.Adot_qdot, a_task - ts.Lambdadot_qdot])
    rows, rhs = [], []
    start = r - 3 * len(mech.contacts)
    for k, c in enumerate(mech.contacts):
        ix, iy, ir = (N + n + start + 3 * k + j for j in range(3))
        for sx in (1, -1):
            row = np.zeros(nz)
            row[ix], row[iy] = sx, -c.mu
            rows.append(row), rhs.append(0.0)
            row = np.zeros(nz)
            row[ir], row[iy] = sx, -c.sole[0] / 2
            rows.append(row), rhs.append(0.0)
        row = np.zeros(nz)
        row[iy] = -1.0
        rows.append(row), rhs.append(-c.min_normal)
    bounds = [(None, None)] * N + [(-limit, limit)] * n + [(None, None)] * r
    lp = scipy.optimize.linprog(np.zeros(nz), A_ub=np.array(rows), b_ub=np.array(rhs), A_eq=E, b_eq=f,
                                bounds=bounds, method="highs")
    if not objective or lp.status != 0:
        return lp.status == 0, None
    cons = [{"type": "eq", "fun": lambda z: E @ z - f, "jac": lambda z: E},
            {"type": "ineq", "fun": lambda z: np.array(rhs) - np.array(rows) @ z, "jac": lambda z: -np.array(rows)}]
    Wd = np.zeros(nz)  # the objective's diagonal: 1 on tau_a, weight on f_x and weight / l^2 on m_y
    Wd[N:N + n] = 1.0
    for k, c in enumerate(mech.contacts):
        Wd[N + n + start + 3 * k] = weight
        Wd[N + n + start + 3 * k + 2] = weight / (c.sole[0] / 2) ** 2
    qp = scipy.optimize.minimize(lambda z: 0.5 * z @ (Wd * z), lp.x, jac=lambda z: Wd * z,
                                 constraints=cons, bounds=bounds, method="SLSQP", options={"ftol": 1e-14,
                                                                                            "maxiter": 500})
    return True, float(np.linalg.norm(qp.x[N:N + n]))


@pytest.mark.parametrize("shift, feasible, weight", [(0.03, True, 0.0), (0.03, True, 1.0), (0.05, False, 1.0)])
def test_a_sideways_push_keeps_the_feet_where_an_lp_says_it_can(shift, feasible, weight):
    """A pelvis pushed sideways (a* = Kp dx): where the LP finds torques that keep both feet in
    their cones, the allocation's torque produces the motion, keeps them, and is the optimum
    of its objective (SLSQP's on the same problem): the least norm (weight 0), or the least
    ||tau_a||^2 + weight (f_t^2 + m^2 / l^2); where the LP finds none, the status says so and
    the torque sent still keeps the contacts and the limits."""
    mech = biped.build(biped.Params(mu=0.3))
    # the LP's exact cone
    mech.contacts = tuple(dataclasses.replace(c, margin=0.0, weight=weight) for c in mech.contacts)
    q = mech.home
    Kp, limit = 100.0, 60.0
    x_d = mech.task_value(q) + np.array([shift, 0.0, 0.0])
    ctrl = TrackingController(mech, Constant(x_d), Kp=Kp, Kd=20.0, allocation="bounded", torque_limit=limit)
    out = ctrl.torque(0.0, q, np.zeros(mech.N))
    lp_feasible, least = _feasibility(mech, q, np.array([Kp * shift, 0.0, 0.0]), limit, objective=True,
                                      weight=weight)
    assert lp_feasible is feasible
    assert np.all(np.isfinite(out.tau_a)) and np.abs(out.tau_a).max() <= limit
    assert _conditions(out.contact_wrench, mech.contacts) <= 1e-6
    if feasible:
        assert out.status in ("ok", "limited")
        tau, _, _ = _kkt(mech, q, np.zeros(mech.N), "pelvis", np.array([Kp * shift, 0.0, 0.0]))
        if weight == 0.0:
            assert _conditions(_planar_wrenches(_kkt(mech, q, np.zeros(mech.N), "pelvis",
                                                     np.array([Kp * shift, 0, 0]))[1], mech), mech.contacts) > 0, (
                "the case must need the contacts: the minimum-norm torque alone slips a foot")
        assert np.linalg.norm(out.tau_a) == pytest.approx(least, rel=1e-5)
        assert out.allocation.tangential_error <= 1e-8 * max(1.0, out.allocation.demand)
    else:
        assert out.status == "contact-unmet"


def test_switching_the_contact_set_changes_p_as_the_closure_set_does():
    mech = biped.build()
    q = mech.home
    single = switch(mech, ["left_foot"], q)
    assert [c.frame for c in single.contacts] == ["left_foot"] and single.r == mech.r - 3
    A_full = mech.constraints(q)[1]
    A_single = single.constraints(q)[1]
    np.testing.assert_allclose(A_single, A_full[: mech.r - 3], atol=1e-15)  # the loops, then the left foot
    P = np.eye(mech.N) - np.linalg.pinv(A_single) @ A_single
    proj = single.projection(q)
    np.testing.assert_allclose(proj.P, P, atol=1e-10)
    np.testing.assert_allclose(proj.P @ proj.P, proj.P, atol=1e-10)
    assert proj.d == 6 and mech.projection(q).d == 3
    back = switch(single, ["left_foot", "right_foot"], q)
    np.testing.assert_allclose(back.constraints(q)[1], A_full, atol=1e-15)


def _weight_shift(shift: float = 0.13):
    mech = biped.build()
    x0 = mech.task_value(mech.home)
    x1 = x0 + np.array([-shift, 0.0, 0.0])
    lift = Waypoints([np.r_[x1, 0, 0, 0], np.r_[x1, 0, 0.03, 0], np.r_[x1, 0, 0, 0]], [0.5, 0.5])
    phases = [Phase(("left_foot", "right_foot"), 1.0, MinimumJerk(x0, x1, 1.0), name="shift"),
              Phase(("left_foot",), 1.0, lift, swing="right_foot", name="lift"),
              Phase(("left_foot", "right_foot"), 1.0, MinimumJerk(x1, x0, 1.0), name="back")]
    return mech, phases


def test_single_support_tracks_the_pelvis_and_the_swing_foot_together():
    """Over the left foot (after a weight shift), the task pelvis + the right foot's map (6
    rows, d = 6, n = 6): the torque and the left foot's wrench are the KKT solve's."""
    mech, phases = _weight_shift()
    shifted = simulate_gait(mech, phases[:1], lambda m, tr: TrackingController(m, tr, Kp=100.0, Kd=20.0))
    q = shifted.runs[0].q[-1]
    single = phase_mechanism(shifted.mechanisms[0], phases[1], q, mech.tasks["pelvis"])
    assert single.r == mech.r - 3 and single.projection(q).d == 6
    x0 = single.task_value(q)
    np.testing.assert_allclose(x0[3:], 0.0, atol=1e-12)  # the swing map is zero where the foot lifts off
    a = np.array([0.0, 0.0, 0.0, 0.0, 0.5, 0.0])
    ctrl = TrackingController(single, Constant(x0 + a / 100.0), Kp=100.0, Kd=20.0)
    out = ctrl.torque(0.0, q, np.zeros(single.N))
    tau, lam, _ = _kkt(single, q, np.zeros(single.N), "phase", a)
    assert out.status == "ok"
    np.testing.assert_allclose(out.tau_a, tau, atol=1e-7)
    np.testing.assert_allclose(out.contact_wrench, _planar_wrenches(lam, single), atol=1e-6)


def test_a_weight_shift_lifts_a_foot_and_sets_it_down_within_every_cone():
    """Shift, lift 3 cm on one foot, set down, shift back, on the internal plant: the pelvis
    tracks to 2 mm, every planned wrench is feasible (by hand), the swing foot reaches 3 cm
    and the stance foot does not move."""
    mech, phases = _weight_shift()
    res = simulate_gait(mech, phases, lambda m, tr: TrackingController(m, tr, Kp=100.0, Kd=20.0,
                                                                       allocation="bounded", torque_limit=60.0))
    assert set(res.statuses()) == {"ok"}
    assert np.sqrt(np.mean(res.base_error() ** 2)) < 2e-3  # [m]
    for run, pm in zip(res.runs, res.mechanisms):
        assert max(_conditions(w, pm.contacts) for w in run.contact_wrench) <= 1e-6
    lifted = res.runs[1]
    assert lifted.x[:, 4].max() == pytest.approx(0.03, abs=1e-3)  # the swing foot's normal [m]
    left = mech.model.getFrameId("left_foot")
    start = mech.home
    data = mech.model.createData()
    feet = []
    for q in (start, res.runs[-1].q[-1]):
        pin.framesForwardKinematics(mech.model, data, q)
        feet.append(data.oMf[left].translation.copy())
    np.testing.assert_allclose(feet[0], feet[1], atol=1e-8)


def test_a_swaying_pelvis_on_the_internal_plant_keeps_every_planned_wrench_feasible():
    mech = biped.build()
    x0 = mech.task_value(mech.home)
    # (from rest: x_d = x0 + A (1 - cos(w t)) sideways and up)
    traj = Sinusoid(x0 + [0.02, 0.02, 0.0], [-0.02, -0.02, 0.0], 2 * np.pi * np.array([0.5, 1.0, 0.5]),
                    np.full(3, np.pi / 2))
    ctrl = TrackingController(mech, traj, Kp=100.0, Kd=20.0, allocation="bounded", torque_limit=60.0)
    res = simulate(mech, ctrl, 1.0)
    assert res.contact_wrench.shape == (len(res), 12)
    assert set(res.status) == {"ok"}
    worst = max(_conditions(w, mech.contacts) for w in res.contact_wrench)
    assert worst <= 1e-6
    assert np.sqrt(np.mean(np.sum((res.x[:, :2] - res.x_d[:, :2]) ** 2, axis=1))) < 2e-3  # [m]
    assert np.abs(res.phi).max() < 1e-8  # the feet stay where they are (closures of the plant)


def test_contacts_are_checked_by_name():
    with pytest.raises(ModelError, match="mu must be"):
        Contact("foot", mu=0.0, sole=(0.1, 0.05))
    with pytest.raises(ModelError, match="type must be one of"):
        Contact("foot", kind="4d")
    with pytest.raises(ModelError, match="needs a sole"):
        Contact("foot", kind="6d")
    with pytest.raises(ModelError, match="faces must be a multiple of 4"):
        Contact("foot", kind="3d", faces=6)
    fixed = projctl.mechanisms.load("five-bar")
    with pytest.raises(ModelError, match="unknown frame"):
        stand(fixed, [Contact("nowhere", kind="3d")])
    mech = biped.build()
    with pytest.raises(InputError, match="active must name contacts"):
        switch(mech, ["left_hand"], mech.home)
    with pytest.raises(ModelError, match="already has a floating base"):
        floating(mech)


def _flat_excess(w: np.ndarray, contacts) -> float:
    """The largest excess [N] of a flat foot's wrench over the exact cone, the floor, the sole
    and the yaw bound (by hand; the planned pyramid and the margin lie inside them)."""
    worst = -np.inf
    for k, c in enumerate(contacts):
        f, m = w[6 * k:6 * k + 3], w[6 * k + 3:6 * k + 6]
        length, width = c.sole
        worst = max(worst, np.hypot(f[0], f[1]) - c.mu * f[2], c.min_normal - f[2], abs(m[0]) - width / 2 * f[2],
                    abs(m[1]) - length / 2 * f[2], abs(m[2]) - c.mu * min(length, width) / 4 * f[2])
    return worst


@pytest.mark.parametrize("declared", ["key", "urdf"])
def test_a_robot_file_stands_on_its_contacts(tmp_path, declared):
    """``floating: true`` (or a URDF floating root) and ``contacts:``: the robot stands with
    its soles on z = 0, d = 6 (the base's pose, its task), and sways on the internal plant with
    every planned wrench inside its exact cone, floor, sole and yaw bound."""
    from projctl.apps.motions import sway
    from projctl.model.files import load_robot

    mech = load_robot(two_leg_robot(tmp_path, root_floating=declared == "urdf"))
    assert mech.floating and mech.coordinate_names[:6] == [f"base_{a}" for a in ("px", "py", "pz", "rz", "ry", "rx")]
    assert [c.frame for c in mech.contacts] == ["l_sole", "r_sole"] and mech.projection(mech.home).d == 6
    for frame in ("l_sole", "r_sole"):
        assert mech.frame_position(mech.home, frame)[2] == pytest.approx(0.0, abs=1e-12)
    assert mech.task_value(mech.home).size == 6
    ctrl = TrackingController(mech, sway(mech), Kp=100.0, Kd=20.0)
    res = simulate(mech, ctrl, 0.6)
    assert set(res.status) == {"ok"}
    assert max(_flat_excess(w, mech.contacts) for w in res.contact_wrench) <= 1e-9
    still = TrackingController(mech, Constant(mech.task_value(mech.home)), Kp=100.0, Kd=20.0)
    w = still.torque(0.0, mech.home, np.zeros(mech.N)).contact_wrench
    assert w[2] + w[8] == pytest.approx(pin.computeTotalMass(mech.model) * G, rel=1e-10)  # the weight, at rest


def test_robot_file_contacts_are_checked_by_key(tmp_path):
    from projctl.model.files import load_robot

    two_leg_robot(tmp_path)
    cases = [(two_leg_yaml(floating=False), "contacts are feet on the ground of a floating base"),
             (two_leg_yaml(contacts=False), "a floating base stands on its feet: give 'contacts:'"),
             (two_leg_yaml(False, False, "floating: yes please\n"), "floating must be true, false or planar"),
             (two_leg_yaml(True, False, "contacts:\n  - {frame: l_sole, type: 6d, sole: [0.2, 0.1], grip: 2}\n"),
              "keys projctl does not read: \\['grip'\\]"),
             (two_leg_yaml(True, False, "contacts:\n  - {frame: l_sole, type: 6d}\n"), "needs a sole"),
             (two_leg_yaml(True, False, "contacts:\n  - {frame: nowhere, type: 3d}\n"), "unknown frame")]
    for text, message in cases:
        (tmp_path / "robot.yaml").write_text(text)
        with pytest.raises(ModelError, match=message):
            load_robot(tmp_path)


def test_simulate_runs_a_weight_shift_and_refuses_a_motion_without_feet(tmp_path, capsys):
    import json

    from projctl.apps.cli import main

    assert main(["simulate", "biped", "--motion", "weight-shift", "--duration", "3", "--quiet",
                 "--out", str(tmp_path / "shift")]) == 0
    metrics = json.loads((tmp_path / "shift" / "metrics.json").read_text())
    assert metrics["motion"] == "weight-shift" and metrics["planned_wrench_excess_max_N"] <= 1e-6
    assert metrics["base_error_rms_m"] < 2e-3 and set(metrics["statuses"]) == {"ok"}
    assert "planned wrenches in their cones and soles at every step" in capsys.readouterr().out
    # every foot on the ground carries 7.5 % of the weight at least, the one about to lift too
    weight = pin.computeTotalMass(biped.build().model) * G
    assert metrics["least_normal_force_N"] >= 0.075 * weight - 1e-6
    for argv, message in ((["five-bar", "--motion", "sway"], "does not stand on the ground"),
                          (["five-bar", "--floating"], "no feet on the ground")):
        assert main(["simulate", *argv, "--duration", "0.1", "--quiet", "--out", str(tmp_path / "x")]) != 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0]


def test_a_centre_of_mass_task_is_pinocchios_and_tracks_on_two_feet():
    """The CoM task's value and Jacobian are Pinocchio's centerOfMass and
    jacobianCenterOfMass, its drift d/dt(J) q_dot the central difference of J q_dot along
    q_dot; a stacked task (the CoM's x, y and the pelvis's rotation, d = 3) holds the robot."""
    from projctl.model.frames import ComTask, FrameTask, StackedTask

    mech = biped.build()
    task = StackedTask((ComTask((0, 1)), FrameTask("base_body", None, translation=(), rotation=(2,))), name="com")
    com = mech.with_model(mech.model, tasks={"com": task})
    rng = np.random.default_rng(11)
    q, qdot = com.home.copy(), rng.normal(size=com.N)
    ts = com.evaluate(q, qdot).task("com")
    data = com.model.createData()
    np.testing.assert_allclose(ts.x[:2], pin.centerOfMass(com.model, data, q)[:2], atol=1e-15)
    np.testing.assert_allclose(ts.Lambda[:2], pin.jacobianCenterOfMass(com.model, data, q)[:2], atol=1e-14)
    eps = 1e-6
    Jp = pin.jacobianCenterOfMass(com.model, data, q + eps * qdot)[:2]
    Jm = pin.jacobianCenterOfMass(com.model, data, q - eps * qdot)[:2]
    np.testing.assert_allclose(ts.Lambdadot_qdot[:2], (Jp - Jm) @ qdot / (2 * eps), atol=1e-7)
    x0 = com.task_value(com.home)
    target = MinimumJerk(x0, x0 + np.array([-0.03, 0.01, 0.0]), 1.0)
    res = simulate(com, TrackingController(com, target, Kp=100.0, Kd=20.0), 1.2)
    assert set(res.status) == {"ok"}
    np.testing.assert_allclose(res.x[-1, :2], x0[:2] + [-0.03, 0.01], atol=2e-4)  # [m]


def _two_leg_fixed(tmp_path):
    from projctl.model.files import load_robot

    folder = two_leg_robot(tmp_path / "legs")
    (folder / "robot.yaml").write_text(two_leg_yaml(floating=False, contacts=False))
    return folder, load_robot(folder)


FEET = [Contact("l_sole", sole=(0.2, 0.1), mu=0.8, min_normal=10), Contact("r_sole", sole=(0.2, 0.1), mu=0.8,
                                                                              min_normal=10)]


def test_a_stance_stands_level_feet_under_the_centre_of_mass_with_the_margin_it_claims(tmp_path):
    """From the straight-legged neutral pose (a singular one), stance() bends the legs: each
    sole level and at one depth, the base where it was, the CoM over the feet's centroid
    (Pinocchio's centerOfMass), and its margin the product of sigma_min(Z_a) and
    sigma_min(Lambda Z), here computed from scipy's null space and central differences of
    the base's pose."""
    import scipy.linalg

    from projctl.model.frames import FrameTask
    from projctl.model.legged import stance, standing_pose

    _, fixed = _two_leg_fixed(tmp_path)
    mech = floating(fixed)
    neutral = pin.neutral(mech.model)
    tilted = mech.home.copy()
    tilted[mech.coordinate_names.index("l_ankle_y")] += 0.2
    assert standing_pose(mech, FEET, mech.home) and not standing_pose(mech, FEET, tilted)
    found = stance(mech, FEET)
    q = found.q
    assert standing_pose(mech, FEET, q, angle=1e-7, height=1e-9)
    data = mech.model.createData()
    pin.framesForwardKinematics(mech.model, data, q)
    base = data.oMf[mech.model.getFrameId("base_body")]
    assert np.allclose(base.homogeneous, np.eye(4), atol=1e-9)  # the base of the neutral pose
    feet = [data.oMf[mech.model.getFrameId(c.frame)].translation for c in FEET]
    assert -feet[0][2] == pytest.approx(found.depth, abs=1e-9)
    com = pin.centerOfMass(mech.model, data, q)
    assert np.linalg.norm(com[:2] - np.mean(feet, axis=0)[:2]) == pytest.approx(found.com_offset, abs=1e-9)
    assert found.com_offset < 1e-3
    assert found.margin == max(m for _, _, m in found.tried)  # the best of what it tried
    standing = stand(mech.with_model(mech.model, tasks={}), FEET, tasks={})
    A = standing.constraints(q)[1]
    Z = scipy.linalg.null_space(A)
    task = FrameTask("base_body", None, translation=(0, 1, 2), rotation=(0, 1, 2))
    other = standing.with_model(standing.model, tasks={"base": task})
    eps = 1e-6
    LZ = np.column_stack([(other.task_value(q + eps * z) - other.task_value(q - eps * z))
                          / (2 * eps) for z in Z.T])
    act = np.linalg.svd(Z[mech.active], compute_uv=False)[-1]
    assert act * np.linalg.svd(LZ, compute_uv=False)[-1] == pytest.approx(found.margin, rel=1e-5)
    assert np.linalg.norm(q - neutral) > 0.1  # (it moved: the neutral's straight knees are singular)
    again = stance(mech, FEET, depth=found.depth, spread=found.spread)
    assert np.allclose(again.q, q, atol=1e-9)  # the pose a file's stance: key gives back
    with pytest.raises(ModelError, match="depth must be > 0"):
        stance(mech, FEET, depth=-1.0)
    with pytest.raises(ModelError, match="no floating base"):
        stance(fixed, FEET)


def test_a_file_whose_home_is_no_stance_is_stood_with_the_contacts_given_beside_it(tmp_path):
    """The CLI's --contacts: a robot file without contacts, on a floating base, with the feet
    named beside it; its home (one knee bent more: the feet at two heights) is stood, with a
    warning that gives the stance: key, which then stands it without the search."""
    from projctl.apps.cli import main
    from projctl.model.files import load_robot
    from projctl.model.legged import standing_pose

    folder, _ = _two_leg_fixed(tmp_path)
    text = two_leg_yaml(floating=False, contacts=False).replace("r_knee: 1.2", "r_knee: 1.0")
    (folder / "robot.yaml").write_text(text)
    with pytest.warns(UserWarning, match=r"no standing pose .*'stance: \{depth: [0-9.]+, spread: [0-9.]+\}'") as said:
        mech = load_robot(folder, floating=True, contacts=FEET)
    assert standing_pose(mech, mech.contacts, mech.home, angle=1e-7, height=1e-9)
    key = str(said[0].message).split("give '")[1].split("' to keep")[0]
    (folder / "robot.yaml").write_text(text + key + "\n")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # the key given: stood without the search, without a word
        kept = load_robot(folder, floating=True, contacts=FEET)
    assert np.allclose(kept.home, mech.home, atol=1e-3)  # (the key's depth is rounded to 0.1 mm)
    assert [c.frame for c in mech.contacts] == ["l_sole", "r_sole"] and mech.projection(mech.home).d == 6
    assert main(["simulate", str(folder), "--contacts", "l_sole,r_sole", "--quiet"]) == 2  # (no --floating: bad input)
    (folder / "robot.yaml").write_text(text + "stance: {depth: -2}\n")
    with pytest.raises(ModelError, match=r"stance.depth must be > 0"):
        load_robot(folder, floating=True, contacts=FEET)
    (folder / "robot.yaml").write_text(text + "stance: {depth: abc}\n")
    with pytest.raises(ModelError, match=r"stance.depth must be a number > 0, got 'abc'"):
        load_robot(folder, floating=True, contacts=FEET)
    (folder / "robot.yaml").write_text(two_leg_yaml(floating=True, contacts=True))
    with pytest.raises(ModelError, match="the file names its contacts"):
        load_robot(folder, floating=True, contacts=FEET)


def test_base_over_puts_the_centre_of_mass_over_a_sole_with_the_feet_kept(tmp_path):
    """The weight shift's target: the pose whose CoM (Pinocchio's) lies over the first sole,
    both feet still on their touch-down placements, and the task value of that pose."""
    from projctl.apps.motions import base_over
    from projctl.model.files import load_robot

    mech = load_robot(two_leg_robot(tmp_path))
    data = mech.model.createData()
    pin.framesForwardKinematics(mech.model, data, mech.home)
    sole = data.oMf[mech.model.getFrameId("l_sole")].translation.copy()
    x, q = base_over(mech, sole)
    pin.framesForwardKinematics(mech.model, data, q)
    assert np.linalg.norm(pin.centerOfMass(mech.model, data, q)[:2] - sole[:2]) < 1e-4
    assert np.abs(mech.phi(q)).max() < 1e-9  # the feet where they were
    assert np.allclose(mech.task_value(q), x)
    assert np.linalg.norm(x[:2] - mech.task_value(mech.home)[:2]) > 0.05  # (it moved the base)


def test_simulate_stands_a_file_on_the_feet_named_beside_it_and_replays_it(tmp_path, capsys):
    """projctl simulate FOLDER --floating --contacts F1,F2 [--html]: the run's metrics name the
    feet, so that its replay stands the robot the same way again."""
    import json

    from projctl.apps.cli import main

    folder, _ = _two_leg_fixed(tmp_path)
    out = tmp_path / "run"
    assert main(["simulate", str(folder), "--floating", "--contacts", "l_sole,r_sole", "--duration", "0.2",
                 "--out", str(out), "--quiet", "--html"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["floating"] is True and metrics["contacts"] == "l_sole,r_sole"
    assert metrics["planned_wrench_excess_max_N"] <= 1e-6 and (out / "replay.html").stat().st_size > 0
    assert main(["simulate", str(folder), "--floating", "--contacts", ",", "--quiet", "--out", str(out)]) == 2
    assert "contacts must name frames" in capsys.readouterr().err


def test_check_says_whether_a_legged_robot_stands_at_home(tmp_path, capsys):
    """projctl check on a robot on its feet: it stands at home (the controller's allocation
    at rest keeps every foot, and the normal forces carry the weight), or, where the feet's
    floors ask more than the weight, it says it cannot, and exits 1."""
    from projctl.apps.cli import main
    from projctl.model.files import load_robot

    folder = two_leg_robot(tmp_path / "legs")
    assert main(["check", str(folder), "--samples", "5", "--quiet"]) == 0
    line = [t for t in capsys.readouterr().out.splitlines() if t.startswith("standing at home")][0]
    weight = pin.computeTotalMass(load_robot(folder).model) * G
    least = float(line.split("least normal force ")[1].split(" N")[0])
    assert 0 < least <= weight / 2 + 1e-6 and "every foot in its cone and sole" in line
    text = (folder / "robot.yaml").read_text().replace("min_normal: 10", "min_normal: 1000")  # (> the weight)
    (folder / "robot.yaml").write_text(text)
    assert main(["check", str(folder), "--samples", "5", "--quiet"]) == 1
    assert "standing at home FAILS" in capsys.readouterr().out
    # the feet of a file that names none, named beside it as for simulate
    fixed, _ = _two_leg_fixed(tmp_path)
    assert main(["check", str(fixed), "--floating", "--contacts", "l_sole,r_sole", "--samples", "5", "--quiet"]) == 0
    assert "every foot in its cone and sole" in capsys.readouterr().out
    assert main(["check", str(fixed), "--contacts", "l_sole,r_sole", "--quiet"]) == 2
    assert "add --floating" in capsys.readouterr().err
    # a built-in takes no --contacts (it was ignored before), whichever command is given it
    for command in (["check", "biped"], ["export", "biped", str(tmp_path / "b.txt")]):
        assert main([*command, "--contacts", "foot", "--quiet"]) == 2
    assert "--contacts names the feet of a robot folder" in capsys.readouterr().err


def test_balance_gains_are_the_inverted_pendulum_of_the_stance_foot():
    """kp = omega^2 = g / h and kd = 2 omega, h the centre of mass's height above the stance
    sole (Pinocchio's centerOfMass and frame placement, computed here)."""
    from projctl.model.legged import balance_gains

    mech = biped.build()
    model, data = mech.model, mech.model.createData()
    com = pin.centerOfMass(model, data, mech.home)
    pin.updateFramePlacements(model, data)
    left = next(c for c in mech.contact_catalog if c.frame == "left_foot")
    sole = data.oMf[model.getFrameId("left_foot")].act(np.asarray(left.offset))
    up = -np.asarray(model.gravity.linear) / np.linalg.norm(model.gravity.linear)
    h = float(up @ (com - sole))
    kp, kd = balance_gains(mech, "left_foot")
    assert kp == pytest.approx(G / h, rel=1e-12)
    assert kd == pytest.approx(2.0 * np.sqrt(G / h), rel=1e-12)
    with pytest.raises(InputError, match="contact must name a contact"):
        balance_gains(mech, "pelvis")
    with pytest.raises(InputError, match="q must be a finite configuration"):
        balance_gains(mech, "left_foot", np.full(mech.model.nq, np.nan))


def test_a_phase_checks_its_floor_and_its_gains_by_name():
    ok = MinimumJerk(np.zeros(3), np.ones(3), 1.0)
    for value in (-1.0, float("nan"), "abc", True):
        with pytest.raises(InputError, match="min_normal must be a force >= 0"):
            Phase(("left_foot",), 1.0, ok, min_normal=value)
    for value in ((0.0, 1.0), (1.0,), "ab", (1.0, float("inf"))):
        with pytest.raises(InputError, match=r"base_gains must be \(kp"):
            Phase(("left_foot",), 1.0, ok, base_gains=value)


def test_a_phase_floor_keeps_the_lifting_foot_loaded_and_its_gains_reach_the_base_rows_only():
    """The shift with a 10 N floor: every planned normal force of every step >= 10 N, and the
    floor binds on the foot about to lift (without it, that foot falls to its own 5 N); the
    lift phase's controller has the phase's gains on the pelvis's rows and the factory's on
    the swing foot's."""
    mech, phases = _weight_shift()
    phases = [dataclasses.replace(phases[0], min_normal=10.0),
              dataclasses.replace(phases[1], base_gains=(30.0, 11.0))]
    made = []

    def factory(m, tr):
        made.append(TrackingController(m, tr, Kp=100.0, Kd=20.0))
        return made[-1]

    res = simulate_gait(mech, phases, factory)
    shift, pm = res.runs[0], res.mechanisms[0]
    normals = shift.contact_wrench[:, 2::6]
    assert normals.min() >= 10.0 - 1e-6 and normals.min() < 10.5
    assert all(c.min_normal == 10.0 for c in pm.contacts)
    own = {c.frame: c.min_normal for c in mech.contact_catalog}
    assert all(c.min_normal == own[c.frame] < 10.0 for c in res.mechanisms[1].contacts)  # (the phase's floor)
    assert max(_conditions(w, pm.contacts) for w in shift.contact_wrench) <= 1e-6
    free = simulate_gait(mech, [_weight_shift()[1][0]], lambda m, tr: TrackingController(m, tr, Kp=100.0, Kd=20.0))
    assert free.runs[0].contact_wrench[:, 2::6].min() < 6.0
    np.testing.assert_array_equal(np.diag(made[1].Kp), [30.0] * 3 + [100.0] * 3)
    np.testing.assert_array_equal(np.diag(made[1].Kd), [11.0] * 3 + [20.0] * 3)
    assert set(res.statuses()) == {"ok"}


def _mujoco_weight_shift(folder, out, *options) -> dict:
    """The metrics of ``projctl simulate FOLDER --plant mujoco --motion weight-shift --duration
    4.5`` with ``options``, after checking the pelvis within 2 mm rms, no foot slipping 1 mm,
    every planned wrench feasible and 99 % of the steps "ok"."""
    import json

    from projctl.apps.cli import main

    pytest.importorskip("mujoco")
    assert main(["simulate", str(folder), *options, "--plant", "mujoco", "--motion", "weight-shift",
                 "--duration", "4.5", "--quiet", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["base_error_rms_m"] < 2e-3 and metrics["foot_slip_max_m"] < 1e-3
    assert metrics["planned_wrench_excess_max_N"] <= 1e-6
    assert metrics["statuses"].get("ok", 0) >= 0.99 * sum(metrics["statuses"].values())
    return metrics


def test_digit_shifts_its_weight_lifts_a_foot_and_sets_it_down_on_mujoco(models_dir, tmp_path):
    """digit_like_2legs_6D from the CLI on MuJoCo's floor, encoders only: the pelvis tracked to
    2 mm rms and 1 cm at most, no foot slipping 1 mm, every planned wrench feasible."""
    metrics = _mujoco_weight_shift(models_dir / "digit_like_2legs_6D", tmp_path / "digit", "--floating",
                                   "--contacts", "foot,foot_left", "--singular-margin", "0.004")
    assert metrics["base_error_max_m"] < 1e-2


def _disney(models_dir, tmp_path):
    """disney_robot on its two feet (a file beside a link to the shared URDF, with the stance
    the search finds, so that the test skips the search)."""
    from projctl.model.files import load_robot

    source = models_dir / "disney_robot"
    folder = tmp_path / "disney"
    folder.mkdir()
    (folder / "robot.urdf").symlink_to(source / "robot.urdf")
    (folder / "robot.yaml").write_text((source / "robot.yaml").read_text() + "\nfloating: true\ncontacts:\n"
                                       "  - {frame: right_foot, type: 6d, sole: [0.15, 0.15]}\n"
                                       "  - {frame: left_foot, type: 6d, sole: [0.15, 0.15]}\n"
                                       "stance: {depth: 0.7973, spread: 1}\n")
    with pytest.warns(UserWarning):  # (its loops close away from the URDF's pose)
        return load_robot(folder)


def test_five_joint_legs_stand_with_the_base_rows_their_legs_can_move(models_dir, tmp_path):
    """disney_robot's legs have five joints: on two flat feet d = 4. Its base task is the
    first choice of 4 of the base's rows, in the order px, py, pz, rz, ry, rx, whose least
    singular value on the tangent space is at least a tenth of the best choice's (every
    choice computed here, from scipy's null space of A and Pinocchio's frame Jacobian); the
    feet stand side by side as in the URDF's pose, the centre of mass over them."""
    import itertools

    import scipy.linalg

    mech = _disney(models_dir, tmp_path)
    q = mech.home
    assert mech.projection(q).d == 4
    model, data = mech.model, mech.model.createData()
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId("base_body"), pin.LOCAL_WORLD_ALIGNED)
    JZ = J @ scipy.linalg.null_space(mech.constraints(q)[1])
    order = [0, 1, 2, 5, 4, 3]
    choices = list(itertools.combinations(order, 4))  # (in the order of preference)
    sigma = [np.linalg.svd(JZ[list(c)], compute_uv=False)[-1] for c in choices]
    task = mech.tasks[mech.task_name()]
    chosen = tuple(sorted(list(task.translation) + [3 + i for i in task.rotation], key=order.index))
    k = choices.index(chosen)
    assert sigma[k] >= 0.1 * max(sigma)
    assert all(s < 0.1 * max(sigma) for s in sigma[:k])  # (no choice before it qualifies)
    assert 1 in task.translation  # (sideways, with the roll it brings)
    pin.framesForwardKinematics(model, data, q)
    feet = [data.oMf[model.getFrameId(f)].translation for f in ("right_foot", "left_foot")]
    assert abs(feet[0][0] - feet[1][0]) < 0.03 and abs(feet[0][2] - feet[1][2]) < 1e-6  # [m]
    com = pin.centerOfMass(model, data, q)
    assert np.linalg.norm((com - np.mean(feet, axis=0))[:2]) < 0.01  # [m]


def test_a_weight_shift_the_legs_cannot_make_is_refused_by_name(models_dir, tmp_path):
    """disney_robot's legs roll its pelvis as it moves sideways and keep the centre of mass
    near the middle: a weight shift onto one foot is refused, with the distance it stays."""
    from projctl.apps.motions import weight_shift

    mech = _disney(models_dir, tmp_path)
    with pytest.raises(InputError, match="cannot carry the weight onto one foot"):
        weight_shift(mech)


def test_five_joint_legs_sway_on_mujoco_within_the_targets(models_dir, tmp_path):
    """disney_robot sways 2 s on MuJoCo's floor (sideways and up, 2 cm), encoders only: the
    pelvis within 2 mm rms, no foot slipping 1 mm, every planned wrench feasible."""
    pytest.importorskip("mujoco")
    from projctl.apps.motions import sway
    from projctl.simulation.gait import contact_summary

    mech = _disney(models_dir, tmp_path)
    res = simulate(mech, TrackingController(mech, sway(mech)), 2.0, plant="mujoco")
    rows = [i for i, u in enumerate(res.task_units) if u == "m"]
    error = np.linalg.norm(res.x[:, rows] - res.x_d[:, rows], axis=1)
    assert np.sqrt(np.mean(error**2)) < 2e-3 and error.max() < 1e-2  # [m]
    feet = contact_summary(res, mech)
    assert feet["foot_slip_max_m"] < 1e-3 and feet["planned_wrench_excess_max_N"] <= 1e-6
    assert set(res.status) == {"ok"}
    assert np.ptp(res.x_d[:, 1]) == pytest.approx(0.04, abs=1e-3)  # (the sideways row swings 4 cm)


@pytest.mark.parametrize("robot", ["biped", "two-leg"])
def test_the_contacts_map_from_the_null_space_equals_the_one_from_w(robot, tmp_path):
    """ContactSet.update_projected, from Z (scipy's null space of A here), A^+'s columns of the
    contacts' rows and the particular acceleration -A^+ Adot q_dot (numpy's pinv), gives the
    conditions G tau <= g and the weighted terms R tau + s of update (W = A M^-1 A^T) to 1e-9
    of their size, at seeded random states; and a controller's planned wrench (its step takes
    the first route) is the W map's at the controller's own torque."""
    import scipy.linalg

    from projctl.model.files import load_robot
    from projctl.model.legged import contact_set

    mech = biped.build() if robot == "biped" else load_robot(two_leg_robot(tmp_path / "robot"))
    rng = np.random.default_rng(3)
    ctrl = TrackingController(mech, Constant(mech.task_value(mech.home)), Kp=100.0, Kd=20.0)
    active = [int(i) for i in mech.active]
    for _ in range(5):
        state = mech.project(mech.home + 0.02 * rng.standard_normal(mech.N), 0.3 * rng.standard_normal(mech.N))
        q, qdot = state.q, state.qdot
        st = mech.evaluate(q, qdot)
        dense, projected = contact_set(mech), contact_set(mech)
        dense.update(st.M, st.h, st.A, st.Adot_qdot, active)
        pinv = np.linalg.pinv(st.A)
        rows = list(projected.contact_rows)
        projected.update_projected(st.M, st.h, scipy.linalg.null_space(st.A), pinv[:, rows], -pinv @ st.Adot_qdot,
                                   active)
        (G0, g0), (G1, g1) = dense.inequalities, projected.inequalities
        scale = max(np.abs(G0).max(), np.abs(g0).max())
        np.testing.assert_allclose(G1, G0, atol=1e-9 * scale)
        np.testing.assert_allclose(g1, g0, atol=1e-9 * scale)
        tau = rng.standard_normal(mech.n)
        np.testing.assert_allclose(projected.wrenches(tau), dense.wrenches(tau), atol=1e-9 * scale)
        out = ctrl.torque(0.0, q, qdot)
        np.testing.assert_allclose(out.contact_wrench, dense.wrenches(out.tau_a), atol=1e-8 * scale)


def test_the_spatial_robot_shifts_its_weight_on_mujoco_within_the_targets(tmp_path):
    """The spatial two-leg robot (a robot file, six-joint legs) shifts its weight, lifts a foot
    3 cm and sets it down on MuJoCo's floor: the steps "ok" (the balance gains on one foot,
    the loaded share in double support), the pelvis within 2 mm rms, no foot slipping 1 mm,
    every planned wrench feasible and each foot on the ground carrying 7.5 % of the weight."""
    from projctl.model.files import load_robot

    folder = two_leg_robot(tmp_path / "robot")
    metrics = _mujoco_weight_shift(folder, tmp_path / "shift")
    weight = pin.computeTotalMass(load_robot(folder).model) * G
    assert metrics["least_normal_force_N"] >= 0.075 * weight - 1e-6


def test_the_legged_benchmark_stands_the_builtins_and_names_what_it_leaves_out(tmp_path):
    """`projctl bench`'s legged rows: the built-in biped and the two-leg test robot always,
    each standing on its two feet at a state that the closures hold; a shared robot that is
    absent is named with the reason, not timed silently."""
    from projctl.apps.bench import SHARED_LEGGED, legged_robots
    from projctl.apps.motions import default_motion

    mechs, skipped = legged_robots(str(tmp_path / "absent"))
    assert [m.name for m in mechs] == ["biped", "two-leg"]
    assert set(skipped) == set(SHARED_LEGGED) and all(why.startswith("no folder") for why in skipped.values())
    for mech in mechs:
        assert len(mech.contacts) == 2
        _, _, q0, _ = default_motion(mech)
        assert np.linalg.norm(mech.phi(q0)) < 1e-9


def _same_mechanism_by_name(mech, back) -> None:
    """``back`` is ``mech`` up to the order of its coordinates (a URDF's tree may list a link's
    children in another order): the same coordinates, motors, contacts and home, and at the
    home with a velocity the same M, h = C q_dot + g and closure Jacobian A, compared by name."""
    assert sorted(back.coordinate_names) == sorted(mech.coordinate_names)
    assert back.active_names == mech.active_names and back.contacts == mech.contacts and back.r == mech.r
    perm = [back.coordinate_names.index(n) for n in mech.coordinate_names]  # back's index of mech's i
    np.testing.assert_allclose(back.home[perm], mech.home, atol=1e-12)
    qd = np.linspace(-0.3, 0.4, mech.N)
    qd_back = np.empty(mech.N)
    qd_back[perm] = qd
    a, b = mech.evaluate(mech.home, qd), back.evaluate(back.home, qd_back)
    scale = max(1.0, float(np.abs(a.M).max()))
    np.testing.assert_allclose(b.M[np.ix_(perm, perm)], a.M, atol=1e-12 * scale)
    np.testing.assert_allclose(b.h[perm], a.h, atol=1e-10 * max(1.0, float(np.abs(a.h).max())))
    np.testing.assert_allclose(back.constraints(back.home)[1][:, perm], mech.constraints(mech.home)[1], atol=1e-12)
    np.testing.assert_allclose(back.task_value(back.home), mech.task_value(mech.home), atol=1e-12)


@pytest.mark.parametrize("name", ["biped", "two-leg"])
def test_export_urdf_writes_a_standing_robot_that_loads_back_the_same(tmp_path, capsys, name):
    """``projctl export --urdf`` of a robot on its feet: the files say ``floating`` (planar for
    the biped) and its ``contacts:``, the URDF's root link carries the base's inertia, and
    they load back as the same mechanism, standing at the same home; the same controller
    gives the same torques and planned wrenches at the home."""
    import yaml

    from projctl.apps.cli import main
    from projctl.model.files import load_robot

    if name == "biped":
        mech, source = biped.build(), "biped"
    else:
        source = two_leg_robot(tmp_path / "source")
        with open(source / "robot.yaml", "a") as f:
            f.write("controller: {kp: 300, kd: 30, singular_margin: 0.005}\n")
        mech = load_robot(source)
        assert mech.controller_gains == {"kp": 300.0, "kd": 30.0, "singular_margin": 0.005}
        source = str(source)
    out = tmp_path / "written"
    assert main(["export", source, str(out), "--urdf"]) == 0
    assert "robot files written" in capsys.readouterr().out
    written = yaml.safe_load((out / "robot.yaml").read_text())
    assert written["floating"] == ("planar" if name == "biped" else True)
    assert [c["frame"] for c in written["contacts"]] == [c.frame for c in mech.contacts]
    assert not any(n.startswith("base_") for n in written["home"])  # (the base stands on the feet)
    back = load_robot(out)
    assert back.controller_gains == mech.controller_gains
    assert pin.computeTotalMass(back.model) == pytest.approx(pin.computeTotalMass(mech.model), rel=1e-14)
    _same_mechanism_by_name(mech, back)
    x = mech.task_value(mech.home)
    outs = [TrackingController(m, Constant(x), Kp=100.0, Kd=20.0).torque(0.0, m.home, np.zeros(m.N)).copy()
            for m in (mech, back)]
    np.testing.assert_allclose(outs[1].tau_a, outs[0].tau_a, atol=1e-9)
    np.testing.assert_allclose(outs[1].contact_wrench, outs[0].contact_wrench, atol=1e-8)
    assert main(["check", str(out)]) == 0


def test_a_shared_robot_on_its_feet_writes_back_the_same_up_to_its_tree_order(models_dir, tmp_path):
    """disney_robot standing (ball joints written as three one-axis joints, a tree whose links'
    children the URDF parser lists in another order): its robot files load back as the same
    mechanism, coordinate by coordinate."""
    from projctl.identification.robotfile import write_robot
    from projctl.model.files import load_robot

    mech = _disney(models_dir, tmp_path)
    back = load_robot(write_robot(mech, tmp_path / "written"))
    _same_mechanism_by_name(mech, back)


def test_a_robot_file_on_a_planar_base_and_a_bad_floating_key(tmp_path):
    """``floating: planar`` stands a robot on a planar base (x, y and the rotation about z);
    any other value than true, false or planar is refused by name."""
    from projctl.model.files import load_robot

    from projctl.identification.robotfile import write_robot
    from projctl.model.frames import ComTask

    folder = tmp_path / "biped"
    built = biped.build()
    built = built.with_model(built.model, tasks={"pelvis": biped.pelvis_task(), "balance": ComTask((0, 1))})
    write_robot(built, folder)
    mech = load_robot(folder)
    assert [mech.coordinate_names[i] for i in base_coordinates(mech)] == ["base_px", "base_py", "base_rz"]
    assert list(mech.tasks) == ["pelvis", "balance"]
    com = pin.centerOfMass(built.model, built.model.createData(), built.home)[:2]  # Pinocchio's, at the home
    np.testing.assert_allclose(mech.task_value(mech.home, "balance"), com, atol=1e-12)
    text = (folder / "robot.yaml").read_text()
    (folder / "robot.yaml").write_text(text.replace("floating: planar", "floating: sideways"))
    with pytest.raises(ModelError, match="floating must be true, false or planar, got 'sideways'"):
        load_robot(folder)


def test_the_legged_benchmark_times_a_standing_sway_whose_every_step_is_ok(tmp_path):
    """The legged rows time the step a standing robot takes: along a closed-loop sway on the
    internal plant, where every step keeps the feet ("ok"), not the contact-unmet fallback of
    encoders held while the command moves on. Each row has its times and their ratios."""
    from projctl.apps.bench import legged_benchmarks

    rows, skipped = legged_benchmarks(1, str(tmp_path / "absent"))
    assert [r["mechanism"] for r in rows] == ["biped", "two-leg"]
    for row in rows:
        assert row["statuses"] == {"ok": 1.0}
        for key in ("update_us", "floor_us", "update_over_floor", "cpp_update_us", "cpp_update_over_bare_cpp"):
            assert np.isfinite(row[key]) and row[key] > 0, key
