r"""Mechanisms from files: an open-tree URDF plus a YAML description of the closures.

The YAML format is that of the example-parallel-robots collection (LAAS-CNRS / INRIA)::

    closed_loop: [[frame_A, frame_B], ...]   # each pair: the two frames must coincide
    type: ['3d', '6d', ...]                   # '3d': origins coincide; '6d': placements coincide
    name_mot: [joint, ...]                    # the actuated joints; all others are passive
    joint_name: [...]                         # optional joint-type conversions, see below
    joint_type: [...]

projctl reads it unchanged and adds optional keys (a file without them means
exactly what it means to the collection's own loader)::

    closures:          # closures with component subsets (appended to closed_loop's)
      - frames: [frame_A, frame_B]      # or  frame: frame_A  (against a fixed world target)
        translation: [1]                # components of p_A - p_B (0 = x, 1 = y, 2 = z), world axes
        rotation: [2]                   # components of log3(R_B^T R_A)
        target: {xyz: [0, 0, 0], rpy: [0, 0, 0]}   # world placement, with `frame:` only
        name: slider
    tasks:             # first one is the default task
      A: {frame: A, translation: [0, 1]}        # frame-point position (optionally rotation: [...])
      motors: {joints: [mot1, mot2]}            # x = q of these joints
      balance: {com: [0, 1]}                    # the centre of mass's x, y [m]
    gravity: [0, -9.81, 0]   # [m/s^2]; default: the URDF convention -9.81 along z
    home: [q1, q2, ...]      # or {joint_name: value}; default: the neutral pose, projected onto phi = 0
    torque_limit: 3.2        # [N m], scalar or one per motor
    friction: {viscous: [b1, ...], coulomb: [c1, ...]}   # per motor [N m s/rad], [N m]; compensated
    encoder_offset: [o1, ...]  # [rad] per motor: reading = q_a + o; removed from every reading
    torque_constant: [k1, ...] # [N m/A] per motor (identification from current logs)
    trajectory: path.csv     # the default motion of the first task: a CSV of samples (a 't' column,
                             # then the components), or {waypoints: [[...], ...], durations: [...]}
    floating: true           # a floating base (free-flyer root), standing on the contacts below;
                             # planar: a planar one (x, y and the rotation about z)
    contacts:                # the feet (docs/legged.md)
      - {frame: left_sole, type: 6d, sole: [0.2, 0.1], mu: 0.8}   # also offset [m], min_normal [N]

``joint_type``: ``FIXED`` locks the joint at its neutral value (Pinocchio's reduced model;
its frames stay, on the body it is welded to), as the collection's loader does; a
conversion to REVOLUTE is a no-op; ``SPHERICAL`` and ``UJOINT_XY`` (``_YZ``, ``_ZX``, ``_ZY``)
replace the joint by a ball or universal joint at its placement, written as one-axis joints
(:mod:`.joints`). A name the URDF does not have is passed over with a warning. Every other
joint of the URDF (continuous, ...) is written as one-axis joints too.

Without ``tasks:`` the task is the motor coordinates, x = q_a (task "motors"); with more
motors than degrees of freedom, the d of them that determine the motion best at home.
Keys projctl does not read are ignored with a warning that names them.

Idle motions (a rod spinning about its own axis between two 3-axis joints: it moves no motor
and no point of the mechanism, :mod:`.idle`) are removed by default, one passive joint per
idle motion locked at its home value (``mech.locked_idle`` names them); ``idle: keep`` in the
file, or ``load_robot(..., idle="keep")``, keeps them.

Every error names the file and the key, and the line where the YAML parser gives one.
A robot whose home pose cannot be assembled (phi = 0 not reached from it) is refused,
with the loops that stay open and by how much.
"""

from __future__ import annotations

import difflib
import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from ..core import yamlfile
from ..core.tolerance import SINGULAR_MARGIN
from ..errors import AssemblyError, ModelError
from .frames import Closure, ComTask, FrameTask, JointTask, Task
from .assembly import assemblies
from .diagnostics import closure_hints, format_loops, open_loops
from .joints import CONVERSIONS, needs_rewrite, one_coordinate_model
from .mechanism import Mechanism
from .physics import check_urdf, home_outside_limits


