r"""A mechanism written back as a robot folder (``robot.urdf`` + ``robot.yaml``).

The calibrated and identified model leaves projctl as files that :func:`projctl.load_robot`,
``projctl check``, ``simulate`` and ``export`` read. The URDF is written from the
mechanism's Pinocchio model, so it carries exactly what the model holds:

* one link per body, with the body's identified inertia (mass, centre of mass, inertia about
  the centre of mass);
* one revolute or prismatic joint per coordinate, at its (calibrated) placement, with the
  model's position limits where they are finite and its effort and velocity limits;
* every other frame (closure frames, task frames, tips) as a massless link on a fixed joint
  at its (calibrated) placement.

The YAML gives the closures (``closures:`` entries with their components and world
targets), the motors, the tasks, the home, gravity, the torque limit, the identified motor
friction, the encoder offsets and the controller's settings. Visual meshes are not carried
over (the model has none).

A robot on a floating base (:func:`projctl.model.legged.floating`) is written as its robot
file declares one: the URDF is the tree below the base, its root link the base's body with
the base's inertia, and the YAML says ``floating: true`` (``floating: planar`` for a planar
base) with the robot's ``contacts:``. The home is the joints' (the base's placement follows
from the feet on the ground when the files are loaded), the closures are the loops alone (the
feet's closures come from ``contacts:``), and a task on the base's frame is written on the
root link (the same placement).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from ..errors import InputError
from ..model.frames import ComTask, FrameTask, JointTask
from ..model.mechanism import Mechanism

_AXES = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}


def _vec(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.asarray(v).ravel())


def _origin(parent: ET.Element, M: pin.SE3) -> None:
    ET.SubElement(parent, "origin", xyz=_vec(M.translation), rpy=_vec(pin.rpy.matrixToRpy(M.rotation)))


def _joint_kind(jm) -> tuple[str, str]:
    name = jm.shortname()
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return "revolute", _AXES[name[-1]]
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return "prismatic", _AXES[name[-1]]
    if name == "JointModelRevoluteUnaligned":
        return "revolute", _vec(jm.extract().axis)
    if name == "JointModelPrismaticUnaligned":
        return "prismatic", _vec(jm.extract().axis)
    raise InputError(f"a robot file can hold only one-axis revolute and prismatic joints, got {name}")


def _finite(x: float) -> bool:
    return math.isfinite(x) and abs(x) < 1e300


def _tree(mech: Mechanism) -> tuple[pin.Model, str | None]:
    """The model a robot file's URDF holds, and the name its root link takes (None: the
    first body frame at the root, else "base_link"): a fixed base's own model; for a floating
    base, the tree with the base's coordinates locked at the origin (its body's inertia and
    frames on the root) and the root link named by the URDF's own root frame there."""
    from ..model.legged import BASE_FRAME, base_coordinates

    if not mech.floating:
        return mech.model, None
    base = base_coordinates(mech)
    model = mech.model
    joints = [j for j in range(1, model.njoints) if model.joints[j].idx_q in base]
    tree = pin.buildReducedModel(model, joints, pin.neutral(model))
    tree.gravity = model.gravity
    roots = [f.name for f in tree.frames if f.parentJoint == 0 and f.type == pin.FrameType.BODY
             and f.placement.isIdentity(1e-14) and f.name != BASE_FRAME]
    return tree, roots[0] if roots else "base_link"


