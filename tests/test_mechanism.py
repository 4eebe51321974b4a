"""Mechanism models: every evaluated quantity against finite differences, Pinocchio identities
and a hand-derived closed form of the paper's mechanism."""

from __future__ import annotations


import numpy as np
import pinocchio as pin
import pytest

import projctl
import projctl.mechanisms as builtins
from projctl import AssemblyError, AssumptionError, InputError, ModelError
from projctl.model.diagnostics import diagnose_workspace, require_assumption1
from projctl.model.files import load_description, load_robot
from projctl.model import Closure, FrameTask
from projctl.mechanisms import aghili_slider
from projctl.mechanisms.planar import Link, PlanarBuilder

EPS = 1e-6


BUILTINS = projctl.mechanisms.names()


@pytest.mark.parametrize("name", BUILTINS + ["weld"])
def test_A_and_drifts_against_finite_differences(name, off_manifold_state, weld_mechanism):
    mech = weld_mechanism() if name == "weld" else builtins.load(name)
    for seed in range(3):
        q, qdot = off_manifold_state(mech, seed)
        s = mech.evaluate(q, qdot)
        # A = dphi/dq by central differences
        A_fd = np.column_stack([(mech.phi(q + EPS * e) - mech.phi(q - EPS * e)) / (2 * EPS) for e in np.eye(mech.N)])
        np.testing.assert_allclose(s.A, A_fd, atol=1e-7)
        # Adot qdot = d/dt (A(q + t qdot)) qdot
        Ap = mech.evaluate(q + EPS * qdot, qdot).A
        Am = mech.evaluate(q - EPS * qdot, qdot).A
        np.testing.assert_allclose(s.Adot_qdot, (Ap - Am) @ qdot / (2 * EPS), atol=1e-6)
        for tname in mech.tasks:
            t = s.tasks[tname]
            L_fd = np.column_stack([(mech.task_value(q + EPS * e, tname) - mech.task_value(q - EPS * e, tname))
                                    / (2 * EPS) for e in np.eye(mech.N)])
            np.testing.assert_allclose(t.Lambda, L_fd, atol=1e-7)
            Lp = mech.evaluate(q + EPS * qdot, qdot).tasks[tname].Lambda
            Lm = mech.evaluate(q - EPS * qdot, qdot).tasks[tname].Lambda
            np.testing.assert_allclose(t.Lambdadot_qdot, (Lp - Lm) @ qdot / (2 * EPS), atol=1e-6)


@pytest.mark.parametrize("name", BUILTINS)
def test_dynamics_against_rnea(name, off_manifold_state):
    mech = builtins.load(name)
    q, qdot = off_manifold_state(mech, 7)
    s = mech.evaluate(q, qdot)
    data = mech.model.createData()
    zero = np.zeros(mech.N)
    g = pin.rnea(mech.model, data, q, zero, zero)
    h = pin.rnea(mech.model, data, q, qdot, zero)
    np.testing.assert_allclose(s.g, g, atol=1e-12)
    np.testing.assert_allclose(s.h, h, atol=1e-12)
    qdd = np.random.default_rng(1).standard_normal(mech.N)
    np.testing.assert_allclose(s.M @ qdd + s.h, pin.rnea(mech.model, data, q, qdot, qdd), atol=1e-10)
    np.testing.assert_allclose(s.M, s.M.T, atol=0)


def test_paper_mechanism_closed_form():
    """Hand-derived planar kinematics of experiment.md: y_B, theta_B, x_A, y_A and their Jacobians."""
    mech = builtins.load("aghili-slider")
    L = [0.30, 0.20, 0.12, 0.05]
    a = np.hypot(0.15, 0.12)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 4)
        th = np.cumsum(q)
        yB = sum(L[i] * np.sin(th[i]) for i in range(4))
        xA = L[0] * np.cos(th[0]) + a * np.cos(th[1])
        yA = L[0] * np.sin(th[0]) + a * np.sin(th[1])
        wrapped = (th[3] - np.arctan2(-4, 3) + np.pi) % (2 * np.pi) - np.pi
        phi_ref = np.array([yB - aghili_slider.Y_S, wrapped])
        np.testing.assert_allclose(mech.phi(q), phi_ref, atol=1e-12)
        np.testing.assert_allclose(mech.task_value(q), [xA, yA], atol=1e-12)
        # dy_B/dq_j = sum_{i >= j} L_i cos(theta_i); dtheta/dq = 1
        A_ref = np.array([[sum(L[i] * np.cos(th[i]) for i in range(j, 4)) for j in range(4)], [1.0, 1, 1, 1]])
        s = mech.evaluate(q, np.zeros(4))
        np.testing.assert_allclose(s.A, A_ref, atol=1e-12)
        Lam_ref = np.array([[-L[0] * np.sin(th[0]) - a * np.sin(th[1]), -a * np.sin(th[1]), 0, 0],
                            [L[0] * np.cos(th[0]) + a * np.cos(th[1]), a * np.cos(th[1]), 0, 0]])
        np.testing.assert_allclose(s.task().Lambda, Lam_ref, atol=1e-12)