KEYS = ("closed_loop", "type", "name_mot", "joint_name", "joint_type", "closures", "tasks", "gravity", "home",
        "torque_limit", "trajectory", "urdf", "idle", "friction", "encoder_offset",
        "torque_constant", "controller", "floating", "contacts", "stance")
"""Every key of robot.yaml that projctl reads (docs/robot-files.md)."""
HOME_SHIFT_WARN = 0.5
"""[rad or m]: a home pose that closing the loops moves farther than this (the largest joint
change) is reported with a warning: it may have landed in another assembly mode."""


class _Where:
    """Names the file, a key and its line in error messages."""

    def __init__(self, file: str, lines: Mapping[str, int]) -> None:
        self.file = file
        self.lines = lines

    def __call__(self, key: str) -> str:
        top = key.split("[")[0].split(".")[0]
        line = self.lines.get(top)
        return f"{self.file}:{line}: {key}" if line else f"{self.file}: {key}"


def _parse_yaml(path: Path) -> tuple[dict, dict[str, int]]:
    """The YAML mapping of a robot file and the line of each top-level key."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: cannot be read ({exc})") from exc
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yamlfile.parse(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        problem = getattr(exc, "problem", None) or str(exc)
        raise ModelError(f"{where}: not valid YAML ({problem})") from exc
    if data is None:
        return {}, {}
    if not isinstance(data, dict):
        raise ModelError(f"{path}: the robot description must be a mapping of keys (closed_loop, name_mot, ...), "
                         f"got a {type(data).__name__}")
    lines = {}
    if isinstance(node, yaml.MappingNode):
        for key_node, _ in node.value:
            lines[str(key_node.value)] = key_node.start_mark.line + 1
    return data, lines


def _seq(where: _Where, key: str, value: Any, kind: str = "list") -> list:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ModelError(f"{where(key)} must be a {kind}, got {type(value).__name__} {value!r}")
    return value


def _names(where: _Where, key: str, value: Any) -> list[str]:
    """A list of names; a single name is a list of one (``name_mot: j1``)."""
    if isinstance(value, str):
        return [value]
    items = _seq(where, key, value, "list of names")
    for i, item in enumerate(items):
        if not isinstance(item, str):
            raise ModelError(f"{where(f'{key}[{i}]')} must be a name (text), got {item!r}")
    return items


def _components(where: _Where, key: str, value: Any, default: tuple[int, ...]) -> tuple[int, ...]:
    if value is None:
        return default
    items = _seq(where, key, value, "list of axis indices (0, 1, 2)")
    if not all(isinstance(c, int) and not isinstance(c, bool) for c in items):
        raise ModelError(f"{where(key)} must list axis indices among 0, 1, 2, got {value!r}")
    return tuple(items)


def _vector(where: _Where, key: str, value: Any, size: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{where(key)} must be a list of numbers, got {value!r}") from exc
    if arr.ndim != 1 or (size is not None and arr.size != size) or not np.all(np.isfinite(arr)):
        need = f"{size} finite numbers" if size else "a list of finite numbers"
        raise ModelError(f"{where(key)} must be {need}, got {value!r}")
    return arr


def _closure_from_entry(where: _Where, entry: Any, index: int) -> Closure:
    key = f"closures[{index}]"
    if not isinstance(entry, dict):
        raise ModelError(f"{where(key)} must be a mapping (frames: [A, B] or frame: A), got {entry!r}")
    name = str(entry.get("name", f"closure {index}"))
    trans = _components(where, f"{key}.translation", entry.get("translation"), (0, 1, 2))
    rot = _components(where, f"{key}.rotation", entry.get("rotation"), ())
    try:
        if "frames" in entry:
            frames = entry["frames"]
            if not (isinstance(frames, list) and len(frames) == 2 and all(isinstance(f, str) for f in frames)):
                raise ModelError(f"{where(key + '.frames')} must be two frame names [A, B], got {frames!r}")
            return Closure(frames[0], frames[1], translation=trans, rotation=rot, name=name)
        if "frame" not in entry:
            raise ModelError(f"{where(key)} needs 'frames: [A, B]' or 'frame: A' (with an optional target)")
        tgt = entry.get("target") or {}
        if not isinstance(tgt, dict):
            raise ModelError(f"{where(key + '.target')} must be a mapping {{xyz: [...], rpy: [...]}}, got {tgt!r}")
        xyz = _vector(where, f"{key}.target.xyz", tgt.get("xyz", (0.0, 0.0, 0.0)), 3)
        rpy = _vector(where, f"{key}.target.rpy", tgt.get("rpy", (0.0, 0.0, 0.0)), 3)
        return Closure(str(entry["frame"]), None, translation=trans, rotation=rot,
                       target=pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz), name=name)
    except ModelError as exc:
        if str(exc).startswith(where.file):
            raise
        raise ModelError(f"{where(key)}: {exc}") from exc


def _build_model(urdf: Path) -> pin.Model:
    if not urdf.is_file():
        raise ModelError(f"URDF file not found: {urdf}")
    try:
        return pin.buildModelFromUrdf(str(urdf))
    except Exception as exc:  # Pinocchio's parser raises ValueError or RuntimeError with its own text
        text = " ".join(str(exc).split())
        raise ModelError(f"{urdf}: not a URDF Pinocchio can read ({type(exc).__name__}: {text[:300]})") from exc


def load_description(urdf: str | Path, description: dict, name: str = "robot", source: str = "description",
                     lines: Mapping[str, int] | None = None, idle: str | None = None,
                     floating: bool = False, contacts: Sequence | None = None, progress: bool = False) -> Mechanism:
    """A :class:`Mechanism` from a URDF path and an already parsed YAML mapping.

    ``source`` and ``lines`` (top-level key -> line) name the file in error messages. ``idle``:
    "lock" or "keep" the idle motions (:mod:`.idle`); None: the file's ``idle:`` key, default
    "lock".

    Raises:
        ModelError: the description is inconsistent (the message names the file and the key).
        AssemblyError: the home pose cannot be assembled (the loops that stay open, and by how much).
    """
    where = _Where(source, lines or {})
    if not isinstance(description, dict):
        raise ModelError(f"{source}: the robot description must be a mapping, got {type(description).__name__}")
    urdf = Path(urdf)
    unknown = sorted(set(map(str, description)) - set(KEYS))
    if unknown:
        warnings.warn(f"{source}: keys projctl does not read, ignored: {unknown} (docs/robot-files.md lists the "
                      f"keys)", stacklevel=2)
    model = _build_model(urdf)
    facts = check_urdf(urdf)
    base = _floating_key(where, description)
    planar = base == "planar"
    floating = bool(floating) or bool(base)
    if model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer":
        # A URDF on a floating root joint: the mechanism is loaded on a fixed base, then put on
        # projctl's floating base with its contacts (below).
        model = pin.buildReducedModel(model, [1], pin.neutral(model))
        floating = True
    conv_names = _names(where, "joint_name", description.get("joint_name"))
    conv_types = [str(t).upper() for t in _seq(where, "joint_type", description.get("joint_type"))]
    if len(conv_names) != len(conv_types):
        raise ModelError(f"{where('joint_type')} must have one entry per joint_name ({len(conv_names)}), "
                         f"got {len(conv_types)}")
    fixed = []
    conversions: dict[str, str] = {}
    for jname, jtype in zip(conv_names, conv_types):
        if jtype not in CONVERSIONS:
            raise ModelError(f"{where('joint_type')}: unknown joint type {jtype!r} for {jname!r}; the format "
                             f"knows {list(CONVERSIONS)}")
        if not model.existJointName(jname):
            # The collection's loader converts the joints it finds and passes over the others;
            # so does projctl, but not silently.
            near = difflib.get_close_matches(jname, list(model.names), n=1)
            warnings.warn(f"{where('joint_name')}: the URDF has no joint {jname!r}"
                          f"{f' (did you mean {near[0]!r}?)' if near else ''}; its conversion to {jtype} is "
                          "ignored", stacklevel=2)
            continue
        if jtype == "FIXED":
            fixed.append(model.getJointId(jname))
        elif jtype != "REVOLUTE":
            conversions[jname] = jtype
    motors_named = set(map(str, description.get("name_mot") or []))
    converted = sorted(motors_named & set(conversions))
    if converted:
        raise ModelError(f"{where('joint_type')}: the motors {converted} are converted to multi-axis joints: a "
                         "motor drives one axis; remove them from name_mot or from joint_name")
    if fixed:
        # FIXED: the joint is locked at its neutral value, as the collection's loader does; its
        # frames stay, on the body it is welded to.
        locked = sorted(motors_named & {model.names[j] for j in fixed})
        if locked:
            raise ModelError(f"{where('joint_type')}: the motors {locked} are converted to FIXED: a motor cannot "
                             "be locked; remove them from name_mot or from joint_name")
        model = pin.buildReducedModel(model, fixed, pin.neutral(model))
    chart = None
    if conversions or needs_rewrite(model):
        try:
            model, chart = one_coordinate_model(model, conversions)
        except ModelError as exc:
            raise ModelError(f"{where('joint_type') if conversions else urdf}: {exc}") from exc
    if "gravity" in description:
        model.gravity = pin.Motion(_vector(where, "gravity", description["gravity"], 3), np.zeros(3))

    pairs = _seq(where, "closed_loop", description.get("closed_loop"), "list of frame pairs")
    types = _seq(where, "type", description.get("type"), "list of '3d' / '6d'")
    if len(types) != len(pairs):
        raise ModelError(f"{where('type')} must have one entry per 'closed_loop' pair ({len(pairs)}), got {len(types)}")
    closures: list[Closure] = []
    for k, (pair, kind) in enumerate(zip(pairs, types)):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(f, str) for f in pair)):
            raise ModelError(f"{where(f'closed_loop[{k}]')} must be a pair of frame names [A, B], got {pair!r}")
        kind = str(kind).lower()
        if kind not in ("3d", "6d"):
            raise ModelError(f"{where(f'type[{k}]')} must be '3d' or '6d', got {kind!r} (pair {pair})")
        closures.append(Closure(pair[0], pair[1], translation=(0, 1, 2),
                                rotation=(0, 1, 2) if kind == "6d" else (), name=f"loop {k + 1} ({kind})"))
    for k, entry in enumerate(_seq(where, "closures", description.get("closures"))):
        closures.append(_closure_from_entry(where, entry, k))

    tasks: dict[str, Task] = {}
    task_entries = description.get("tasks") or {}
    if not isinstance(task_entries, dict):
        raise ModelError(f"{where('tasks')} must be a mapping of task names, got {task_entries!r}")
    for tname, entry in task_entries.items():
        key = f"tasks.{tname}"
        if not isinstance(entry, dict):
            raise ModelError(f"{where(key)} must be a mapping (frame: F or joints: [...]), got {entry!r}")
        if "joints" in entry:
            ids = []
            for j in _names(where, key + ".joints", entry["joints"]):
                if not model.existJointName(j):
                    raise ModelError(f"{where(key)}: unknown joint {j!r}")
                ids.append(model.joints[model.getJointId(j)].idx_q)
            tasks[str(tname)] = JointTask(tuple(ids), name=str(tname))
        elif "com" in entry:
            try:
                tasks[str(tname)] = ComTask(_components(where, key + ".com", entry["com"], (0, 1, 2)), name=str(tname))
            except ModelError as exc:
                raise ModelError(f"{where(key)}: {exc}") from exc
        elif "frame" in entry:
            try:
                tasks[str(tname)] = FrameTask(str(entry["frame"]), None,
                                              translation=_components(where, key + ".translation",
                                                                      entry.get("translation"), (0, 1, 2)),
                                              rotation=_components(where, key + ".rotation", entry.get("rotation"), ()),
                                              name=str(tname))
            except ModelError as exc:
                raise ModelError(f"{where(key)}: {exc}") from exc
        else:
            raise ModelError(f"{where(key)} needs 'frame: F' (a frame point), 'joints: [...]' or 'com: [...]' (the "
                             "centre of mass's components)")

    motors = _names(where, "name_mot", description.get("name_mot"))
    if not motors:
        raise ModelError(f"{where('name_mot')}: the description needs 'name_mot', the list of actuated joints")
    for m in motors:
        if not model.existJointName(m):
            raise ModelError(f"{where('name_mot')}: unknown joint {m!r}")
    home = description.get("home")
    if isinstance(home, dict):
        q = pin.neutral(model)
        for j, v in home.items():
            if not model.existJointName(str(j)):
                raise ModelError(f"{where('home')}: unknown joint {j!r}")
            q[model.joints[model.getJointId(str(j))].idx_q] = _vector(where, f"home.{j}", [v], 1)[0]
        home = q
    elif home is not None:
        home = _vector(where, "home", home, model.nq)
    limit = description.get("torque_limit")
    if limit is not None and not isinstance(limit, (int, float, list)):
        raise ModelError(f"{where('torque_limit')} must be a number or one per motor, got {limit!r}")
    trajectory = description.get("trajectory")
    if trajectory is not None and not (isinstance(trajectory, str) or (isinstance(trajectory, dict) and (
            "csv" in trajectory or ("waypoints" in trajectory and "durations" in trajectory)))):
        raise ModelError(f"{where('trajectory')} must be a CSV path, {{csv: PATH}} or {{waypoints: [...], "
                         f"durations: [...]}}, got {trajectory!r}")
    idle_mode = idle if idle is not None else str(description.get("idle", "lock"))
    if idle_mode not in ("lock", "keep"):
        raise ModelError(f"{where('idle')} must be 'lock' (one joint per idle motion locked at home, the default) "
                         f"or 'keep', got {idle_mode!r}")
    try:
        mech = Mechanism(model, motors, closures, tasks, home, name=name, torque_limit=limit)
        given = mech.home.copy()
        mech.home = mech.project(mech.home).q
        notes: list[str] = []
        if _largest_change(mech, mech.home, given)[1] > HOME_SHIFT_WARN:
            notes += closure_hints(mech, given, assembled=True, far=HOME_SHIFT_WARN)
        kept = _finish(mech, idle_mode)
        margin = kept.projection(kept.home).assumption1_margin
        if home is None and idle_mode == "lock" and margin < SINGULAR_MARGIN:
            # No home in the file, and the assembly nearest its neutral pose is near singular
            # (idle motions locked: with them kept, A_p is singular by construction).
            def finished(q: np.ndarray) -> Mechanism:
                return _finish(Mechanism(mech.model, motors, closures, tasks, q, name=name, torque_limit=limit),
                               idle_mode)

            better = _clear_home(mech, given, margin, finished)
            if better is not None:
                mech.home, kept, note = better
                notes.append(note)
        home_shift = _largest_change(mech, mech.home, given,
                                     [mech.coordinate_names.index(c) for c in kept.coordinate_names])
        if home_shift[1] > HOME_SHIFT_WARN or notes:
            warnings.warn(f"{source}: closing the loops moved the home pose by up to {home_shift[1]:.3g} (joint "
                          f"{home_shift[0]!r}) from the file's {'home' if home is not None else 'neutral pose'}: give "
                          "a 'home' near the assembly you mean" + "".join(f"; {h}" for h in notes), stacklevel=2)
        mech = kept
        if not tasks:
            locked_joints = mech.locked_idle
            mech = Mechanism(mech.model, motors, closures, default_task(mech), mech.home, name=name,
                             torque_limit=limit)
            mech.locked_idle = locked_joints
        mech.home_shift = home_shift
        mech.chart = chart
        mech.assembly_note = "; ".join(notes)
    except AssemblyError as exc:
        hints = closure_hints(mech, mech.home, assembled=False)
        raise AssemblyError(f"{source}: the home pose cannot be assembled: at the file's "
                            f"{'home' if home is not None else 'neutral pose'} the open loops are "
                            f"{format_loops(open_loops(mech, mech.home))}; {exc}"
                            + "".join(f"; {h}" for h in hints) + "; give a 'home' near a consistent configuration"
                            ) from exc
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from exc
    if trajectory is not None:
        mech.trajectory_spec = (trajectory, urdf.parent)
    _drives(where, description, mech)
    _controller(where, description, mech)
    mech.urdf = urdf.resolve()
    given = contacts
    contacts = _contacts(where, description)
    if given:
        if contacts:
            raise ModelError(f"{where('contacts')}: the file names its contacts; drop the ones given beside it "
                             "(--contacts)")
        contacts = list(given)
    if contacts and not floating:
        raise ModelError(f"{where('contacts')}: contacts are feet on the ground of a floating base: add "
                         "'floating: true' (or pass --floating)")
    if floating:
        mech = _standing(where, mech, contacts, bool(tasks), description, progress, planar)
    outside = home_outside_limits(facts, list(mech.coordinate_names), mech.home)
    if outside:
        warnings.warn(f"{source}: the home lies outside the URDF's joint limits at {len(outside)} joint(s): "
                      + "; ".join(outside[:5]) + ("; ..." if len(outside) > 5 else "")
                      + " [rad or m]: give a 'home' within them, or widen the limits", stacklevel=2)
    return mech


def _positive_mapping(where: _Where, description: dict, key: str, keys: Sequence[str]) -> dict[str, float] | None:
    """The file's ``key:`` mapping of some of ``keys`` to positive numbers, or None."""
    entry = description.get(key)
    if entry is None:
        return None
    if not isinstance(entry, dict) or not set(map(str, entry)) <= set(keys):
        raise ModelError(f"{where(key)} must be a mapping of {list(keys)} (positive numbers), got {entry!r}")
    out = {}
    for name, value in entry.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelError(f"{where(key)}.{name} must be a number > 0, got {value!r}")
        number = _vector(where, f"{key}.{name}", [value], 1)[0]
        if not number > 0:
            raise ModelError(f"{where(key)}.{name} must be > 0, got {value!r}")
        out[str(name)] = float(number)
    return out


