"""Robot files written for tests and benchmarks (not the product): a spatial two-leg robot.

:func:`two_leg_robot` writes ``robot.urdf`` and ``robot.yaml`` of two 6-joint legs (hip z,
x, y, knee y, ankle y, x) under an 8 kg pelvis, each ending in a flat sole 5 cm below its
ankle, standing on a floating base with both soles as 6d contacts (0.2 x 0.1 m, mu = 0.8,
a 10 N floor), knees bent. With ``root_floating`` the pelvis hangs from the world by a URDF
floating joint instead of the file's ``floating: true``.
"""

from __future__ import annotations

from pathlib import Path

MOTORS = [f"{side}_{j}" for side in "lr" for j in ("hip_z", "hip_x", "hip_y", "knee", "ankle_y", "ankle_x")]

YAML = """closed_loop: []
type: []
name_mot: [{motors}]
home: {{l_hip_y: -0.6, l_knee: 1.2, l_ankle_y: -0.6, r_hip_y: -0.6, r_knee: 1.2, r_ankle_y: -0.6}}
torque_limit: 150
"""
CONTACTS = """contacts:
  - {frame: l_sole, type: 6d, sole: [0.2, 0.1], mu: 0.8, min_normal: 10}
  - {frame: r_sole, type: 6d, sole: [0.2, 0.1], mu: 0.8, min_normal: 10}
"""


def _link(name: str, mass: float, com=(0.0, 0.0, 0.0), inertia: float = 0.005) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/><mass value="{mass}"/>'
            f'<inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, parent: str, child: str, xyz, axis: str) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="150" velocity="10"/></joint>')


def two_leg_urdf(root_floating: bool = False) -> str:
    """The URDF text (see the module docstring)."""
    parts = ['<robot name="legs">', _link("pelvis", 8.0, inertia=0.1)]
    if root_floating:
        parts += ['<link name="world"/>', '<joint name="root" type="floating"><parent link="world"/>'
                  '<child link="pelvis"/></joint>']
    for side, y in (("l", 0.1), ("r", -0.1)):
        chain = [("hip_z", (0, y, -0.05), "0 0 1", 0.5, (0, 0, 0)), ("hip_x", (0, 0, 0), "1 0 0", 0.5, (0, 0, 0)),
                 ("hip_y", (0, 0, 0), "0 1 0", 1.5, (0, 0, -0.2)), ("knee", (0, 0, -0.4), "0 1 0", 1.0, (0, 0, -0.2)),
                 ("ankle_y", (0, 0, -0.4), "0 1 0", 0.3, (0, 0, 0)), ("ankle_x", (0, 0, 0), "1 0 0", 0.5, (0, 0, -0.03))]
        parent = "pelvis"
        for name, xyz, axis, mass, com in chain:
            child = f"{side}_{name}_link"
            parts += [_link(child, mass, com), _joint(f"{side}_{name}", parent, child, xyz, axis)]
            parent = child
        parts += [f'<link name="{side}_sole"/>', f'<joint name="{side}_sole_fix" type="fixed"><parent link="{parent}"/>'
                  f'<child link="{side}_sole"/><origin xyz="0 0 -0.05"/></joint>']
    return "\n".join(parts + ["</robot>"]) + "\n"


def two_leg_yaml(floating: bool = True, contacts: bool = True, extra: str = "") -> str:
    """The robot.yaml text: the motors, the home, the limit, and optionally ``floating: true``
    and the contacts, then ``extra``."""
    return (YAML.format(motors=", ".join(MOTORS)) + ("floating: true\n" if floating else "")
            + (CONTACTS if contacts else "") + extra)


def two_leg_robot(folder: str | Path, root_floating: bool = False) -> Path:
    """Write the robot's folder (``robot.urdf``, ``robot.yaml``); returns it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "robot.urdf").write_text(two_leg_urdf(root_floating))
    (folder / "robot.yaml").write_text(two_leg_yaml(floating=not root_floating))
    return folder
