"""Joints (projctl.model.joints): every joint of a fixed-base tree written as one-axis joints.
The rewritten tree is checked against Pinocchio's own evaluation of the original one: the same
placements, the same potential and kinetic energy (a second formulation of the same model)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import projctl
from projctl import ModelError
from projctl.model.files import load_description
from projctl.model.joints import chart_margin, needs_rewrite, one_coordinate_model
from projctl.model.mechanism import Mechanism


def _every_joint() -> pin.Model:
    """A serial chain of each joint type projctl rewrites, with bodies of random inertia."""
    rng = np.random.default_rng(3)
    model = pin.Model()
    parent = 0
    joints = [("ball", pin.JointModelSpherical()), ("cont", pin.JointModelRUBY()),
              ("u", pin.JointModelUniversal(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.8]))),
              ("plane", pin.JointModelPlanar()), ("zyx", pin.JointModelSphericalZYX()),
              ("tr", pin.JointModelTranslation()), ("hinge", pin.JointModelRevoluteUnaligned(
                  np.array([0.0, 0.6, 0.8]))), ("slide", pin.JointModelPX())]
    for name, joint in joints:
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.3, 0.3, 3))
        parent = model.addJoint(parent, joint, placement, name)
        L = rng.normal(size=(3, 3))
        inertia = pin.Inertia(rng.uniform(0.5, 2.0), rng.uniform(-0.2, 0.2, 3), L @ L.T + 0.1 * np.eye(3))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", parent, pin.SE3(np.eye(3), np.array([0.1, 0.2, 0.3])), pin.FrameType.OP_FRAME))
    return model


def test_the_rewrite_is_the_same_mechanism():
    model = _every_joint()
    new, chart = one_coordinate_model(model)
    assert new.nq == new.nv == model.nv and not needs_rewrite(new)
    assert [r.exact for r in chart.rewrites] == [False, True, True, True, True, True, True, True]
    rng = np.random.default_rng(0)
    d, dn = model.createData(), new.createData()
    for _ in range(5):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-0.7, 0.7, model.nv))
        v = rng.normal(size=model.nv)
        qn = chart.configuration(q)
        # The velocity of the rewritten coordinates along the same motion, by central differences.
        h = 1e-6
        vn = (chart.configuration(pin.integrate(model, q, h * v)) - chart.configuration(pin.integrate(model, q, -h * v)))
        vn /= 2 * h
        pin.framesForwardKinematics(model, d, q)
        pin.framesForwardKinematics(new, dn, qn)
        np.testing.assert_allclose(dn.oMf[new.getFrameId("tip")].homogeneous, d.oMf[model.getFrameId("tip")].homogeneous,
                                   atol=1e-12)
        np.testing.assert_allclose(pin.computePotentialEnergy(new, dn, qn), pin.computePotentialEnergy(model, d, q),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(pin.computeKineticEnergy(new, dn, qn, vn), pin.computeKineticEnergy(model, d, q, v),
                                   rtol=1e-7)


def test_a_ball_is_three_angles_and_its_chart_margin_is_cos_of_the_middle_one():
    model = _every_joint()
    new, chart = one_coordinate_model(model)
    names = [new.names[j] for j in range(1, new.njoints)]
    assert names[:3] == ["ball_rz", "ball_ry", "ball_rx"] and chart.balls[0] == ("ball_rz", "ball_ry", "ball_rx")
    q = np.zeros(new.nq)
    q[1] = 1.2  # ball_ry
    q[names.index("zyx_ry")] = -0.3
    assert chart_margin(chart, names, q) == pytest.approx(np.cos(1.2), abs=1e-15)
    # At the gimbal lock (middle angle pi/2) the first and last axes align: the ball's three
    # angular Jacobian columns lose a rank (the reason for the margin).
    q[1] = np.pi / 2
    data = new.createData()
    pin.computeJointJacobians(new, data, q)
    J = pin.getJointJacobian(new, data, 3, pin.WORLD)[3:, :3]
    assert np.linalg.matrix_rank(J, tol=1e-9) == 2


def test_a_free_flyer_is_taken_at_the_root_only():
    """A free-flyer root is the floating base's chart (PX, PY, PZ, RZ, RY, RX); a free flyer
    below another joint is refused by name, and a motor on the base's chart is refused."""
    model = pin.Model()
    base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    new, chart = one_coordinate_model(model)
    assert [new.names[j] for j in range(1, new.njoints)] == [f"base_{a}" for a in
                                                              ("px", "py", "pz", "rz", "ry", "rx")]
    assert chart.floating is not None and chart.balls == [("base_rz", "base_ry", "base_rx")]
    model.addJoint(base, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "inner")
    with pytest.raises(ModelError, match="free flyer below another joint"):
        one_coordinate_model(model)
    with pytest.raises(ModelError, match="rewritten as the one-axis joints"):
        Mechanism(_root_only(), ["base"], [])