def _stance_options(where: _Where, description: dict) -> dict | None:
    """The file's ``stance: {depth [m], spread}`` (:func:`.legged.stance`), or None."""
    return _positive_mapping(where, description, "stance", ("depth", "spread"))


CONTACT_KEYS = ("frame", "type", "sole", "mu", "offset", "min_normal", "faces", "margin", "weight")
"""What one entry of a robot file's ``contacts:`` may hold (:class:`~.legged.Contact`)."""


def _floating_key(where: _Where, description: dict) -> bool | str:
    """The file's ``floating:``: true (a free-flyer base), "planar" (a planar one) or false."""
    value = description.get("floating", False)
    if not (isinstance(value, bool) or value == "planar"):
        raise ModelError(f"{where('floating')} must be true, false or planar, got {value!r}")
    return value


def _contacts(where: _Where, description: dict) -> list:
    """The file's ``contacts:`` as :class:`~.legged.Contact` objects."""
    from .legged import Contact

    out = []
    for k, entry in enumerate(_seq(where, "contacts", description.get("contacts"))):
        key = f"contacts[{k}]"
        if not isinstance(entry, dict) or "frame" not in entry:
            raise ModelError(f"{where('contacts')}: entry {k} must be a mapping with a 'frame', got {entry!r}")
        unknown = sorted(set(map(str, entry)) - set(CONTACT_KEYS))
        if unknown:
            raise ModelError(f"{where('contacts')}: entry {k} has keys projctl does not read: {unknown} (it reads "
                             f"{list(CONTACT_KEYS)})")
        options = {"kind" if name == "type" else name: value for name, value in entry.items()}
        if "kind" in options:
            options["kind"] = str(options["kind"]).lower()
        try:
            out.append(Contact(**options))
        except (ModelError, TypeError, ValueError) as exc:
            raise ModelError(f"{where('contacts')}: {key}: {exc}") from exc
    return out


