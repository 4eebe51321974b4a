"""Robot files (projctl.model.files): every broken file is refused with a ModelError naming the
file, the key and, where the parser gives one, the line."""

from __future__ import annotations

import numpy as np
import pytest

from projctl import AssemblyError, ModelError
from projctl.model.files import load_robot

URDF = ('<robot name="r"><link name="base"/>'
        '<link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
        '</inertial></link>'
        '<link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
        '</inertial></link>'
        '<joint name="j1" type="{type1}"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        '<link name="tip"/><joint name="ft" type="fixed"><parent link="l2"/><child link="tip"/>'
        '<origin xyz="0.3 0 0"/></joint></robot>')

GOOD = "name_mot: [j1]\nclosures:\n  - frame: tip\n    translation: [1]\n    target: {xyz: [0, 0.3, 0]}\n" \
       "tasks:\n  x: {frame: tip, translation: [0]}\nhome: [0.5, 1.0]\n"


def _robot(tmp_path, yaml_text: str, urdf: str | None = None, type1: str = "revolute"):
    (tmp_path / "robot.urdf").write_text(URDF.format(type1=type1) if urdf is None else urdf)
    (tmp_path / "robot.yaml").write_text(yaml_text)
    return tmp_path


def test_a_good_file_loads(tmp_path):
    mech = load_robot(_robot(tmp_path, GOOD))
    assert (mech.N, mech.n, mech.r) == (2, 1, 1)
    assert np.linalg.norm(mech.phi(mech.home)) < 1e-10


@pytest.mark.parametrize("text, match", [
    ("- a\n- b\n", "must be a mapping"),
    ("name_mot: [j1\nclosed_loop: 3\n", r"robot.yaml:\d+: not valid YAML"),
    ("name_mot: [j1]\nclosed_loop: [[tip]]\ntype: [3d]\n", r"robot.yaml:2: closed_loop\[0\] must be a pair"),
    ("name_mot: [j1]\ntasks:\n  x: {translation: [0]}\n", r"robot.yaml:2: tasks.x needs 'frame"),
    ("name_mot: [j1]\nclosures: 5\n", r"robot.yaml:2: closures must be a list"),
    ("name_mot: [j1]\ngravity: [0, -9.81]\n", r"robot.yaml:2: gravity must be 3 finite numbers"),
    ("name_mot: [j1]\nclosed_loop: []\ntype: [3d]\n", r"robot.yaml:3: type must have one entry per"),
    ("closed_loop: []\n", "name_mot"),
    ("name_mot: [j1]\nhome: [1, 2, 3]\n", "home must be 2 finite numbers"),
    ("name_mot: [j1]\nclosures:\n  - frame: nowhere\n", "unknown frame 'nowhere'"),
    ("name_mot: [j9]\n", "unknown joint 'j9'"),
    ("name_mot: [j1]\njoint_name: [j2]\njoint_type: [HELICAL]\n", r"robot.yaml:\d+: joint_type: unknown joint type 'HELICAL'"),
    ("name_mot: [j1]\njoint_name: [j1]\njoint_type: [SPHERICAL]\n", r"motors \['j1'\] are converted to multi-axis"),
])
def test_broken_descriptions_name_the_file_and_key(tmp_path, text, match):
    with pytest.raises(ModelError, match=match) as info:
        load_robot(_robot(tmp_path, text))
    assert "robot.yaml" in str(info.value)


def test_a_single_motor_name_is_a_list_of_one(tmp_path):
    mech = load_robot(_robot(tmp_path, GOOD.replace("name_mot: [j1]", "name_mot: j1")))
    assert mech.active_names == ["j1"]


@pytest.mark.parametrize("urdf, match", [("this is not xml", "robot.urdf: not a URDF"),
                                         ("<robot name='r'><link name='a'/><joint name='j'/></robot>", "robot.urdf")])
def test_a_broken_urdf_is_a_model_error(tmp_path, urdf, match):
    with pytest.raises(ModelError, match=match):
        load_robot(_robot(tmp_path, GOOD, urdf=urdf))


def test_a_continuous_joint_is_one_angle(tmp_path):
    """A URDF 'continuous' joint (Pinocchio: cos and sin, nq = 2, nv = 1) is the angle of a
    revolute joint: the tip is where the revolute arm puts it (the same file with 'revolute')."""
    cont = load_robot(_robot(tmp_path, GOOD, type1="continuous"))
    rev = load_robot(_robot(tmp_path, GOOD))
    assert cont.N == rev.N == 2 and cont.model.nq == 2 and cont.revolute.all()
    assert cont.chart is not None and cont.chart.changed[0].kind == "JointModelRUBZ"
    q = np.array([2.5, -1.0])
    np.testing.assert_allclose(cont.frame_position(q, "tip"), rev.frame_position(q, "tip"), atol=1e-15)


