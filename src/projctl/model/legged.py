r"""Legs on the ground: a floating base, and contacts as closures to the world.

A robot standing on its feet is a parallel mechanism: the ground is the base, the legs are
the chains, the trunk is the platform and each foot in contact is a loop closure to the
world. This module writes both pieces in projctl's terms (see ``docs/legged.md``):

* :func:`floating` puts a free-flyer root under a fixed-base mechanism: six passive
  coordinates, the base's translation in world axes [m] then its Z-Y-X angles [rad] (the
  chart of :mod:`.joints`), on which the whole tree hangs.
* A :class:`Contact` is a frame touching the ground. In contact it is a :class:`~.frames.Closure`
  against its placement at touch-down: a flat foot (``"6d"``) fixes the whole placement, a
  point foot (``"3d"``) its position; a planar mechanism's feet keep the plane:
  ``"planar-flat"`` (the position and the rotation in the plane) and ``"planar-point"``. The closure's multipliers are the ground's wrench on the foot.

The ground is the plane through the contact whose normal n is opposite to gravity. A
contact's axes are n (z) and the foot frame's x axis projected on the ground (x): its force
components are taken along them, its moment about the sole's centre (the frame's origin
plus ``offset``, in the frame's axes). The conditions the wrench must meet (the friction
pyramid, the normal force's floor, the centre of pressure in the sole) are the compiled
core's (``_core.ContactSet``).

:func:`stand` makes the mechanism of a contact set, and :func:`switch` the mechanism of
another set at a given state (a foot lifts off, a foot lands): P changes with the closure
set and the law keeps its form.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import AssemblyError, InputError, ModelError
from .frames import Closure, JointTask
from .joints import JointChart, one_coordinate_model
from .mechanism import Mechanism

KINDS = {"6d": ((0, 1, 2), (0, 1, 2)), "3d": ((0, 1, 2), ()), "planar-flat": ((0, 2), (1,)),
         "planar-point": ((0, 2), ())}
"""A contact's type: the translation and rotation components of its closure, in the
contact's axes (x and y along the ground, z its normal); a planar mechanism's contacts keep
the plane of x and z (the rotation about y, for a flat foot)."""

CONTACT_PREFIX = "contact "
"""The name of a contact's closure: ``"contact <frame>"``."""