def urdf_text(mech: Mechanism, name: str | None = None) -> str:
    """The URDF of the mechanism's tree (see the module docstring)."""
    from ..model.legged import BASE_FRAME

    model, root = _tree(mech)
    robot = ET.Element("robot", name=name or mech.name)
    body_of: dict[int, str] = {}
    used: set[str] = set()
    if root is not None:  # (the base's own frame is made again when the files are loaded)
        body_of[0] = root
        used.add(BASE_FRAME)
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.placement.isIdentity(1e-14) and f.parentJoint not in body_of:
            body_of[f.parentJoint] = f.name
    for j in range(model.njoints):
        body_of.setdefault(j, "base_link" if j == 0 else f"{model.names[j]}_body")
    for j in range(model.njoints):
        link = ET.SubElement(robot, "link", name=body_of[j])
        used.add(body_of[j])
        if (j > 0 or root is not None) and model.inertias[j].mass > 0:
            I = model.inertias[j]
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz=_vec(I.lever), rpy="0 0 0")
            ET.SubElement(inertial, "mass", value=f"{I.mass:.17g}")
            Ic = I.inertia
            ET.SubElement(inertial, "inertia", ixx=f"{Ic[0, 0]:.17g}", ixy=f"{Ic[0, 1]:.17g}", ixz=f"{Ic[0, 2]:.17g}",
                          iyy=f"{Ic[1, 1]:.17g}", iyz=f"{Ic[1, 2]:.17g}", izz=f"{Ic[2, 2]:.17g}")
    for j in range(1, model.njoints):
        kind, axis = _joint_kind(model.joints[j])
        joint = ET.SubElement(robot, "joint", name=model.names[j], type=kind)
        _origin(joint, model.jointPlacements[j])
        ET.SubElement(joint, "parent", link=body_of[model.parents[j]])
        ET.SubElement(joint, "child", link=body_of[j])
        ET.SubElement(joint, "axis", xyz=axis)
        iq, iv = model.joints[j].idx_q, model.joints[j].idx_v
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        eff, vel = float(model.effortLimit[iv]), float(model.velocityLimit[iv])
        limit = {"effort": f"{eff:.17g}" if _finite(eff) else "0", "velocity": f"{vel:.17g}" if _finite(vel) else "0"}
        if _finite(lo) and _finite(hi) and lo < hi:
            limit.update(lower=f"{lo:.17g}", upper=f"{hi:.17g}")
        ET.SubElement(joint, "limit", **limit)
    frames = list(model.frames)
    for i, f in enumerate(frames):
        if i == 0 or f.type in (pin.FrameType.JOINT,) or f.name in used:
            continue
        if f.type == pin.FrameType.FIXED_JOINT:
            continue  # written with the body it carries (below), or skipped when it carries none
        partner = next((g for g in frames if g.type == pin.FrameType.FIXED_JOINT and g.parentJoint == f.parentJoint
                        and g.placement.isApprox(f.placement, 1e-14) and g.name not in used), None)
        jname = partner.name if partner is not None and partner.name != f.name else f"{f.name}_fixed"
        ET.SubElement(robot, "link", name=f.name)
        used.update({f.name, jname})
        joint = ET.SubElement(robot, "joint", name=jname, type="fixed")
        _origin(joint, f.placement)
        ET.SubElement(joint, "parent", link=body_of[f.parentJoint])
        ET.SubElement(joint, "child", link=f.name)
    for i, f in enumerate(frames):  # frames of no link (operational frames, lone fixed-joint frames)
        if i == 0 or f.type == pin.FrameType.JOINT or f.name in used:
            continue
        ET.SubElement(robot, "link", name=f.name)
        used.add(f.name)
        joint = ET.SubElement(robot, "joint", name=f"{f.name}_fixed", type="fixed")
        _origin(joint, f.placement)
        ET.SubElement(joint, "parent", link=body_of[f.parentJoint])
        ET.SubElement(joint, "child", link=f.name)
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"


def _placement(M: pin.SE3) -> dict:
    return {"xyz": [float(x) for x in M.translation], "rpy": [float(x) for x in pin.rpy.matrixToRpy(M.rotation)]}


def _contact_entry(c) -> dict:
    """A robot file's ``contacts:`` entry of the contact ``c`` (:class:`~projctl.model.legged.Contact`)."""
    return {"frame": c.frame, "type": c.kind, "sole": [float(x) for x in c.sole], "mu": float(c.mu),
            "offset": [float(x) for x in c.offset], "min_normal": float(c.min_normal), "faces": int(c.faces),
            "margin": float(c.margin), "weight": float(c.weight)}