def test_a_home_pose_that_cannot_be_assembled_is_refused(tmp_path):
    # The tip cannot reach y = 2 m (the arm is 0.6 m long): the loop stays open, 2 - 0.443 m at home.
    text = GOOD.replace("target: {xyz: [0, 0.3, 0]}", "target: {xyz: [0, 2.0, 0]}")
    with pytest.raises(AssemblyError, match=r"home pose cannot be assembled: at the file's home the open loops are closure 0 "
                                            r"\|\|phi\|\| = 1\.56.*the geometry does not close"):
        load_robot(_robot(tmp_path, text))


def test_missing_files(tmp_path):
    with pytest.raises(ModelError, match="no robot.yaml"):
        load_robot(tmp_path)
    (tmp_path / "robot.yaml").write_text(GOOD)
    with pytest.raises(ModelError, match="URDF file not found"):
        load_robot(tmp_path)
    with pytest.raises(ModelError, match="path"):
        load_robot(3)


def test_a_trajectory_in_the_robot_file_is_the_default_motion(tmp_path):
    from projctl.apps.motions import default_motion
    from projctl.control import Waypoints

    text = GOOD + "trajectory: {waypoints: [[0.3], [0.35]], durations: [0.5]}\n"
    mech = load_robot(_robot(tmp_path, text))
    motion = default_motion(mech)
    assert isinstance(motion.trajectory, Waypoints)
    np.testing.assert_allclose(motion.setpoint, [0.35])
    with pytest.raises(ModelError, match=r"robot.yaml:\d+: trajectory must be"):
        load_robot(_robot(tmp_path, GOOD + "trajectory: 3\n"))


# A three-joint planar arm closed at its tip by a point closure on a vertical line (d = 2).
URDF3 = ('<robot name="r3"><link name="base"/>'
         + "".join(f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
                   'ixy="0" ixz="0" iyz="0"/></inertial></link>' for i in (1, 2, 3))
         + '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
           '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
           '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>'
           '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
           '<joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.25 0 0"/>'
           '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
           '<link name="tip"/><joint name="ft" type="fixed"><parent link="l3"/><child link="tip"/>'
           '<origin xyz="0.2 0 0"/></joint></robot>')


def test_fixed_conversion_locks_the_joint_at_its_neutral_value(tmp_path):
    """joint_type FIXED: the tip of the reduced arm is where the full arm puts it with that
    joint at 0 (pinocchio's forward kinematics of the unreduced model: a second formulation)."""
    import pinocchio as pin

    text = ("name_mot: [j1]\njoint_name: [j2]\njoint_type: [FIXED]\n"
            "tasks:\n  x: {frame: tip, translation: [0, 1]}\nhome: [0.4, 0.3]\n")
    mech = load_robot(_robot(tmp_path, text, urdf=URDF3))
    assert mech.N == 2 and "j2" not in mech.coordinate_names
    full = pin.buildModelFromUrdf(str(tmp_path / "robot.urdf"))
    data = full.createData()
    q = np.array([0.4, 0.0, 0.3])  # j2 locked at 0
    pin.framesForwardKinematics(full, data, q)
    np.testing.assert_allclose(mech.frame_position(np.array([0.4, 0.3]), "tip"),
                               data.oMf[full.getFrameId("tip")].translation, atol=1e-12)
    with pytest.raises(ModelError, match=r"motors \['j1'\] are converted to FIXED"):
        load_robot(_robot(tmp_path, "name_mot: [j1]\njoint_name: [j1]\njoint_type: [FIXED]\n", urdf=URDF3))
    # The collection's loader passes over a name the URDF does not have; projctl too, with a warning.
    with pytest.warns(UserWarning, match=r"joint_name: the URDF has no joint 'nope'; its conversion to FIXED is "
                                         "ignored"):
        load_robot(_robot(tmp_path, "name_mot: [j1]\njoint_name: [nope]\njoint_type: [FIXED]\n"
                          "tasks:\n  x: {frame: tip, translation: [0, 1]}\nhome: [0.4, 0.3, 0.3]\n", urdf=URDF3))