def _standing(where: _Where, mech: Mechanism, contacts: list, own_tasks: bool, description: dict,
              progress: bool = False, planar: bool = False) -> Mechanism:
    """The mechanism on a floating base, standing on its contacts; without the file's own
    tasks, the task is the base's (:func:`.legged.base_task`: d of its position's and
    rotations' rows, chosen by how well the legs move them).

    Where the home is no standing pose (a foot not level, or the feet not at one height), the
    robot is stood by :func:`.legged.stance`, from the file's ``home:`` where it gives one,
    else from the URDF's neutral pose, at the file's ``stance: {depth, spread}`` where given.
    ``planar`` (the file's ``floating: planar``): a planar base in the x-y plane
    (:func:`.legged.floating`)."""
    from .legged import base_task, floating, stance, stand, standing_pose

    if not contacts:
        raise ModelError(f"{where('floating')}: a floating base stands on its feet: give 'contacts:' (the frames "
                         "touching the ground, docs/legged.md), or name them with --contacts FRAME,FRAME")
    options = _stance_options(where, description)
    try:
        mech = floating(mech, planar=planar)
        if options is not None or not standing_pose(mech, contacts, mech.home):
            found = stance(mech, contacts, start=mech.home if "home" in description else None,
                           progress=progress, **(options or {}))
            if options is None:
                warnings.warn(f"{where('contacts')}: the home is no standing pose (its feet are not level at one "
                              f"height): stood at depth {found.depth:.3f} m below the base, spread {found.spread:g}, "
                              f"margin {found.margin:.3g}; give 'stance: {{depth: {found.depth:.4f}, spread: "
                              f"{found.spread:g}}}' to keep it without the search", stacklevel=4)
            mech.home = found.q
        standing = stand(mech, contacts, tasks=None if own_tasks else {})
    except ModelError as exc:
        raise ModelError(f"{where('contacts')}: {exc}") from exc
    if own_tasks:
        return standing
    return standing.with_model(standing.model, tasks={"base": base_task(standing)})