@dataclass(frozen=True)
class Contact:
    r"""A frame that touches the ground.

    Args:
        frame: the frame of the model (the foot).
        kind: ``"6d"`` a flat foot (force and moment), ``"3d"`` a point foot (force); for a
            mechanism in a vertical plane (the plane of gravity and the frame's x axis),
            ``"planar-flat"`` (the force in the plane and the moment about its normal) and
            ``"planar-point"`` (the force in the plane).
        mu: the friction coefficient (the cone |f_t| <= mu f_n).
        sole: a flat foot's sole, (length along the contact's x, width along its y) [m]; the
            centre of pressure stays in it.
        offset: the sole's centre from the frame's origin, in the frame's axes [m].
        min_normal: the least normal force f_n the allocation keeps [N] (> 0: a margin
            against lift-off).
        faces: the faces of the friction pyramid inscribed in the cone (a multiple of 4;
            its vertices lie on the contact's axes).
        margin: the share of the cone and of the sole kept in reserve (in [0, 1)): the
            allocation keeps the force within (1 - margin) mu f_n and the centre of pressure
            within (1 - margin) of the sole's half sides. A plan on the sole's very edge tips
            a real foot at the first model error.
        weight: [(N m)^2 / N^2] the allocation minimises ||tau_a||^2 + weight (|f_t|^2 +
            |m|^2 / l^2) (l the sole's longer half side; the force alone for a point foot)
            over the torques that produce the motion: the least torque that leans on the
            friction and the sole's edges least. Zero: the least torque, which rides the
            cone's and the sole's bounds wherever that saves torque; a real foot creeps and
            turns there (docs/legged.md). The default 1 prices a newton along the ground like a
            newton metre at a motor.
    """

    frame: str
    kind: str = "6d"
    mu: float = 0.7
    sole: tuple[float, float] = (0.0, 0.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    min_normal: float = 1.0
    faces: int = 8
    margin: float = 0.2
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise ModelError(f"contact frame must be a frame name, got {self.frame!r}")
        if self.kind not in KINDS:
            raise ModelError(f"contact {self.frame!r}: type must be one of {list(KINDS)}, got {self.kind!r}")
        if not (np.isfinite(self.mu) and self.mu > 0):
            raise ModelError(f"contact {self.frame!r}: mu must be a friction coefficient > 0, got {self.mu!r}")
        sole = tuple(float(s) for s in np.ravel(self.sole))
        if len(sole) != 2 or not all(np.isfinite(s) and s >= 0 for s in sole):
            raise ModelError(f"contact {self.frame!r}: sole must be [length, width] >= 0 [m], got {self.sole!r}")
        if (self.kind == "6d" and min(sole) <= 0) or (self.kind == "planar-flat" and sole[0] <= 0):
            raise ModelError(f"contact {self.frame!r}: a flat foot (type {self.kind}) needs a sole [length, width] "
                             f"> 0 [m] (a planar one, its length); got {list(sole)}")
        offset = tuple(float(s) for s in np.ravel(self.offset))
        if len(offset) != 3 or not all(np.isfinite(offset)):
            raise ModelError(f"contact {self.frame!r}: offset must be [x, y, z] [m], got {self.offset!r}")
        if not (np.isfinite(self.min_normal) and self.min_normal >= 0):
            raise ModelError(f"contact {self.frame!r}: min_normal must be >= 0 [N], got {self.min_normal!r}")
        if not (isinstance(self.faces, (int, np.integer)) and self.faces >= 4 and self.faces % 4 == 0):
            raise ModelError(f"contact {self.frame!r}: faces must be a multiple of 4, at least 4; got {self.faces!r}")
        if not (np.isfinite(self.margin) and 0 <= self.margin < 1):
            raise ModelError(f"contact {self.frame!r}: margin must lie in [0, 1), got {self.margin!r}")
        if not (np.isfinite(self.weight) and self.weight >= 0):
            raise ModelError(f"contact {self.frame!r}: weight must be >= 0 [(N m)^2 / N^2], got {self.weight!r}")
        object.__setattr__(self, "sole", sole)
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "mu", float(self.mu))
        object.__setattr__(self, "min_normal", float(self.min_normal))
        object.__setattr__(self, "weight", float(self.weight))

    @property
    def name(self) -> str:
        """The name of its closure."""
        return CONTACT_PREFIX + self.frame

    def centre(self, model: pin.Model, data: pin.Data) -> np.ndarray:
        """The sole's centre in world axes [m]: the frame's origin plus ``offset``, from the
        frame placements in ``data`` (updated by the caller)."""
        return data.oMf[model.getFrameId(self.frame)].act(np.asarray(self.offset))

    @property
    def size(self) -> int:
        t, r = KINDS[self.kind]
        return len(t) + len(r)


@dataclass(frozen=True)
class Ground:
    """The ground: its unit normal n in world axes (opposite to gravity)."""

    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    @property
    def axes(self) -> np.ndarray:
        """A rotation whose z axis is the normal (the ground's axes: x and y along it)."""
        return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), self.normal).matrix()

    def along(self, v: np.ndarray) -> np.ndarray:
        """The part of the vector v along the ground, v - n (n . v)."""
        v = np.asarray(v, dtype=float)
        return v - self.normal * float(self.normal @ v)

    def level(self, rotation: np.ndarray) -> tuple[int, np.ndarray]:
        """(k, R): the axis k of ``rotation`` nearest the normal, and the rotation turned
        by the least angle so that this axis (its sign kept) lies along the normal."""
        along = rotation.T @ self.normal
        k = int(np.argmax(np.abs(along)))
        turn = pin.Quaternion.FromTwoVectors(np.sign(along[k]) * rotation[:, k], self.normal).matrix()
        return k, turn @ rotation


def ground_of(model: pin.Model) -> Ground:
    """The ground of a model: its normal is opposite to the model's gravity."""
    g = np.asarray(model.gravity.linear, dtype=float)
    if not np.linalg.norm(g) > 0:
        raise ModelError("contacts need gravity: the ground's normal is opposite to it; give the model a gravity")
    return Ground(-g / np.linalg.norm(g))