def description(mech: Mechanism) -> dict:
    """The robot.yaml mapping of the mechanism (see the module docstring).

    Raises:
        InputError: a closure or task a robot file cannot hold; a floating robot with a
            contact out of contact (a robot file stands on all its contacts).
    """
    from ..model.legged import BASE_FRAME, base_coordinates

    base = base_coordinates(mech)
    root = _tree(mech)[1]
    if mech.floating and {c.frame for c in mech.contacts} != {c.frame for c in mech.contact_catalog}:
        out_of = sorted({c.frame for c in mech.contact_catalog} - {c.frame for c in mech.contacts})
        raise InputError(f"{mech.name!r} stands on some of its contacts (not on {out_of}): a robot file stands on all "
                         "of them; write the robot files of its double support")
    closures = []
    for c in mech.loops:
        if not np.allclose(c.axes, np.eye(3)):
            raise InputError(f"closure {c.label!r} has reference axes other than the world's: a robot file cannot "
                             "hold them")
        entry: dict = {"name": c.label, "translation": list(c.translation), "rotation": list(c.rotation)}
        if c.frame_b is None:
            entry.update(frame=c.frame_a, target=_placement(c.target))
        else:
            entry["frames"] = [c.frame_a, c.frame_b]
        closures.append(entry)
    tasks = {}
    for name, t in mech.tasks.items():
        if isinstance(t, JointTask):
            if any(i in base for i in t.coordinates):
                raise InputError(f"task {name!r} reads the floating base's coordinates: a robot file cannot hold it "
                                 "(a frame task on the base can)")
            tasks[name] = {"joints": [mech.coordinate_names[i] for i in t.coordinates]}
        elif isinstance(t, FrameTask) and t.frame_b is None and t.target.isIdentity(1e-14) and np.allclose(
                t.axes, np.eye(3)):
            frame = root if root is not None and t.frame_a == BASE_FRAME else t.frame_a
            tasks[name] = {"frame": frame, "translation": list(t.translation), "rotation": list(t.rotation)}
        elif isinstance(t, ComTask) and np.allclose(t.axes, np.eye(3)) and not np.any(t.origin):
            tasks[name] = {"com": list(t.translation)}
        else:
            raise InputError(f"task {name!r} is relative to another frame or a target: a robot file cannot hold it")
    joints = [i for i in range(mech.N) if i not in base]
    out: dict = {"closed_loop": [], "type": [], "name_mot": mech.active_names, "closures": closures, "tasks": tasks,
                 "gravity": [float(x) for x in mech.model.gravity.linear],
                 "home": {mech.coordinate_names[i]: float(mech.home[i]) for i in joints}}
    if mech.floating:
        out["floating"] = "planar" if len(base) == 3 else True
        out["contacts"] = [_contact_entry(c) for c in mech.contact_catalog]
    if mech.torque_limit is not None:
        out["torque_limit"] = [float(x) for x in mech.torque_limit]
    if mech.friction is not None:
        out["friction"] = {"viscous": [float(x) for x in mech.friction.viscous],
                           "coulomb": [float(x) for x in mech.friction.coulomb],
                           "velocity": float(mech.friction.velocity)}
    if mech.encoder_offset is not None:
        out["encoder_offset"] = [float(x) for x in mech.encoder_offset]
    if mech.torque_constant is not None:
        out["torque_constant"] = [float(x) for x in mech.torque_constant]
    if mech.controller_gains:
        out["controller"] = {k: float(v) for k, v in mech.controller_gains.items()}
    out["idle"] = "keep"  # (idle motions were locked when the model was loaded; none is left)
    return out


def write_robot(mech: Mechanism, folder: str | Path, header: str = "") -> Path:
    """Write ``robot.urdf`` and ``robot.yaml`` of the mechanism into ``folder`` (made if needed).

    Raises:
        InputError: what a robot file cannot hold (:func:`description`); ``folder`` is a file.
    """
    text = (f"# {header}\n" if header else "") + yaml.safe_dump(description(mech), sort_keys=False)
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"folder: {folder} is a file; give a folder (new or existing) for robot.urdf and robot.yaml")
    folder.mkdir(parents=True, exist_ok=True)
    from ..simulation.storage import write_text_atomic

    write_text_atomic(folder / "robot.urdf", urdf_text(mech))
    write_text_atomic(folder / "robot.yaml", text)
    return folder