CONTROLLER_KEYS = ("kp", "kd", "estimator_rate", "singular_margin")
"""What a robot file's ``controller:`` mapping may hold: the tracking gains' scalars kp
[1/s^2] and kd [1/s] (K_P = kp 1, K_D = kd 1), the passive estimator's rate [1/s], and the
margin below which a step is near-singular (docs/reliability.md)."""


def _controller(where: _Where, description: dict, mech: Mechanism) -> None:
    """The file's ``controller:`` gains onto ``mech.controller_gains``."""
    gains = _positive_mapping(where, description, "controller", CONTROLLER_KEYS)
    if gains is not None:
        mech.controller_gains = gains


def _drives(where: _Where, description: dict, mech: Mechanism) -> None:
    """The file's ``friction:``, ``encoder_offset:`` and ``torque_constant:`` keys onto ``mech``."""
    from ..core.validation import as_1d, positive_limits
    from ..errors import InputError
    from .drives import DEFAULT_SMOOTHING, MotorFriction

    friction = description.get("friction")
    if friction is not None:
        if not isinstance(friction, dict) or not set(friction) <= {"viscous", "coulomb", "velocity"}:
            raise ModelError(f"{where('friction')} must be a mapping with viscous: [...] and coulomb: [...] (one per "
                             f"motor, [N m s/rad] and [N m]) and optionally velocity: V [rad/s], got {friction!r}")
        try:
            mech.friction = MotorFriction.checked(friction.get("viscous", 0.0), friction.get("coulomb", 0.0), mech.n,
                                                  friction.get("velocity", DEFAULT_SMOOTHING))
        except InputError as exc:
            raise ModelError(f"{where('friction')}: {exc}") from exc
    constant = description.get("torque_constant")
    if constant is not None:
        try:
            k = positive_limits("torque_constant", constant, mech.n)
        except InputError as exc:
            raise ModelError(f"{where('torque_constant')}: {exc}") from exc
        mech.torque_constant = k
    offset = description.get("encoder_offset")
    if offset is not None:
        try:
            mech.encoder_offset = as_1d("encoder_offset", offset, mech.n)
        except InputError as exc:
            raise ModelError(f"{where('encoder_offset')}: {exc}") from exc