def test_unknown_keys_are_named_in_a_warning(tmp_path):
    with pytest.warns(UserWarning, match=r"keys projctl does not read, ignored: \['colour', 'taks'\]"):
        load_robot(_robot(tmp_path, GOOD + "taks: {}\ncolour: red\n"))


def test_without_tasks_the_motors_are_the_task(tmp_path):
    # Two motors on the three-joint arm closed by a vertical line at its tip: d = 2 = n.
    text = ("name_mot: [j1, j2]\nclosures:\n  - frame: tip\n    translation: [0]\n"
            "    target: {xyz: [0.5, 0, 0]}\nhome: [0.3, -0.5, 0.4]\n")
    mech = load_robot(_robot(tmp_path, text, urdf=URDF3))
    task = mech.tasks["motors"]
    assert list(mech.tasks) == ["motors"] and task.coordinates == tuple(int(c) for c in mech.active)
    np.testing.assert_allclose(mech.task_value(mech.home), mech.home[mech.active], atol=0)
    # Three motors for two degrees of freedom: the two whose rows of Z are best conditioned.
    three = load_robot(_robot(tmp_path, text.replace("[j1, j2]", "[j1, j2, j3]"), urdf=URDF3))
    proj = three.projection(three.home)
    chosen = list(three.tasks["motors"].coordinates)
    assert len(chosen) == proj.d == 2
    sigma = {tuple(c): np.linalg.svd(proj.Z[list(c)], compute_uv=False)[-1]
             for c in ([0, 1], [0, 2], [1, 2])}
    assert np.linalg.svd(proj.Z[chosen], compute_uv=False)[-1] == pytest.approx(max(sigma.values()))


def test_a_shared_robot_with_fixed_joints_runs_end_to_end(models_dir, tmp_path, capsys):
    """digit_like_2legs_6D: six FIXED conversions, no tasks in its file: it loads, passes
    Assumption 1 and runs a closed loop on its motors unedited."""
    from projctl.apps.cli import main

    mech = load_robot(models_dir / "digit_like_2legs_6D")
    proj = mech.projection(mech.home)
    assert (mech.N, mech.n, proj.d) == (48, 12, 12) and proj.assumption1
    assert main(["simulate", str(models_dir / "digit_like_2legs_6D"), "--duration", "0.2", "--out",
                 str(tmp_path / "digit"), "--quiet"]) == 0
    import json

    m = json.loads((tmp_path / "digit" / "metrics.json").read_text())
    assert m["constraint_violation_max"] < 1e-8 and m["tracking_error_max_rad"] < 1e-3  # a joint-space task [rad]


SHARED = ["5bar_linkage", "5bar_linkage_iso3d", "5bar_linkage_iso6d", "robot_delta", "cassie_like", "digit_like",
          "talos_like", "digit_like_2legs_6D", "kangaroo_like_2legs", "disney_robot"]
RUN_VERDICTS = ("assembled and controllable", "idle motions (handled)", "near singular")


@pytest.mark.parametrize("folder", SHARED)
def test_every_shared_robot_runs_or_names_its_cause(folder, models_dir, recwarn):
    """The ten robots as published: load (idle spins locked), assemble, check, then one second
    moving the motors to a set point 0.02 rad away (the default task, x = q_a): on the manifold
    (||phi|| <= 1e-8), finite torques within the limits, the set point reached. The one that does
    not run ends with the cause found by hand: kangaroo_like_2legs's loops do not close from
    any of 30 starts (the best least-squares fit leaves 4 cm on four of its 3d loops), which no
    closure type changes."""
    import projctl
    from projctl.control.trajectory import MinimumJerk
    from projctl.model.diagnostics import diagnose, sample_reachable, verdict

    if folder == "kangaroo_like_2legs":
        with pytest.raises(AssemblyError, match=r"cannot be assembled.*loop 10 \(3d\) \|\|phi\|\| = 0\.04.*"
                                                r"the geometry does not close"):
            load_robot(models_dir / folder)
        return
    mech = load_robot(models_dir / folder)
    if folder == "disney_robot":  # the file misspells one of its joint names, and one leg's weld is turned
        said = " ".join(str(w.message) for w in recwarn)
        assert "no joint 'left_spherical_free_foot' (did you mean 'left_sĥerical_free_foot'?)" in said
        assert "with 'type: 3d' on ['loop 4 (6d)'] the loops close near the file's pose" in said
    assert np.linalg.norm(mech.phi(mech.home)) <= 1e-8
    assert mech.projection(mech.home).assumption1
    qs, _ = sample_reachable(mech, 12)
    assert verdict(mech, [diagnose(mech, q) for q in qs])[0] in RUN_VERDICTS
    x0 = mech.task_value(mech.home)
    target = x0 + 0.02
    res = projctl.simulate(mech, projctl.TrackingController(mech, MinimumJerk(x0, target, 0.5)), 1.0,
                           q0=mech.home, qdot0=np.zeros(mech.N))
    assert np.abs(res.phi).max() <= 1e-8
    assert np.all(np.isfinite(res.tau_a))
    if mech.torque_limit is not None:
        assert np.all(np.abs(res.tau_a) <= mech.torque_limit)
    assert np.linalg.norm(res.x[-1] - target) < 1e-4