def contact_axes(rotation: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """R_c: the contact's axes in world, z the ground's normal, x the foot frame's x axis
    projected on the ground (its y axis where x is nearly normal)."""
    for axis in (rotation[:, 0], rotation[:, 1]):
        x = axis - normal * float(normal @ axis)
        if np.linalg.norm(x) > 1e-3:
            x = x / np.linalg.norm(x)
            return np.column_stack([x, np.cross(normal, x), normal])
    raise ModelError("contact frame has no axis along the ground")  # (x and y cannot both be normal)


def contact_closure(mech: Mechanism, contact: Contact, q: np.ndarray) -> Closure:
    """The closure of ``contact`` at its placement at q (its touch-down)."""
    if not mech.model.existFrame(contact.frame):
        names = [f.name for f in mech.model.frames]
        raise ModelError(f"contact {contact.frame!r}: unknown frame; the model's frames are {names}")
    data = mech.model.createData()
    pin.framesForwardKinematics(mech.model, data, np.asarray(q, dtype=float))
    placement = data.oMf[mech.model.getFrameId(contact.frame)]
    axes = contact_axes(placement.rotation, ground_of(mech.model).normal)
    translation, turns = KINDS[contact.kind]
    # the rotation rows are components of log3(R_t^T R) along the foot's own axes at touch-down
    rotation: tuple[int, ...] = (0, 1, 2) if len(turns) == 3 else ()
    if len(turns) == 1:
        along = placement.rotation.T @ axes[:, turns[0]]
        rotation = (int(np.argmax(np.abs(along))),)
        if abs(along[rotation[0]]) < 1 - 1e-6:
            raise ModelError(f"contact {contact.frame!r} ({contact.kind}): one axis of the frame must be normal to "
                             "the mechanism's plane (the plane of gravity and the frame's x axis)")
    return Closure(contact.frame, None, translation=translation, rotation=rotation, target=pin.SE3(placement),
                   axes=axes, name=contact.name)


def contact_wrench_map(closure: Closure, contact: Contact) -> np.ndarray:
    r"""The 6 x size map from a contact closure's multipliers to the ground's wrench on the
    foot (f [N]; m about the sole's centre [N m]), in the contact's axes R_c.

    The translation rows' multipliers are the force along the selected axes of R_c; the
    rotation rows' (of log3(R_t^T R)) the moment about the frame's origin in the target's
    axes R_t, so m_o = R_c^T R_t lambda_r; about the sole's centre s = o + R_t offset,
    m_s = m_o - c x f with c = R_c^T R_t offset."""
    Rc, Rt = closure.axes, closure.target.rotation
    nt = len(closure.translation)
    out = np.zeros((6, closure.size))
    for j, comp in enumerate(closure.translation):
        out[comp, j] = 1.0
    out[3:, :nt] = -pin.skew(Rc.T @ Rt @ np.asarray(contact.offset)) @ out[:3, :nt]
    if closure.rotation:
        rot = Rc.T @ Rt
        out[3:, nt:] = rot[:, list(closure.rotation)]
    return out


def contact_set(mech: Mechanism):
    """The compiled contact set (``_core.ContactSet``) of a mechanism's contacts: each one's
    rows among the closures and its wrench map."""
    from .. import _core

    rows, row = {}, 0
    for c in mech.closures:
        rows[c.label] = (row, c)
        row += c.size
    out = []
    for contact in mech.contacts:
        start, closure = rows[contact.name]
        length, width = contact.sole
        flat = contact.kind in ("6d", "planar-flat")
        # (a planar foot has no moment about its x axis: any sole width holds it)
        keep = 1.0 - contact.margin
        # a flat foot's yaw moment within a conservative share of its torsional friction:
        # |m_z| <= mu (min(L, W) / 4) f_z (the sliding friction of a sole's points reaches
        # further, but shares the budget with the force along the ground)
        torsion = min(length, width) / 4 if contact.kind == "6d" else 0.0
        out.append(_core.Contact(contact.frame, start, closure.size, contact_wrench_map(closure, contact),
                                 keep * contact.mu, contact.min_normal, contact.faces, flat, keep * length / 2,
                                 keep * (width or length) / 2, keep * torsion, contact.weight))
    return _core.ContactSet(out, mech.r)


def floating(mech: Mechanism, base: str = "base", planar: bool = False,
             inertia: pin.Inertia | None = None) -> Mechanism:
    """The mechanism on a free-flyer root: the tree of ``mech`` hangs from a body ``base``
    whose placement is six passive coordinates ``base_px``, ``base_py``, ``base_pz`` [m]
    (world axes) then ``base_rz``, ``base_ry``, ``base_rx`` [rad] (R = Rz Ry Rx). The home
    is the base at the origin, the joints at ``mech.home``. Without contacts the base is free
    and no motor moves it: give it contacts with :func:`stand`.

    Args:
        planar: a mechanism in the x-y plane gets a planar root instead, ``base_px``,
            ``base_py`` [m] and ``base_rz`` [rad] (its other three would be free).
        inertia: the base body's own inertia (a trunk, a pelvis); None: massless.
    """
    if mech.floating:
        raise ModelError(f"mechanism {mech.name!r} already has a floating base")
    if mech.model.existFrame(f"{base}_body") or mech.model.existJointName(base):
        raise ModelError(f"the mechanism already has a joint or frame named {base!r}: give floating() another base")
    root = pin.Model()
    root.name = mech.model.name
    root.gravity = mech.model.gravity
    joint = root.addJoint(0, pin.JointModelPlanar() if planar else pin.JointModelFreeFlyer(), pin.SE3.Identity(),
                          base)
    root.appendBodyToJoint(joint, pin.Inertia.Zero() if inertia is None else inertia, pin.SE3.Identity())
    frame = root.addFrame(pin.Frame(f"{base}_body", joint, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    joined = pin.appendModel(root, mech.model, frame, pin.SE3.Identity())
    joined.gravity = mech.model.gravity  # (appendModel keeps the default gravity)
    model, chart = one_coordinate_model(joined)
    if mech.chart is not None:
        original = pin.appendModel(root, mech.chart.original, frame, pin.SE3.Identity())
        chart = JointChart(chart.rewrites[:1] + mech.chart.rewrites, original)
    k = 3 if planar else 6
    home = np.concatenate([np.zeros(k), mech.home])
    velocity = np.concatenate([np.zeros(k), mech.home_velocity])
    tasks = {name: JointTask(tuple(c + k for c in t.coordinates), t.name) if isinstance(t, JointTask) else t
             for name, t in mech.tasks.items()}
    other = Mechanism(model, mech.active_names, mech.loops, tasks, home, name=mech.name,
                      description=mech.description, torque_limit=mech.torque_limit, rtol=mech.rtol,
                      home_velocity=velocity)
    other.chart = chart
    for attr in ("params", "urdf", "friction", "encoder_offset", "torque_constant"):
        setattr(other, attr, getattr(mech, attr))
    other.controller_gains = dict(mech.controller_gains)
    other.locked_idle = list(mech.locked_idle)
    return other


def base_coordinates(mech: Mechanism) -> list[int]:
    """The coordinates of the floating base (px, py, pz, rz, ry, rx; px, py, rz for a planar
    one), or [] for a fixed base."""
    rw = mech.chart.floating if mech.chart is not None else None
    if rw is None:
        return []
    return [mech.coordinate_names.index(n) for n in rw.names]


def stand(mech: Mechanism, contacts: Sequence[Contact], active: Sequence[str] | None = None,
          tasks: dict | None = None, height: float | None = 0.0) -> Mechanism:
    """The mechanism of a floating robot on the ground: its loops and the closures of its
    contacts in contact (``active``: their frames; None: all), placed at the home.

    Args:
        mech: a mechanism with a floating base (:func:`floating`), or a fixed-base one, which
            is put on one.
        contacts: every contact the robot has (the inactive ones are kept for :func:`switch`).
        active: the frames in contact at the home; None: all of them.
        tasks: the tasks (None: the mechanism's).
        height: the ground's height along its normal [m]: the base is moved along the normal
            so that the lowest active contact (its sole's centre) lies on it; None: as it is.

    Raises:
        ModelError: an unknown frame, a contact named twice, an active frame without a contact.
    """
    if not mech.floating:
        mech = floating(mech)
    contacts = tuple(contacts)
    frames = [c.frame for c in contacts]
    if len(set(frames)) != len(frames):
        raise ModelError(f"contacts name a frame twice: {frames}")
    for c in contacts:
        if not isinstance(c, Contact):
            raise ModelError(f"contacts must be Contact objects, got {type(c).__name__}")
        if not mech.model.existFrame(c.frame):
            raise ModelError(f"contact {c.frame!r}: unknown frame of {mech.name!r}")
    active = frames if active is None else list(active)
    unknown = sorted(set(active) - set(frames))
    if unknown:
        raise ModelError(f"active contacts {unknown} are not among the contacts {frames}")
    home = mech.home.copy()
    normal = ground_of(mech.model).normal
    if height is not None and active:
        data = mech.model.createData()
        pin.framesForwardKinematics(mech.model, data, home)
        lows = []
        for c in contacts:
            if c.frame in active:
                lows.append(float(normal @ c.centre(mech.model, data)))
        for i in base_coordinates(mech):
            axis = mech.coordinate_names[i][-2:]
            if axis in ("px", "py", "pz"):
                home[i] += (height - min(lows)) * normal["xyz".index(axis[1])]
    return _on_ground(mech, contacts, active, home, tasks)


def _on_ground(mech: Mechanism, contacts: tuple[Contact, ...], active: Sequence[str], q: np.ndarray,
               tasks: dict | None, targets: dict[str, Closure] | None = None) -> Mechanism:
    targets = targets or {}
    by_frame = {c.frame: c for c in contacts}
    closures = list(mech.loops)
    for frame in active:
        closures.append(targets.get(frame) or contact_closure(mech, by_frame[frame], q))
    other = mech.with_model(mech.model, closures, mech.tasks if tasks is None else tasks)
    other.home = np.asarray(q, dtype=float).copy()
    other.contacts = tuple(by_frame[f] for f in active)
    other.contact_catalog = contacts
    return other


def switch(mech: Mechanism, active: Sequence[str], q: np.ndarray) -> Mechanism:
    """The mechanism of another contact set at the state q: the contacts still in contact
    keep their placements, the ones that land are placed at q; the loops, the tasks and
    everything else stay."""
    catalog = getattr(mech, "contact_catalog", ())
    frames = [c.frame for c in catalog]
    unknown = sorted(set(active) - set(frames))
    if unknown:
        raise InputError(f"active must name contacts among {frames}, got {unknown}")
    kept = {c.frame: closure for c in mech.contacts for closure in mech.closures if closure.label == c.name}
    return _on_ground(mech, tuple(catalog), list(active), q, None, {f: kept[f] for f in active if f in kept})


def com_from_sole(mech: Mechanism, contact: Contact, q: np.ndarray) -> np.ndarray:
    """c - s [m] in world axes at q: the centre of mass c from the centre of the contact's
    sole s."""
    data = mech.model.createData()
    com = pin.centerOfMass(mech.model, data, q)  # (and the joints' placements at q)
    pin.updateFramePlacements(mech.model, data)
    return com - contact.centre(mech.model, data)


def balance_gains(mech: Mechanism, contact: str, q: np.ndarray | None = None) -> tuple[float, float]:
    r"""(kp [1/s^2], kd [1/s]) = (omega^2, 2 omega), omega = sqrt(|g| / h), for the base's
    rows while the robot stands on the one contact ``contact`` at q (None: the home); h [m]
    is the centre of mass's height above that contact's sole, along the ground's normal.

    On one foot, every acceleration of the base is carried by that sole's wrench. In the
    linear inverted pendulum of height h the centre of pressure p then answers a commanded
    acceleration with p = c - c_ddot / omega^2, so the gains kp = omega^2, kd = 2 omega move it
    from under the centre of mass by e + 2 e_dot / omega for a tracking error e, a feedback
    of the capture point (whose offset is e + e_dot / omega). A sole of a few centimetres
    carries that for millimetre errors; gains well above it ask more of the sole than it has,
    and excite the stance foot's compliance, which encoders do not see (docs/legged.md, on
    one foot).
    """
    catalog = {c.frame: c for c in getattr(mech, "contact_catalog", ())}
    if contact not in catalog:
        raise InputError(f"contact must name a contact among {list(catalog)}, got {contact!r}")
    q = mech.home if q is None else np.asarray(q, dtype=float)
    if q.shape != (mech.model.nq,) or not np.all(np.isfinite(q)):
        raise InputError(f"q must be a finite configuration of {mech.model.nq} coordinates")
    height = float(ground_of(mech.model).normal @ com_from_sole(mech, catalog[contact], q))
    if not height > 0:
        raise InputError(f"the centre of mass lies {height:.3g} m above the sole of {contact!r}, not above it: "
                         "stand the robot first (projctl.model.legged.stance)")
    omega = float(np.sqrt(np.linalg.norm(mech.model.gravity.linear) / height))
    return omega**2, 2.0 * omega


def weight_of(mech: Mechanism) -> float:
    """The robot's weight, its total mass times |g| [N]."""
    return float(pin.computeTotalMass(mech.model) * np.linalg.norm(mech.model.gravity.linear))


DEFAULT_SOLE = (0.15, 0.15)
"""The sole [length, width] [m] of a flat foot named without one (``projctl simulate
--contacts``)."""

def flat_feet(frames: str | Sequence[str]) -> list[Contact]:
    """Flat feet (6d contacts of :data:`DEFAULT_SOLE`, the other settings Contact's
    defaults) on these frames: a comma-separated text (``projctl simulate --contacts``) or a
    sequence of names."""
    names = [f.strip() for f in (frames.split(",") if isinstance(frames, str) else frames) if str(f).strip()]
    if not names:
        raise InputError(f"contacts must name frames (comma-separated), got {frames!r}")
    return [Contact(str(f), sole=DEFAULT_SOLE) for f in names]


BASE_FRAME = "base_body"
"""The frame of the body :func:`floating` adds (its base is ``"base"``)."""

STANCE_DEPTHS = (0.6, 0.7, 0.8, 0.9)
"""The feet's depths below the base that :func:`stance` tries, as shares of their depth in
the start pose (a leg as designed is near its full length; a bent one is farther from the
singularity of a straight knee)."""

STANCE_COM_TOLERANCE = 0.01
"""[m] the largest horizontal distance of the centre of mass from the feet's centroid in a
pose :func:`stance` keeps."""

STANCE_SPREADS = (1.0, 1.25, 1.5)
"""The scales of the feet's horizontal offsets from their centroid that :func:`stance` tries
(a wider stance resists a sideways push with less friction)."""


BASE_ROWS_SHARE = 0.1
"""The least share of the best-conditioned choice of the base's rows that :func:`base_task`
accepts for a choice it prefers (more of the position)."""


def base_task(mech: Mechanism, frame: str = BASE_FRAME, q: np.ndarray | None = None):
    """The task of a standing robot's base (a :class:`~.frames.FrameTask` named "base"): d of
    its six rows, d the degrees of freedom at q (None: the home), as many of the position's
    [m] as the legs can move, then rotations [rad] (about z, then y, then x).

    Legs of six joints move the base in all six: its position, then as many rotations as d
    allows. Legs of fewer may not move it along every axis with level feet: on two flat feet
    a leg of five joints keeps its foot's place across its hip, so the base's sideways motion
    comes only with a roll. The rows are chosen on the tangent space: of the choices of d rows,
    the first in that order of preference whose least singular value sigma_min(J_rows Z) is
    at least :data:`BASE_ROWS_SHARE` of the best choice's (J the frame's Jacobian, linear and
    angular velocity in world axes; Z an orthonormal basis of the null space of A).
    """
    import itertools

    import scipy.linalg

    from .frames import FrameTask

    q = mech.home if q is None else np.asarray(q, dtype=float)
    d = mech.projection(q).d
    if d >= 6 or d <= 0:
        rows = [0, 1, 2, 5, 4, 3][: max(0, min(6, d))]
    else:
        model = mech.model
        if not model.existFrame(frame):
            raise ModelError(f"base_task: {frame!r} is no frame of {mech.name!r}")
        J = pin.computeFrameJacobian(model, model.createData(), q, model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)
        Z = scipy.linalg.null_space(mech.constraints(q)[1]) if mech.r else np.eye(mech.N)
        JZ = J @ Z
        # (preference: px, py, pz, then the rotations about z, y, x; rows 3-5 are about x, y, z)
        choices = list(itertools.combinations([0, 1, 2, 5, 4, 3], d))
        sigma = [float(np.linalg.svd(JZ[list(c)], compute_uv=False)[-1]) for c in choices]
        best = max(sigma)
        rows = list(next(c for c, s_ in zip(choices, sigma) if s_ >= BASE_ROWS_SHARE * best))
    translation = tuple(sorted(i for i in rows if i < 3))
    rotation = tuple(sorted(i - 3 for i in rows if i >= 3))
    return FrameTask(frame, None, translation=translation, rotation=rotation, name="base")


def standing_pose(mech: Mechanism, contacts: Sequence[Contact], q: np.ndarray, angle: float = 1e-3,
                  height: float = 1e-3) -> bool:
    """Whether q stands the robot on these feet: each foot level (the axis of its frame
    nearest the ground's normal within ``angle`` [rad] of it) and every sole's centre at one
    height along the normal (within ``height`` [m])."""
    data = mech.model.createData()
    pin.framesForwardKinematics(mech.model, data, np.asarray(q, dtype=float))
    n = ground_of(mech.model).normal
    heights = []
    for c in contacts:
        if not mech.model.existFrame(c.frame):
            raise ModelError(f"contact {c.frame!r}: unknown frame of {mech.name!r}")
        placement = data.oMf[mech.model.getFrameId(c.frame)]
        if float(np.max(np.abs(placement.rotation.T @ n))) < np.cos(angle):
            return False
        heights.append(float(n @ c.centre(mech.model, data)))
    return bool(np.ptp(heights) <= height) if heights else True


@dataclass(frozen=True)
class Stance:
    """A standing pose (:func:`stance`).

    Attributes:
        q: the configuration: loops closed, every foot level, the base level at its height of
            the start pose.
        depth: the feet's depth below the base [m].
        spread: the scale of the feet's horizontal offsets from their centroid, against the
            start pose's.
        margin: the product of the actuation margin and the margin of the base's task
            (:func:`base_task`), sigma_min(Z_a) sigma_min(Lambda P), at q (the near-singular
            rule's quantity, docs/reliability.md).
        com_offset: the horizontal distance of the centre of mass from the feet's centroid [m].
        tried: every (depth [m], spread, margin) tried (margin nan where the pose does not
            exist).
    """

    q: np.ndarray
    depth: float
    spread: float
    margin: float
    com_offset: float
    tried: tuple[tuple[float, float, float], ...]


def stance(mech: Mechanism, contacts: Sequence[Contact], start: np.ndarray | None = None,
           depth: float | None = None, spread: float | None = None, base: str = BASE_FRAME,
           progress: bool = False) -> Stance:
    r"""A standing pose of a floating robot on its flat or point feet: the loops closed, each
    foot level (the axis of its frame nearest the ground's normal n made parallel to it, its
    heading free), all feet at one depth below the base, the base in its placement of the
    start pose (where no candidate allows that, as legs of fewer than six joints may not, only
    level at its height, free along the ground and about the normal), and the centre of mass
    over the feet's centroid.

    The feet keep their horizontal places of the start pose relative to one another (spread
    about their centroid by ``spread``), moved together until the centre of mass lies over
    their centroid (rounds of the shift by the CoM's offset, until it is below 0.1 mm, after
    twelve, or where the legs reach no further). Where a leg cannot take its foot to a place
    (a leg of five joints keeps its level foot's place across its hip), the foot is placed
    along one of the ground's axes, the other free, or at the depth alone. Each pose is the
    nearest consistent configuration (:func:`.assembly.project`) with the feet's placements
    and the base's as closures: each candidate's from the start pose, each round's from the
    round before. Of the depths of :data:`STANCE_DEPTHS` and the spreads of
    :data:`STANCE_SPREADS` (or the ones given), the pose of largest margin (the product of the actuation and the
    base task's margins) is kept, the one farthest from the near-singular rule, among those
    whose centre of mass lies within :data:`STANCE_COM_TOLERANCE` of the feet's centroid.

    Args:
        mech: a mechanism on a floating base (:func:`floating`).
        contacts: the feet.
        start: the pose to start from (None: Pinocchio's neutral pose of the model, the pose
            the URDF was drawn in).
        depth: the feet's depth below the base [m] (None: chosen as above).
        spread: the scale of the feet's horizontal offsets from their centroid (1: as in the
            start pose; None: chosen as above).
        base: the base's frame.
        progress: show a progress bar over the candidates (tqdm, on stderr).

    Raises:
        ModelError: no floating base, an unknown frame, or no depth where the pose exists.
    """
    from .assembly import project
    from .diagnostics import diagnose

    if not mech.floating:
        raise ModelError(f"stance: mechanism {mech.name!r} has no floating base (projctl.model.legged.floating)")
    model = mech.model
    for name in [c.frame for c in contacts] + [base]:
        if not model.existFrame(name):
            raise ModelError(f"stance: {name!r} is no frame of {mech.name!r}")
    if spread is not None and not (np.isfinite(spread) and spread > 0):
        raise ModelError(f"stance: spread must be > 0, got {spread!r}")
    if depth is not None and not (np.isfinite(depth) and depth > 0):
        raise ModelError(f"stance: depth must be > 0 [m], got {depth!r}")
    data = model.createData()
    q0 = pin.neutral(model) if start is None else np.asarray(start, dtype=float).copy()
    ground = ground_of(model)
    n = ground.normal
    pin.framesForwardKinematics(model, data, q0)
    base_placement = pin.SE3(data.oMf[model.getFrameId(base)])
    level, ups, places = [], [], []
    for c in contacts:
        placement = data.oMf[model.getFrameId(c.frame)]
        up, rot = ground.level(placement.rotation)
        level.append(rot)
        ups.append(up)
        places.append(ground.along(placement.translation))
    height = float(n @ base_placement.translation)
    start_depth = float(np.mean([height - n @ data.oMf[model.getFrameId(c.frame)].translation for c in contacts]))
    if depth is None and not start_depth > 0:
        raise ModelError(f"stance: the feet of {mech.name!r} are not below its base in the start pose: give a depth")
    depths = (depth,) if depth is not None else tuple(f * start_depth for f in STANCE_DEPTHS)

    # the base's rotation with its axis nearest the normal along it (its rotation rows are
    # taken about the target's axes: x and y tilt it)
    level_base = ground.level(base_placement.rotation)[1]

    def closed(targets: Sequence[np.ndarray], translation: tuple[int, ...], guess: np.ndarray) -> np.ndarray:
        """The nearest consistent pose to ``guess`` with each foot level at its target (the
        ``translation`` components of it, in the ground's axes) and the base in place (with
        ``free_base``: level at its height only)."""
        closures = list(mech.loops)
        for c, rot, up, target in zip(contacts, level, ups, targets):
            closures.append(Closure(c.frame, None, translation=translation, rotation=tuple(i for i in range(3) if i != up),
                                    target=pin.SE3(rot, target), axes=ground.axes, name=f"stand {c.frame}"))
        if free_base:  # level at its height, free along the ground and about the normal
            closures.append(Closure(base, None, translation=(2,), rotation=(0, 1),
                                    target=pin.SE3(level_base, base_placement.translation), axes=ground.axes,
                                    name="stance base"))
        else:
            closures.append(Closure(base, None, translation=(0, 1, 2), rotation=(0, 1, 2), target=base_placement,
                                    name="stance base"))
        return project(mech.with_model(model, closures=closures, tasks={}), guess).q

    def feet_and_offset(q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """The feet's places along the ground at q, and the CoM's offset from their centroid."""
        com = pin.centerOfMass(model, data, q)  # (and the placements at q)
        pin.updateFramePlacements(model, data)
        feet = [ground.along(data.oMf[model.getFrameId(c.frame)].translation) for c in contacts]
        return feet, ground.along(com) - np.mean(feet, axis=0)

    def pose(dep: float, scale: float, guess: np.ndarray) -> tuple[np.ndarray, float]:
        # The feet at their start pose's places, spread about their centroid; where a leg
        # cannot reach its place at this depth, at the places nearest the start pose where
        # the feet are level at this depth. Then moved together under the centre of mass.
        # (a leg of five joints may keep its foot's place across its hip, or along it: the
        # place along one of the ground's axes then, or at least the depth)
        reach = None
        for translation in ((0, 1, 2), (0, 2), (1, 2), (2,)):
            try:
                reach = closed([p + n * (height - dep) for p in places], translation, guess)
                break
            except AssemblyError:
                if translation == (2,):
                    raise
        found = feet_and_offset(reach)[0]
        middle = np.mean(found, axis=0)
        wide = [middle + scale * (p - middle) for p in found]
        q = closed([p + n * (height - dep) for p in wide], (0, 1, 2), reach)
        feet, offset = feet_and_offset(q)
        axes = ground.axes
        for _ in range(12):
            if np.linalg.norm(offset) < 1e-4:
                break
            # (each round from the last: the feet move a little, and the pose with them). Where
            # the legs cannot take the feet along the whole offset (a leg of five joints keeps
            # its foot's place across it), along one of the ground's axes, the other free.
            moved = None
            for translation, step in (((0, 1, 2), offset), ((0, 2), axes[:, 0] * (axes[:, 0] @ offset)),
                                      ((1, 2), axes[:, 1] * (axes[:, 1] @ offset))):
                if not np.linalg.norm(step) > 1e-6:
                    continue
                try:
                    moved = closed([p + step + n * (height - dep) for p in feet], translation, q)
                    break
                except AssemblyError:
                    continue
            if moved is None:
                break  # (the legs reach no further: the last pose, with its offset)
            now_feet, now = feet_and_offset(moved)
            if not np.linalg.norm(now) < np.linalg.norm(offset):
                break
            q, feet, offset = moved, now_feet, now
        return q, float(np.linalg.norm(offset))

    spreads = (spread,) if spread is not None else STANCE_SPREADS
    tried: list[tuple[float, float, float]] = []
    best: Stance | None = None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(depths) * len(spreads), desc=f"stance of {mech.name}", unit="pose", leave=False)
    for free_base in (False, True):  # (the base free only where no pose holds it in place)
        if bar is not None and free_base:
            bar.reset()  # (a second pass over the same candidates)
        for dep in depths:
            for scale in spreads:  # (each from the start pose: a warm start would carry one's assembly mode on)
                if bar is not None:
                    bar.update()
                try:
                    q, off = pose(dep, scale, q0)
                except (AssemblyError, ModelError):
                    tried.append((dep, scale, float("nan")))
                    continue
                standing = _on_ground(mech, tuple(contacts), [c.frame for c in contacts], q, {})
                standing = standing.with_model(model, tasks={"base": base_task(standing, base)})
                dg = diagnose(standing, q)
                margin = float(dg.actuation_margin * dg.task_margin) if dg.assumption1 else 0.0
                tried.append((dep, scale, margin))
                if off > STANCE_COM_TOLERANCE:
                    continue  # (the centre of mass not over the feet: no stance)
                if best is None or margin > best.margin:
                    best = Stance(q, dep, scale, margin, off, ())
        if best is not None:
            break
    if bar is not None:
        bar.close()
    if best is None:
        raise ModelError(f"stance: no standing pose of {mech.name!r} (loops closed, feet level, the centre of mass "
                         f"within {STANCE_COM_TOLERANCE} m of the feet's centroid) at the depths "
                         f"{[round(d, 3) for d in depths]} m below its base and the spreads {list(spreads)}: give "
                         "another depth or start pose")
    return Stance(best.q, best.depth, best.spread, best.margin, best.com_offset, tuple(tried))