def test_paper_home_pose_and_right_end_singularity():
    mech = builtins.load("aghili-slider")
    np.testing.assert_allclose(mech.home, aghili_slider.Q0, atol=1e-8)
    np.testing.assert_allclose(mech.task_value(mech.home), [0.001954532, 0.12], atol=1e-8)
    # At q1 = q4 = 0 (right end of the stroke) the mechanism is not redundant: Z_a loses
    # nothing but the minimum-norm torque is unique; x_A = 0.15 there.
    q = mech.project(np.array([0.0, 2.0, 2.0, 0.0])).q
    assert mech.projection(q).d == 2


@pytest.mark.parametrize("name", BUILTINS)
def test_assembly_round_trip(name):
    mech = builtins.load(name)
    rng = np.random.default_rng(0)
    proj = mech.projection(mech.home)
    q_true = mech.project(mech.home + 0.1 * proj.Z @ rng.standard_normal(proj.d)).q
    # A consistent velocity (with r > m not every q_a_dot is one).
    qdot_true = mech.projection(q_true).Z @ rng.standard_normal(proj.d)
    qdot_a = qdot_true[mech.active]
    q, qdot = mech.assemble(q_true[mech.active], guess=mech.home, qdot_a=qdot_a)
    np.testing.assert_allclose(q, q_true, atol=1e-8)
    assert np.linalg.norm(mech.phi(q)) < 1e-10
    s = mech.evaluate(q, qdot)
    np.testing.assert_allclose(s.A @ qdot, 0.0, atol=1e-10)
    np.testing.assert_allclose(qdot, qdot_true, atol=1e-10)


def test_project_gives_consistent_velocity():
    mech = builtins.load("three-leg")
    rng = np.random.default_rng(2)
    q, qdot = mech.project(mech.home + 0.05 * rng.standard_normal(mech.N), rng.standard_normal(mech.N))
    s = mech.evaluate(q, qdot)
    assert np.linalg.norm(s.phi) < 1e-10
    np.testing.assert_allclose(s.A @ qdot, 0, atol=1e-10)


def test_assembly_failure_is_clear():
    mech = builtins.load("five-bar")
    with pytest.raises(AssemblyError, match="q_a"):
        mech.assemble(np.array([np.pi, 0.0]))  # legs point away from each other: out of reach


def test_file_route_equals_code_route(tmp_path, off_manifold_state, slider_robot_files):
    """The paper mechanism written as URDF + YAML (our extension) gives the same numbers."""
    mech = builtins.load("aghili-slider")
    slider_robot_files(tmp_path)
    fm = load_robot(tmp_path)
    q, qdot = off_manifold_state(mech, 4)
    s1, s2 = mech.evaluate(q, qdot), fm.evaluate(q, qdot)
    for attr in ("M", "Cqdot", "g", "phi", "A", "Adot_qdot"):
        np.testing.assert_allclose(getattr(s2, attr), getattr(s1, attr), atol=1e-12, err_msg=attr)
    np.testing.assert_allclose(s2.task().x, s1.task().x, atol=1e-12)
    np.testing.assert_allclose(s2.task().Lambdadot_qdot, s1.task().Lambdadot_qdot, atol=1e-12)


@pytest.mark.parametrize(
    "folder, d, n, underactuated, dependent_rows",
    [
        ("5bar_linkage", 3, 2, True, True),
        ("5bar_linkage_iso3d", 2, 2, False, False),
        ("5bar_linkage_iso6d", 2, 2, False, False),
        ("robot_delta", 5, 2, True, True),
        ("cassie_like", 7, 5, True, False),
        ("digit_like", 9, 6, True, False),
    ],
)
def test_real_models_load_and_diagnose(folder, d, n, underactuated, dependent_rows, models_dir):
    mech = load_robot(models_dir / folder, idle="keep")  # as published: the rods' spins kept
    assert np.linalg.norm(mech.phi(mech.home)) < 1e-9, mech.assembly_note
    proj = mech.projection(mech.home)
    # Independent rank count of A at home.
    assert proj.d == mech.N - np.linalg.matrix_rank(proj.A, tol=1e-8) == d
    assert proj.n == n
    assert (proj.rank < proj.r) == dependent_rows
    assert (proj.d > proj.n) == underactuated
    assert proj.assumption1 == (not underactuated)
    if underactuated:
        with pytest.raises(AssumptionError, match="underactuated"):
            require_assumption1(mech, proj, "control")