def test_a_home_moved_far_is_reported_with_its_largest_joint_change(tmp_path):
    far = GOOD.replace("home: [0.5, 1.0]", "home: [-2.0, 2.5]")
    with pytest.warns(UserWarning, match=r"moved the home pose by up to [0-9.]+ \(joint 'j\d'\)"):
        mech = load_robot(_robot(tmp_path, far))
    joint, shift = mech.home_shift
    given = np.array([-2.0, 2.5])
    delta = np.arctan2(np.sin(mech.home - given), np.cos(mech.home - given))  # both revolute
    assert shift == pytest.approx(np.abs(delta).max()) and shift > 0.5
    assert joint == mech.coordinate_names[int(np.argmax(np.abs(delta)))]
    near = load_robot(_robot(tmp_path, GOOD))
    assert near.home_shift[1] < 0.5


def _chain_urdf(links: int, anchor_rpy: str) -> str:
    """A planar chain of ``links`` revolute joints (z, links of 0.3 m) ending in frame ``tip``,
    and a frame ``anchor`` fixed to the base where the tip is at the neutral pose."""
    inertial = ('<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
                '</inertial>')
    parts = ['<robot name="r"><link name="base"/>']
    parent = "base"
    for i in range(1, links + 1):
        parts.append(f'<link name="l{i}">{inertial}</link><joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="l{i}"/><origin xyz="{0.3 if i > 1 else 0} 0 0"/><axis xyz="0 0 1"/>'
                     '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>')
        parent = f"l{i}"
    parts.append(f'<link name="tip"/><joint name="ft" type="fixed"><parent link="{parent}"/><child link="tip"/>'
                 '<origin xyz="0.3 0 0"/></joint>')
    parts.append(f'<link name="anchor"/><joint name="fa" type="fixed"><parent link="base"/><child link="anchor"/>'
                 f'<origin xyz="{0.3 * links} 0 0" rpy="{anchor_rpy}"/></joint></robot>')
    return "".join(parts)


def test_a_weld_turned_not_apart_gets_the_3d_hint(tmp_path):
    """The tip of a stretched chain welded (6d) to an anchor at its own position, but turned
    half a turn: no pose of the chain reaches that point facing back (by hand: it is at full
    reach), so the weld cannot close; as a point (3d) it is closed where it is. The refusal
    says both."""
    text = "name_mot: [j1]\nclosed_loop: [[tip, anchor]]\ntype: [6d]\n"
    with pytest.raises(AssemblyError, match=r"open loops are loop 1 \(6d\) \|\|phi\|\| = 3\.14.*with 'type: 3d' on "
                                            r"\['loop 1 \(6d\)'\] the loops close near the file's pose \(largest joint "
                                            r"change 0\)"):
        load_robot(_robot(tmp_path, text, urdf=_chain_urdf(4, "0 0 3.141592653589793")))
    # Not turned: it loads where it is, with nothing to say.
    plain = load_robot(_robot(tmp_path, text, urdf=_chain_urdf(4, "0 0 0")))
    assert plain.assembly_note == "" and plain.home_shift[1] < 1e-9


def test_out_of_reach_is_refused_with_the_best_fit(tmp_path):
    """A 0.6 m arm whose tip must reach y = 2 m: no start closes the loop; the best
    least-squares fit is the arm stretched toward it, 2 - 0.6 = 1.4 m short (by hand)."""
    text = GOOD.replace("target: {xyz: [0, 0.3, 0]}", "target: {xyz: [0, 2.0, 0]}")
    with pytest.raises(AssemblyError, match=r"best least-squares fit \(\|\|phi\|\| = 1\.4\)"):
        load_robot(_robot(tmp_path, text))
