r"""Joints: any joint of a fixed-base Pinocchio tree, written as one-coordinate joints.

projctl works in one coordinate vector q in R^N whose time derivative is the joint velocity
(q_dot = dq/dt), with one coordinate per one-axis joint. Every other joint of a fixed-base tree
is rewritten here, once, as a chain of one-axis joints at the same origin, the intermediate
bodies massless:

=====================================  =======================================  ============
Pinocchio joint (nq, nv)               one-coordinate joints                    exact?
=====================================  =======================================  ============
revolute, prismatic (1, 1)             itself                                   yes
continuous, ``RUB*`` (2, 1)            revolute about the same axis (the angle  yes
                                       atan2(sin, cos))
universal (2, 2)                       revolute about axis 1, then axis 2       yes
planar (4, 3)                          PX, PY, then RZ                          yes
translation (3, 3)                     PX, PY, PZ                               yes
free flyer (7, 6), the root only       PX, PY, PZ (world axes), then RZ, RY,    away from
                                       RX (the ball joint's chart)              b = +-pi/2
spherical ZYX (3, 3)                   RZ, RY, RX                               yes
spherical, quaternion (4, 3)           RZ, RY, RX (the angles of                away from
                                       R = Rz(a) Ry(b) Rx(c))                   b = +-pi/2
=====================================  =======================================  ============

Why not a configuration on the Lie group (q moved with ``pin.integrate``)? Every layer above
(the estimator, the laws, the RK4 plant, the compiled core and its C++ API) then keeps one
vector space with the motors at fixed indices of both q and q_dot, and one implementation.
The price is paid only by a ball joint, whose three angles are a chart of SO(3): the axes of
RZ and RX align when the middle angle reaches +-pi/2 (gimbal lock), 90 degrees from the
chart's centre, the pose of the joint in the tree (the URDF's zero). A physical ball joint
turns well under that (a cone of 30-45 degrees); :func:`chart_margin` gives cos of the middle
angle, and where it drops A_p loses rank, so Assumption 1's margin shows it.

The community format's conversions (``joint_type`` in a robot file, :mod:`.files`) go through
the same rewrite: ``SPHERICAL`` is RZ, RY, RX and ``UJOINT_XY`` is RX then RY, about the axes
of the joint's own frame, in the order written.

The sub-joints of a joint ``j`` are named ``j_rz``, ``j_ry``, ``j_rx`` (``j_px``... for
translations); a joint that stays one joint keeps its name. Frames keep their ids; a frame on
a rewritten joint moves to its last sub-joint, which carries the body. A floating base (a
free-flyer root) is the translation of the base in world axes followed by the ball joint's
chart of its orientation; its velocity coordinates are d/dt of those six numbers, not
Pinocchio's body twist. A standing or walking robot keeps its trunk far from pitch +-90
degrees, so the chart holds there; see docs/legged.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import ModelError

_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
_ONE = {"R": {"x": pin.JointModelRX, "y": pin.JointModelRY, "z": pin.JointModelRZ},
        "P": {"x": pin.JointModelPX, "y": pin.JointModelPY, "z": pin.JointModelPZ}}

CONVERSIONS = ("REVOLUTE", "SPHERICAL", "UJOINT_XY", "UJOINT_YZ", "UJOINT_ZX", "UJOINT_ZY", "FIXED")
"""The ``joint_type`` values of the community format (FIXED is handled by :mod:`.files`, with
Pinocchio's reduced model)."""


def _axis_joint(kind: str, axis: np.ndarray) -> pin.JointModel:
    """A one-axis revolute ("R") or prismatic ("P") joint about a unit axis."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    for name, e in _AXES.items():
        if np.allclose(axis, e, atol=1e-15):
            return _ONE[kind][name]()
    return pin.JointModelRevoluteUnaligned(axis) if kind == "R" else pin.JointModelPrismaticUnaligned(axis)


@dataclass(frozen=True)
class JointRewrite:
    """How one joint of the original tree is written in one-coordinate joints.

    Attributes:
        name: the original joint's name.
        kind: the original joint's Pinocchio type (its ``shortname``) or the conversion asked.
        names: the one-coordinate joints that replace it, from the parent side.
        exact: False for a ball joint (a chart of SO(3), see the module docstring).
    """

    name: str
    kind: str
    names: tuple[str, ...]
    exact: bool = True


@dataclass(frozen=True)
class JointChart:
    """The rewrite of a whole tree: the original joints and where their coordinates went.

    Attributes:
        rewrites: one :class:`JointRewrite` per original joint, in the tree's order.
        original: the original model (its configuration of size nq_original).
    """

    rewrites: tuple[JointRewrite, ...]
    original: pin.Model = field(repr=False)

    @property
    def balls(self) -> list[tuple[str, ...]]:
        """For each ball joint (quaternion, ZYX, or a robot file's SPHERICAL), the names of its
        three angles (z, y, x): the joints whose chart has a singularity."""
        return [r.names[-3:] for r in self.rewrites if r.kind in _BALLS]

    @property
    def floating(self) -> JointRewrite | None:
        """The floating base as written here: a free-flyer root (PX, PY, PZ, RZ, RY, RX) or a
        planar root (PX, PY, RZ: a floating base in the plane), or None."""
        first = self.rewrites[0] if self.rewrites else None
        return first if first is not None and first.kind in ("JointModelFreeFlyer", "JointModelPlanar") else None

    @property
    def changed(self) -> list[JointRewrite]:
        """The joints written as something else than themselves."""
        return [r for r in self.rewrites if r.names != (r.name,) or r.kind not in _PLAIN]

    def configuration(self, q_original: np.ndarray) -> np.ndarray:
        """projctl's coordinates q (N) of a configuration of the original model (nq_original):
        the angle of a continuous joint is atan2(sin, cos); a ball joint's quaternion
        (x, y, z, w) gives its ZYX angles."""
        q_original = np.asarray(q_original, dtype=float).ravel()
        if q_original.size != self.original.nq:
            raise ModelError(f"q_original must have nq = {self.original.nq} entries, got {q_original.size}")
        out: list[float] = []
        for j, rw in enumerate(self.rewrites, start=1):
            joint = self.original.joints[j]
            v = q_original[joint.idx_q : joint.idx_q + joint.nq]
            kind = joint.shortname()
            if rw.kind != kind:  # a conversion asked by a robot file: its own coordinate on the first axis
                out += [float(v[0]) if k == 0 and v.size == 1 else 0.0 for k in range(len(rw.names))]
            elif kind.startswith("JointModelRUB") or kind == "JointModelRevoluteUnboundedUnaligned":
                out.append(float(np.arctan2(v[1], v[0])))
            elif kind in ("JointModelSpherical", "JointModelFreeFlyer"):
                w = v[-4:]  # the quaternion (x, y, z, w), after a free flyer's translation
                roll, pitch, yaw = pin.rpy.matrixToRpy(pin.Quaternion(w[3], w[0], w[1], w[2]).normalized().matrix())
                out += [float(x) for x in v[:-4]] + [float(yaw), float(pitch), float(roll)]
            elif kind == "JointModelPlanar":
                out += [float(v[0]), float(v[1]), float(np.arctan2(v[3], v[2]))]
            else:
                out += [float(x) for x in v]
        return np.array(out)


_BALLS = ("JointModelSpherical", "JointModelSphericalZYX", "SPHERICAL", "JointModelFreeFlyer")
_CONFIGURATION = ("lowerPositionLimit", "upperPositionLimit", "positionLimitMargin")
_PER_COORDINATE = _CONFIGURATION + (
    "armature", "damping", "friction", "effortLimit", "lowerEffortLimit", "upperEffortLimit", "velocityLimit",
    "lowerVelocityLimit", "upperVelocityLimit", "lowerDryFrictionLimit", "upperDryFrictionLimit", "rotorGearRatio",
    "rotorInertia")
_PLAIN = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelPX", "JointModelPY", "JointModelPZ",
          "JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"}


def _rewrite(model: pin.Model, j: int, conversion: str | None) -> tuple[list[tuple[pin.JointModel, str]], str, bool]:
    """The one-coordinate joints of joint j, their names, the kind rewritten and whether exact."""
    name = model.names[j]
    joint = model.joints[j]
    kind = joint.shortname()
    if conversion is not None and conversion != "REVOLUTE":
        if joint.nv != 1:
            raise ModelError(f"joint {name!r} ({kind}) cannot be converted to {conversion}: the conversions of "
                             "the robot-file format apply to one-axis joints")
        if conversion == "SPHERICAL":
            return [(_ONE["R"][a](), f"{name}_r{a}") for a in "zyx"], conversion, False
        if conversion.startswith("UJOINT_") and len(conversion) == 9 and set(conversion[7:]) <= set("XYZ"):
            axes = conversion[7:].lower()
            return [(_ONE["R"][a](), f"{name}_r{a}") for a in axes], conversion, True
        raise ModelError(f"joint {name!r}: unknown conversion {conversion!r}; the format knows {list(CONVERSIONS)}")
    if kind in _PLAIN:
        return [(joint, name)], kind, True
    if kind == "JointModelFreeFlyer":
        if int(model.parents[j]) != 0:
            raise ModelError(f"joint {name!r} is a free flyer below another joint: projctl takes a free flyer only "
                             "as the root of the tree (a floating base)")
        return ([(_ONE["P"][a](), f"{name}_p{a}") for a in "xyz"]
                + [(_ONE["R"][a](), f"{name}_r{a}") for a in "zyx"]), kind, False
    if kind.startswith("JointModelRUB"):
        return [(_ONE["R"][kind[-1].lower()](), name)], kind, True
    if kind == "JointModelRevoluteUnboundedUnaligned":
        return [(pin.JointModelRevoluteUnaligned(joint.extract().axis), name)], kind, True
    if kind == "JointModelUniversal":
        u = joint.extract()
        return [(_axis_joint("R", u.axis1), f"{name}_r1"), (_axis_joint("R", u.axis2), f"{name}_r2")], kind, True
    if kind in ("JointModelSpherical", "JointModelSphericalZYX"):
        return [(_ONE["R"][a](), f"{name}_r{a}") for a in "zyx"], kind, kind == "JointModelSphericalZYX"
    if kind == "JointModelPlanar":
        return [(pin.JointModelPX(), f"{name}_px"), (pin.JointModelPY(), f"{name}_py"),
                (pin.JointModelRZ(), f"{name}_rz")], kind, True
    if kind == "JointModelTranslation":
        return [(_ONE["P"][a](), f"{name}_p{a}") for a in "xyz"], kind, True
    raise ModelError(f"joint {name!r} is a {kind}, which projctl does not rewrite in one-axis joints; model it "
                     "as revolute, prismatic, continuous, universal, planar, translation or spherical joints")


def needs_rewrite(model: pin.Model) -> bool:
    """Whether some joint of ``model`` is not a one-axis revolute or prismatic joint."""
    return any(model.joints[j].shortname() not in _PLAIN for j in range(1, model.njoints))


def one_coordinate_model(model: pin.Model, conversions: Mapping[str, str] | None = None) -> tuple[pin.Model, JointChart]:
    """``model`` rewritten in one-coordinate joints (see the module docstring), and its chart.

    Args:
        model: a fixed-base Pinocchio model.
        conversions: joint name -> a ``joint_type`` of the community format (``SPHERICAL``,
            ``UJOINT_XY``, ..., ``REVOLUTE``); the joint is replaced by that joint at its
            placement, about the axes of its own frame.

    Raises:
        ModelError: a floating base, a joint type with no rewrite, or a conversion that
            names an unknown joint.
    """
    conversions = dict(conversions or {})
    for name in conversions:
        if not model.existJointName(name):
            raise ModelError(f"conversion of {name!r}: the model has no such joint")
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    last = {0: 0}
    rewrites = []
    one_to_one: list[tuple[int, int]] = []  # (new joint, original joint) of the one-axis joints kept
    for j in range(1, model.njoints):
        subs, kind, exact = _rewrite(model, j, conversions.get(model.names[j]))
        parent = last[int(model.parents[j])]
        placement = model.jointPlacements[j]
        for k, (jm, sub_name) in enumerate(subs):
            parent = new.addJoint(parent, jm, placement if k == 0 else pin.SE3.Identity(), sub_name)
        new.appendBodyToJoint(parent, model.inertias[j], pin.SE3.Identity())
        last[j] = parent
        joint = model.joints[j]
        if len(subs) == 1 and joint.nq == 1 and joint.nv == 1:
            one_to_one.append((parent, j))
        rewrites.append(JointRewrite(model.names[j], kind, tuple(s[1] for s in subs), exact))
    # Frames in the original order (their ids kept where no joint frame is added), each joint
    # frame before the frames that hang from its joint: Pinocchio's reduced model, which locks
    # joints (:mod:`.idle`), needs that order. A joint without a frame of its own (a rewritten
    # joint's sub-joints, or any joint of a model built by hand) gets one, as the URDF parser
    # makes them, just before the first frame that needs it.
    original_joint_frames = {f.name for f in model.frames if f.type == pin.FrameType.JOINT}
    frame_of: dict[int, int] = {0: 0}
    pending = {jid for jid in range(1, new.njoints) if new.names[jid] not in original_joint_frames}

    def ensure(jid: int) -> None:
        if jid in pending:
            pending.discard(jid)
            parent = int(new.parents[jid])
            ensure(parent)
            frame_of[jid] = new.addFrame(pin.Frame(new.names[jid], jid, frame_of.get(parent, 0), pin.SE3.Identity(),
                                                   pin.FrameType.JOINT), False)

    index = {0: 0}
    # (frame 0 is the universe, which pin.Model() made) each frame after its parent frame: a
    # model whose root joint was locked (buildReducedModel) can list a frame before its parent
    order: list[int] = []
    placed, deferred = {0}, []
    for i in range(1, len(model.frames)):  # the given order wherever it already has parents first
        deferred.append(i)
        moved = True
        while moved:
            moved = False
            for k in list(deferred):
                parent = int(model.frames[k].parentFrame)
                if parent in placed or parent == k:
                    order.append(k)
                    placed.add(k)
                    deferred.remove(k)
                    moved = True
    order += deferred
    for i in order:
        f = model.frames[i]
        jid = last[int(f.parentJoint)]
        ensure(jid)
        kind = f.type
        if kind == pin.FrameType.JOINT and not new.existJointName(f.name):
            kind = pin.FrameType.OP_FRAME  # the rewritten joint's name stays, as a frame on its last sub-joint
        index[i] = new.addFrame(pin.Frame(f.name, jid, index.get(int(f.parentFrame), 0), f.placement, kind, f.inertia),
                                False)
        if kind == pin.FrameType.JOINT:
            frame_of[jid] = index[i]
    for jid in sorted(pending):
        ensure(jid)
    # The limits, friction and rotor terms of the joints kept one-to-one; the new joints keep
    # the defaults addJoint gave them (no limits).
    for attr in _PER_COORDINATE:
        src, dst = np.asarray(getattr(model, attr), dtype=float), np.array(getattr(new, attr), dtype=float)
        by_q = src.size == model.nq and attr in _CONFIGURATION
        for jnew, jold in one_to_one:
            a, b = new.joints[jnew], model.joints[jold]
            dst[a.idx_q if by_q else a.idx_v] = src[b.idx_q if by_q else b.idx_v]
        setattr(new, attr, dst)
    return new, JointChart(tuple(rewrites), model)


def chart_margin(chart: JointChart | None, names: list[str], q: np.ndarray) -> float:
    """The smallest |cos b| over the ball joints' middle angles b at q (``names``: the
    coordinate names of q): 1 at the chart's centre, 0 at gimbal lock (b = +-pi/2); 1.0
    without ball joints. A ball with one of its three angles locked (:mod:`.idle`) is a
    universal joint, whose two axes stay apart, and is skipped."""
    index = {n: i for i, n in enumerate(names)}
    margins = [abs(np.cos(q[index[b[1]]])) for b in (chart.balls if chart else ()) if all(x in index for x in b)]
    return float(min(margins)) if margins else 1.0