HOME_STARTS = 8
HOME_SPREADS = (0.5, 1.5, 3.0)
"""When the assembly nearest a robot file's neutral pose is near singular, HOME_STARTS guesses
are drawn around it at each of these spreads [rad] (:func:`projctl.model.assembly.assemblies`)."""


def _largest_change(mech: Mechanism, q: np.ndarray, given: np.ndarray,
                    among: list[int] | None = None) -> tuple[str, float]:
    """The joint (of ``among``; None: all) that moves most from ``given`` to q, and by how much
    (angles modulo 2 pi)."""
    delta = mech.difference(q, given)
    if among is not None:
        mask = np.zeros(delta.size, dtype=bool)
        mask[among] = True
        delta[~mask] = 0.0
    if not delta.size:
        return ("", 0.0)
    worst = int(np.argmax(np.abs(delta)))
    return mech.coordinate_names[worst], float(abs(delta[worst]))


def _clear_home(mech: Mechanism, given: np.ndarray, margin: float, finished) -> tuple[np.ndarray, Mechanism, str] | None:
    """A home for a file without one whose nearest assembly (Assumption 1 margin ``margin``)
    is near singular: of the assemblies drawn around ``given`` (:data:`HOME_SPREADS`), the
    nearest clear of singularities (over the joints that stay, idle spins aside), else the
    best-conditioned, where it is ten times better and above 1e-4. Returns (q, the finished
    mechanism, the sentence that says so), or None. ``finished(q)`` builds the mechanism at q
    with its idle motions locked."""
    scored = []
    for spread in HOME_SPREADS:
        for q in assemblies(mech, given, starts=HOME_STARTS, spread=spread):
            try:
                other = finished(q)
            except ModelError:
                continue
            keep = [mech.coordinate_names.index(c) for c in other.coordinate_names]
            scored.append((other.projection(other.home).assumption1_margin, _largest_change(mech, q, given, keep)[1],
                           q, other))
    clear = [item for item in scored if item[0] >= SINGULAR_MARGIN]
    best = min(clear, key=lambda item: item[1]) if clear else max(scored, key=lambda item: item[0], default=None)
    if best is None or best[0] < max(10.0 * margin, 1e-2 * SINGULAR_MARGIN):
        return None
    which = "nearest clear of singularities" if clear else "best-conditioned"
    return best[2], best[3], (f"the assembly nearest the file's neutral pose is near singular (Assumption 1 margin "
                              f"{margin:.3g}); projctl took the {which} of {len(scored)} assemblies found around it "
                              f"(margin {best[0]:.3g}, largest joint change {best[1]:.3g}): give a 'home' to choose one")