def test_bad_models():
    b = PlanarBuilder()
    b.chain([Link(0.3, 1.0), Link(0.3, 1.0)], ["a", "b"])
    with pytest.raises(ModelError, match="unknown joint"):
        b.build(active=["zz"], closures=[])
    with pytest.raises(ModelError, match="unknown frame"):
        b.build(active=["a"], closures=[Closure("nowhere", None, translation=(0,))])
    # The degrees of freedom are checked at the first evaluation (construction evaluates nothing).
    locked = b.build(active=["a"], closures=[Closure("b_tip", None, translation=(0, 1),
                                                     target=pin.SE3(np.eye(3), np.array([0.3, 0.3, 0])))],
                     home=np.array([0.5, 0.5]))
    with pytest.raises(ModelError, match="d = 0"):
        locked.evaluate(np.array([0.5, 0.5]), np.zeros(2))
    with pytest.raises(ModelError, match="d = 0"):  # and again: a failed check leaves no evaluator behind
        locked.phi(np.array([0.5, 0.5]))
    too_big = b.build(active=["a"], closures=[Closure("b_tip", None, translation=(0,))],
                      tasks={"t": FrameTask("b_tip", translation=(0, 1))}, home=np.array([0.5, 0.5]))
    with pytest.raises(ModelError, match="components"):
        too_big.projection(too_big.home)
    with pytest.raises(ModelError, match="distinct axis"):
        Closure("b_tip", None, translation=(0, 3))
    mech = b.build(active=["a"], closures=[Closure("b_tip", None, translation=(0,))], home=np.array([0.5, 0.5]))
    with pytest.raises(InputError, match="q must have length 2"):
        mech.evaluate(np.zeros(3), np.zeros(2))
    with pytest.raises(InputError, match="NaN"):
        mech.evaluate(np.array([0.0, np.nan]), np.zeros(2))
    # Passive joint not determined: a free passive joint with no closure acting on it.
    free = PlanarBuilder()
    free.chain([Link(0.3, 1.0), Link(0.3, 1.0), Link(0.2, 1.0)], ["a", "b", "c"])
    m2 = free.build(active=["a"], closures=[Closure("b_tip", None, translation=(1,))], home=np.full(3, 0.5))
    with pytest.raises(AssumptionError, match="'c'"):
        require_assumption1(m2, m2.projection(m2.home), "control")


def test_unsupported_conversion(tmp_path):
    # A one-joint URDF of our own: the check must not depend on the shared models folder.
    urdf = tmp_path / "robot.urdf"
    urdf.write_text('<robot name="r"><link name="base"/><link name="l"/><joint name="x" type="revolute">'
                    '<parent link="base"/><child link="l"/><axis xyz="0 0 1"/>'
                    '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')
    with pytest.raises(ModelError, match=r"motors \['x'\] are converted to multi-axis joints"):
        load_description(urdf,
                         {"closed_loop": [], "type": [], "name_mot": ["x"], "joint_name": ["x"],
                          "joint_type": ["SPHERICAL"]})


def test_workspace_diagnostics_on_builtins():
    for name in BUILTINS:
        rows = diagnose_workspace(builtins.load(name), samples=6)
        assert len(rows) >= 2
        for row in rows:
            assert row.phi_norm < 1e-9
            assert row.assumption1 and row.task_margin > 0


@pytest.mark.parametrize("name", BUILTINS + ["weld"])
def test_compiled_evaluation_equals_straightforward_one(name, off_manifold_state, weld_mechanism):
    """The kernel path against projctl.reference.evaluate (Pinocchio getters and numpy per map,
    classical accelerations instead of spatial ones)."""
    from projctl.testing import reference

    mech = weld_mechanism() if name == "weld" else builtins.load(name)
    for seed in range(3):
        q, qdot = off_manifold_state(mech, seed)
        fast, ref = mech.evaluate(q, qdot), reference.evaluate(mech, q, qdot)
        for attr in ("M", "Cqdot", "g", "phi", "A", "Adot_qdot"):
            np.testing.assert_allclose(getattr(fast, attr), getattr(ref, attr), atol=1e-11, err_msg=attr)
        for tname in mech.tasks:
            for attr in ("x", "Lambda", "Lambdadot_qdot"):
                np.testing.assert_allclose(getattr(fast.tasks[tname], attr), getattr(ref.tasks[tname], attr),
                                           atol=1e-11, err_msg=f"{tname}.{attr}")


