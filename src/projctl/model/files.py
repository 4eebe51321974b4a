r"""Mechanisms from files: an open-tree URDF plus a YAML description of the closures.

The YAML format is that of the example-parallel-robots collection (LAAS-CNRS / INRIA)::

    closed_loop: [[frame_A, frame_B], ...]   # each pair: the two frames must coincide
    type: ['3d', '6d', ...]                   # '3d': origins coincide; '6d': placements coincide
    name_mot: [joint, ...]                    # the actuated joints; all others are passive
    joint_name: [...]                         # optional joint-type conversions, see below
    joint_type: [...]

projctl reads it unchanged and adds optional keys (a file without them means
exactly what it means to the collection's own loader):

    closures:          # closures with component subsets (appended to closed_loop's)
      - frames: [frame_A, frame_B]      # or  frame: frame_A  (against a fixed world target)
        translation: [1]                # components of p_A - p_B (0 = x, 1 = y, 2 = z), world axes
        rotation: [2]                   # components of log3(R_B^T R_A)
        target: {xyz: [0, 0, 0], rpy: [0, 0, 0]}   # world placement, with `frame:` only
        name: slider
    tasks:             # first one is the default task
      A: {frame: A, translation: [0, 1]}        # frame-point position (optionally rotation: [...])
      motors: {joints: [mot1, mot2]}            # x = q of these joints
    gravity: [0, -9.81, 0]   # [m/s^2]; default: the URDF convention -9.81 along z
    home: [q1, q2, ...]      # or {joint_name: value}; default: the neutral pose, projected onto phi = 0
    torque_limit: 3.2        # [N m], scalar or one per motor

``joint_type`` conversions to a multi-coordinate joint (e.g. SPHERICAL) are refused
with a clear error: projctl needs one coordinate per joint, so model such a joint
as a chain of revolute joints in the URDF. A conversion to REVOLUTE is a no-op.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from ..errors import AssemblyError, ModelError
from .frames import Closure, FrameTask, JointTask, Task
from .mechanism import Mechanism


def _closure_from_entry(entry: dict, index: int) -> Closure:
    if not isinstance(entry, dict):
        raise ModelError(f"closures[{index}] must be a mapping, got {entry!r}")
    name = entry.get("name", f"closure {index}")
    trans = tuple(entry.get("translation", (0, 1, 2)))
    rot = tuple(entry.get("rotation", ()))
    if "frames" in entry:
        fa, fb = entry["frames"]
        return Closure(fa, fb, translation=trans, rotation=rot, name=name)
    if "frame" not in entry:
        raise ModelError(f"closures[{index}] needs 'frames: [A, B]' or 'frame: A' (with an optional target)")
    tgt = entry.get("target", {}) or {}
    xyz = np.asarray(tgt.get("xyz", (0.0, 0.0, 0.0)), dtype=float)
    rpy = np.asarray(tgt.get("rpy", (0.0, 0.0, 0.0)), dtype=float)
    target = pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)
    return Closure(entry["frame"], None, translation=trans, rotation=rot, target=target, name=name)


def load_description(urdf: str | Path, description: dict, name: str = "robot") -> Mechanism:
    """A :class:`Mechanism` from a URDF path and an already parsed YAML mapping."""
    urdf = Path(urdf)
    if not urdf.is_file():
        raise ModelError(f"URDF file not found: {urdf}")
    model = pin.buildModelFromUrdf(str(urdf))
    conv_types = [str(t).upper() for t in description.get("joint_type", []) or []]
    for jname, jtype in zip(description.get("joint_name", []) or [], conv_types):
        if jtype not in ("REVOLUTE", "RZ", "RX", "RY"):
            raise ModelError(
                f"joint_type conversion of {jname!r} to {jtype} is not supported: projctl needs one coordinate "
                "per joint; model it as a chain of revolute joints in the URDF"
            )
    if "gravity" in description:
        model.gravity = pin.Motion(np.asarray(description["gravity"], dtype=float), np.zeros(3))

    pairs = description.get("closed_loop", []) or []
    types = description.get("type", []) or []
    if len(types) != len(pairs):
        raise ModelError(f"'type' must have one entry per 'closed_loop' pair ({len(pairs)}), got {len(types)}")
    closures: list[Closure] = []
    for k, (pair, kind) in enumerate(zip(pairs, types)):
        kind = str(kind).lower()
        if kind not in ("3d", "6d"):
            raise ModelError(f"closure type must be '3d' or '6d', got {kind!r} for pair {pair}")
        closures.append(Closure(pair[0], pair[1], translation=(0, 1, 2),
                                rotation=(0, 1, 2) if kind == "6d" else (), name=f"loop {k + 1} ({kind})"))
    for k, entry in enumerate(description.get("closures", []) or []):
        closures.append(_closure_from_entry(entry, k))

    tasks: dict[str, Task] = {}
    for tname, entry in (description.get("tasks", {}) or {}).items():
        if "joints" in entry:
            ids = []
            for j in entry["joints"]:
                if not model.existJointName(j):
                    raise ModelError(f"task {tname!r}: unknown joint {j!r}")
                ids.append(model.joints[model.getJointId(j)].idx_q)
            tasks[tname] = JointTask(tuple(ids), name=tname)
        else:
            tasks[tname] = FrameTask(entry["frame"], None, translation=tuple(entry.get("translation", (0, 1, 2))),
                                     rotation=tuple(entry.get("rotation", ())), name=tname)

    motors = description.get("name_mot")
    if not motors:
        raise ModelError("the description needs 'name_mot', the list of actuated joints")
    home = description.get("home")
    if isinstance(home, dict):
        q = pin.neutral(model)
        for j, v in home.items():
            if not model.existJointName(j):
                raise ModelError(f"home: unknown joint {j!r}")
            q[model.joints[model.getJointId(j)].idx_q] = float(v)
        home = q
    mech = Mechanism(model, motors, closures, tasks, None if home is None else np.asarray(home, dtype=float),
                     name=name, torque_limit=description.get("torque_limit"))
    try:
        mech.home = mech.project(mech.home).q
    except AssemblyError as exc:
        mech.assembly_note = f"the home pose could not be projected onto phi = 0: {exc}"
    return mech


def load_robot(path: str | Path, name: str | None = None) -> Mechanism:
    """Load a folder holding ``robot.urdf`` and ``robot.yaml`` (or a path to the YAML file)."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    yml = path if path.is_file() else folder / "robot.yaml"
    if not yml.is_file():
        raise ModelError(f"no robot.yaml in {folder}")
    with open(yml) as fh:
        description = yaml.safe_load(fh) or {}
    urdf = folder / description.get("urdf", "robot.urdf")
    return load_description(urdf, description, name or folder.name)