def _finish(mech: Mechanism, idle_mode: str) -> Mechanism:
    """The mechanism with its idle motions locked at home ("lock"), or itself ("keep")."""
    if idle_mode == "lock":
        from .idle import lock_idle

        return lock_idle(mech)
    return mech


def default_task(mech: Mechanism) -> dict[str, Task]:
    """The task of a robot file without ``tasks:``: the motor coordinates, x = q_a. With more
    motors than degrees of freedom (n > d), the d of them that determine the motion best (the
    largest smallest singular value of their rows of the null-space basis Z at home)."""
    proj = mech.projection(mech.home)
    coords = [int(c) for c in mech.active]
    if len(coords) > proj.d > 0:
        rows = proj.Z[coords]
        picks = (itertools.combinations(range(len(coords)), proj.d) if math.comb(len(coords), proj.d) <= 5000
                 else [tuple(range(proj.d))])
        best = max(picks, key=lambda c: np.linalg.svd(rows[list(c)], compute_uv=False)[-1])
        coords = [coords[i] for i in best]
    return {"motors": JointTask(tuple(coords), name="motors")}


def load_robot(path: str | Path, name: str | None = None, idle: str | None = None,
               floating: bool = False, contacts: Sequence | None = None, progress: bool = False) -> Mechanism:
    """Load a folder holding ``robot.urdf`` and ``robot.yaml`` (or a path to the YAML file).
    ``floating``: on a floating base, standing on the file's ``contacts:`` (as the file's
    ``floating: true``); ``contacts``: the feet (:class:`~.legged.Contact`) of a file that
    names none; ``progress``: a progress bar over a stance search (tqdm, on stderr).

    Raises:
        ModelError: a file is missing, unreadable or inconsistent (named with the key and line).
        AssemblyError: the home pose cannot be assembled.
    """
    if not isinstance(path, (str, Path)):
        raise ModelError(f"path must be a folder or a robot.yaml path, got {type(path).__name__}")
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    yml = path if path.is_file() else folder / "robot.yaml"
    if not yml.is_file():
        raise ModelError(f"no robot.yaml in {folder}")
    description, lines = _parse_yaml(yml)
    urdf_name = description.get("urdf", "robot.urdf")
    if not isinstance(urdf_name, str):
        raise ModelError(f"{_Where(str(yml), lines)('urdf')} must be a file name, got {urdf_name!r}")
    return load_description(folder / urdf_name, description, name or folder.name, source=str(yml), lines=lines,
                            idle=idle, floating=floating, contacts=contacts, progress=progress)