def test_assemble_keeps_the_guess_branch_and_wraps_the_angles():
    """A 0.8 rad move of the five-bar's motors from home: the passive angles stay on home's branch
    and within pi of it (they came back unwrapped, 17 rad away, before)."""
    mech = builtins.load("five-bar")
    q_a = mech.home[mech.active] + np.array([-0.8, 0.4])
    q = mech.assemble(q_a).q
    assert np.linalg.norm(mech.phi(q)) < 1e-10
    assert np.all(np.abs(q[mech.passive] - mech.home[mech.passive]) <= np.pi)
    # The same branch: moving back along the same path returns to home exactly.
    back = mech.assemble(mech.home[mech.active], guess=q).q
    np.testing.assert_allclose(back, mech.home, atol=1e-8)


def test_four_rrr_geometry():
    """The 4RRR: N = 9 (leg 1 carries the platform), three point closures, four motors, d = 3;
    closed at home, with the platform's centre at the origin and its frame aligned with the world."""
    mech = projctl.mechanisms.load("four-rrr")
    assert (mech.N, mech.n, mech.m, mech.r) == (9, 4, 5, 6)
    proj = mech.projection(mech.home)
    assert (proj.d, proj.redundancy) == (3, 1)
    assert np.linalg.norm(mech.phi(mech.home)) < 1e-12
    np.testing.assert_allclose(mech.task_value(mech.home), [0.0, 0.0, 0.0], atol=1e-12)
    # The attachment points lie on a circle of the platform radius about the centre, 90 deg apart.
    r = mech.params.platform_radius
    pts = [mech.frame_position(mech.home, f"p{j}_tip") for j in (1, 2, 3, 4)]
    for a, b in zip(pts, pts[1:] + pts[:1]):
        assert np.linalg.norm(a) == pytest.approx(r, abs=1e-12)
        assert np.linalg.norm(a - b) == pytest.approx(r * np.sqrt(2.0), abs=1e-12)
    assert proj.assumption1_margin > 0.05 and proj.actuation_margin > 0.1


def test_internal_forces_are_named_and_balance_the_internal_torques():
    mech = projctl.mechanisms.load("four-rrr")
    (entry,) = mech.internal_forces(mech.home)  # redundancy one
    motors = np.array([entry[f"motor {name}"] for name in mech.active_names])
    lam = np.array([entry[f"closure {lab}"] for lab in mech.constraint_labels])
    assert len(mech.constraint_labels) == mech.r
    st = mech.evaluate(mech.home, np.zeros(mech.N), tasks=False)
    tau = np.zeros(mech.N)
    tau[mech.active] = motors
    np.testing.assert_allclose(st.A.T @ lam, tau, atol=1e-10)  # the closures carry it
    np.testing.assert_allclose(np.linalg.norm(motors), 1.0, atol=1e-12)
    assert projctl.mechanisms.load("five-bar").internal_forces(projctl.mechanisms.load("five-bar").home) == []


@pytest.mark.parametrize("folder, idle", [("5bar_linkage", 1), ("robot_delta", 3), ("cassie_like", 2),
                                          ("digit_like", 3), ("talos_like", 1), ("5bar_linkage_iso3d", 0)])
def test_idle_motions_are_locked_and_the_robot_is_controllable(folder, idle, models_dir):
    """The collection's rods spin about their own axes; one locked joint per spin leaves d = n
    (an independent rank count of A), and Assumption 1 holds."""
    from projctl.model.idle import idle_motions

    kept = load_robot(models_dir / folder, idle="keep")
    motions = idle_motions(kept)
    assert len(motions) == idle
    for m in motions:  # each keeps the loops closed and moves no motor
        st = kept.evaluate(kept.home, np.zeros(kept.N), tasks=False)
        np.testing.assert_allclose(st.A @ m.velocity, 0.0, atol=1e-9)
        np.testing.assert_allclose(m.velocity[kept.active], 0.0, atol=1e-12)
        assert m.joints and m.description.startswith("idle spin")
    mech = load_robot(models_dir / folder)
    assert len(mech.locked_idle) == idle and mech.N == kept.N - idle
    proj = mech.projection(mech.home)
    assert proj.d == mech.N - np.linalg.matrix_rank(proj.A, tol=1e-8) == mech.n
    assert proj.assumption1
    assert np.linalg.norm(mech.phi(mech.home)) < 1e-9


