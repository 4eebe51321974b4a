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
    ("name_mot: [j1]\njoint_name: [j2]\njoint_type: [SPHERICAL]\n", "SPHERICAL"),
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


def test_a_continuous_joint_is_named_with_the_fix(tmp_path):
    with pytest.raises(ModelError, match="joint 'j1'.*continuous.*revolute"):
        load_robot(_robot(tmp_path, GOOD, type1="continuous"))


def test_a_home_pose_that_cannot_be_assembled_is_refused(tmp_path):
    # The tip cannot reach y = 2 m (the arm is 0.6 m long): the loop stays open, 2 - 0.443 m at home.
    text = GOOD.replace("target: {xyz: [0, 0.3, 0]}", "target: {xyz: [0, 2.0, 0]}")
    with pytest.raises(AssemblyError, match=r"home pose cannot be assembled: open loops: closure 0 \|\|phi\|\| = 1\.56"):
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