def _root_only() -> pin.Model:
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    return model


def test_a_mechanism_takes_a_quaternion_model_and_its_home():
    """Stewart's leg-1 ball as Pinocchio's quaternion joint: the home may be given in the
    original coordinates (nq = 22), and a motor must be one axis."""
    mech = projctl.mechanisms.load("stewart")
    original = mech.chart.original
    assert original.nq == 22 and mech.N == 21
    q_original = pin.neutral(original)
    q_original[original.joints[original.getJointId("leg1")].idx_q] = 0.7
    other = Mechanism(original, [f"leg{i}" for i in range(1, 7)], mech.closures, mech.tasks, home=q_original)
    assert other.home.size == 21 and other.home[other.coordinate_names.index("leg1")] == 0.7
    with pytest.raises(ModelError, match="active joint 's1' is a JointModelSpherical.*name one of them"):
        Mechanism(original, ["s1"], mech.closures)


URDF = ('<robot name="r"><link name="base"/>'
        '<link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/>'
        '</inertial></link><link name="tip"/>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin rpy="0.3 0.2 0.1"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        '<joint name="ft" type="fixed"><parent link="l1"/><child link="tip"/><origin xyz="0.3 0.1 0"/></joint></robot>')


@pytest.mark.parametrize("kind, axes", [("SPHERICAL", "zyx"), ("UJOINT_XY", "xy"), ("UJOINT_YZ", "yz"),
                                        ("UJOINT_ZX", "zx"), ("UJOINT_ZY", "zy")])
def test_the_format_conversions_are_revolutes_about_the_named_axes(tmp_path, kind, axes):
    """The collection's conversions: turning sub-joint k alone by a turns the tip by a about the
    named axis of the joint's frame (hand-derived: R_joint * R_axis(a) * tip)."""
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(URDF)
    # A dummy closure keeps the description valid; no motor is needed to read the joints.
    mech = load_description(urdf, {"closed_loop": [], "type": [], "name_mot": [f"j1_r{axes[0]}"],
                                   "joint_name": ["j1"], "joint_type": [kind], "idle": "keep"})
    assert mech.coordinate_names == [f"j1_r{a}" for a in axes]
    R0 = pin.rpy.rpyToMatrix(0.3, 0.2, 0.1)
    tip = np.array([0.3, 0.1, 0.0])
    for k, a in enumerate(axes):
        q = np.zeros(len(axes))
        q[k] = 0.4
        rotated = R0 @ pin.AngleAxis(0.4, np.eye(3)["xyz".index(a)]).matrix() @ tip
        np.testing.assert_allclose(mech.frame_position(q, "tip"), rotated, atol=1e-15)


def test_both_builtins_with_real_joints_agree_with_mujoco():
    """6-UPS Stewart (universal and quaternion ball joints) and the ball-jointed Delta: the
    same closed loop on the internal plant and on MuJoCo (ball joints exported as hinges of one
    body), the platform within 1 mm."""
    pytest.importorskip("mujoco")
    from projctl.apps.motions import default_motion

    for name in ("stewart", "delta-parallelogram"):
        mech = projctl.mechanisms.load(name)
        traj, _, q0, qd0 = default_motion(mech)
        runs = {plant: projctl.simulate(mech, projctl.TrackingController(mech, traj, 400, 40), 0.5, 1000.0, q0, qd0,
                                        plant=plant) for plant in ("internal", "mujoco")}
        assert np.abs(runs["mujoco"].x - runs["internal"].x).max() < 1e-3
        assert runs["internal"].tracking_error.max() < 1e-3


def test_the_ball_jointed_delta_has_one_idle_spin_per_rod():
    from projctl.model.idle import idle_motions

    mech = projctl.mechanisms.load("delta-parallelogram")
    assert len(mech.locked_idle) == 6  # six rods, each free to spin between its two balls
    assert sorted(mech.locked_idle) == sorted(f"rod{leg}{s}_elbow_rz" for leg in (1, 2, 3) for s in "ab")
    proj = mech.projection(mech.home)
    assert (proj.d, mech.n) == (3, 3) and proj.assumption1
    assert idle_motions(mech) == []
    # The platform only translates (the parallelograms): its rotation is still along any motion.
    Z = proj.Z
    data = mech.model.createData()
    pin.computeJointJacobians(mech.model, data, mech.home)
    pin.updateFramePlacements(mech.model, data)
    J = pin.getFrameJacobian(mech.model, data, mech.model.getFrameId("platform"), pin.LOCAL_WORLD_ALIGNED)
    assert np.abs(J[3:] @ Z).max() < 1e-9 * np.abs(J[:3] @ Z).max()


def test_check_names_the_rewritten_joints_and_the_ball_chart(capsys):
    from projctl.apps.cli import main

    assert main(["check", "stewart", "--samples", "20", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "joints written as one-axis joints: 6 Universal, 1 Spherical (1 ball joints as three angles" in out
    assert "ball joints: smallest cos of a middle angle" in out
    # On the ball-jointed delta every elbow ball has its spin locked (a universal joint then):
    # only the platform's ball counts, |cos| of its middle angle.
    mech = projctl.mechanisms.load("delta-parallelogram")
    q = mech.home.copy()
    q[mech.coordinate_names.index("platform_ball_ry")] = 1.1
    assert chart_margin(mech.chart, mech.coordinate_names, q) == pytest.approx(abs(np.cos(1.1)), abs=1e-15)


def test_urdf_joint_types_load_or_are_refused_by_name(tmp_path):
    """A URDF 'planar' joint loads as three one-axis joints (the tip where Pinocchio's planar
    joint puts it); a 'floating' joint inside the tree is refused (a floating base is a root)."""
    link = ('<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" '
            'ixz="0" iyz="0"/></inertial></link>')
    urdf = ('<robot name="r"><link name="base"/>' + link.format(n="l1") + link.format(n="l2")
            + '<joint name="m" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
            '<joint name="p" type="{kind}"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>'
            '<axis xyz="0 0 1"/></joint><link name="tip"/><joint name="ft" type="fixed"><parent link="l2"/>'
            '<child link="tip"/><origin xyz="0.2 0.1 0"/></joint></robot>')
    path = tmp_path / "robot.urdf"
    path.write_text(urdf.format(kind="planar"))
    # (idle: keep, since with no closure and no frame task the last rotation moves nothing that matters)
    mech = load_description(path, {"closed_loop": [], "type": [], "name_mot": ["m"], "idle": "keep"})
    assert mech.coordinate_names == ["m", "p_px", "p_py", "p_rz"]
    original = pin.buildModelFromUrdf(str(path))
    q = np.array([0.3, 0.1, -0.2, np.cos(0.7), np.sin(0.7)])  # Pinocchio's planar: x, y, cos, sin
    data = original.createData()
    pin.framesForwardKinematics(original, data, q)
    np.testing.assert_allclose(mech.frame_position(np.array([0.3, 0.1, -0.2, 0.7]), "tip"),
                               data.oMf[original.getFrameId("tip")].translation, atol=1e-15)
    path.write_text(urdf.format(kind="floating"))
    with pytest.raises(ModelError, match="free flyer below another joint"):
        load_description(path, {"closed_loop": [], "type": [], "name_mot": ["m"]})