def test_a_rod_spinning_about_its_axis_is_idle(tmp_path):
    """A motor arm whose tip carries a rod on a three-axis joint, the rod's end held at a point
    of the motor's axis: the arm turns (a cone), and the rod can spin about its own axis, which
    moves nothing. That spin is found and named, its angular velocity lies along the rod, and
    locking one joint leaves d = n; the motor's own motion is not idle."""
    from projctl.model.idle import idle_motions

    h = float(np.sqrt(0.4**2 - 0.3**2))
    inertia = ('<inertial><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
               '</inertial>')
    joint = ('<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><origin xyz="{o}"/>'
             '<axis xyz="{a}"/><limit lower="-10" upper="10" effort="10" velocity="10"/></joint>')
    urdf = ('<robot name="cone"><link name="base"/>' + "".join(f'<link name="{k}">{inertia}</link>' for k in
                                                              ("arm", "s0", "s1", "rod"))
            + joint.format(n="motor", p="base", c="arm", o="0 0 0", a="0 0 1")
            + joint.format(n="sx", p="arm", c="s0", o="0.3 0 0", a="1 0 0")
            + joint.format(n="sy", p="s0", c="s1", o="0 0 0", a="0 1 0")
            + joint.format(n="sz", p="s1", c="rod", o="0 0 0", a="0 0 1")
            + '<link name="rod_end"/><joint name="fe" type="fixed"><parent link="rod"/><child link="rod_end"/>'
              '<origin xyz="0 0 0.4"/></joint></robot>')
    alpha = float(np.arctan2(-0.3, h))  # about y, taking z onto the rod, from the tip to (0, 0, h)
    (tmp_path / "robot.urdf").write_text(urdf)
    (tmp_path / "robot.yaml").write_text(
        "name_mot: [motor]\nclosures:\n  - frame: rod_end\n    translation: [0, 1, 2]\n"
        f"    target: {{xyz: [0, 0, {h}]}}\nhome: [0.0, 0.0, {alpha}, 0.3]\n")
    kept = load_robot(tmp_path, idle="keep")
    proj = kept.projection(kept.home)
    assert (proj.d, kept.n) == (2, 1) and not proj.assumption1  # the cone and the spin, one motor
    (spin,) = idle_motions(kept)
    model, data = kept.model, kept.model.createData()
    pin.computeJointJacobians(model, data, kept.home)
    pin.updateFramePlacements(model, data)
    rod_joint = model.getJointId("sz")
    w = pin.getJointJacobian(model, data, rod_joint, pin.LOCAL_WORLD_ALIGNED)[3:] @ spin.velocity
    rod = data.oMf[model.getFrameId("rod_end")].translation - data.oMi[rod_joint].translation
    assert np.linalg.norm(np.cross(w, rod)) < 1e-8 * np.linalg.norm(w) * np.linalg.norm(rod)
    locked = load_robot(tmp_path)  # the default: one joint per idle motion locked at home
    assert len(locked.locked_idle) == 1
    lp = locked.projection(locked.home)
    assert (lp.d, locked.n) == (1, 1) and lp.assumption1


@pytest.mark.parametrize("folder, expected", [("5bar_linkage", "idle motions (handled)"),
                                              ("5bar_linkage_iso3d", "assembled and controllable"),
                                              ("robot_delta", "near singular")])
def test_check_verdicts(folder, expected, models_dir):
    from projctl.model.diagnostics import diagnose_workspace, verdict

    mech = load_robot(models_dir / folder)
    kind, detail = verdict(mech, diagnose_workspace(mech, samples=3))
    assert kind == expected and detail
    kept = load_robot(models_dir / folder, idle="keep")
    if kept.locked_idle == [] and mech.locked_idle:
        assert verdict(kept, diagnose_workspace(kept, samples=2))[0] == "underactuated"


def test_the_reachable_workspace_is_spread_and_closed():
    """Motor positions drawn over the workspace, a tree grown from home in steps the
    continuation can follow: every configuration closes the loop, the motors span the range
    drawn (not a cloud around home, as the random walk's were), and a seed repeats it."""
    from projctl.model.diagnostics import MOTOR_SPAN, sample_reachable

    mech = builtins.load("five-bar")
    qs, dropped = sample_reachable(mech, samples=80, seed=3)
    assert len(qs) + dropped == 80 and len(qs) > 40
    np.testing.assert_array_equal(qs[0], mech.home)
    for q in qs:
        assert np.linalg.norm(mech.phi(q)) < 1e-8
    spread = np.ptp(np.array([q[mech.active] for q in qs]), axis=0)
    assert np.all(spread > 0.6 * 2 * MOTOR_SPAN)
    again, _ = sample_reachable(mech, samples=80, seed=3)
    np.testing.assert_array_equal(np.array(again), np.array(qs))
