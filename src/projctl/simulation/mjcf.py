r"""MJCF for a :class:`Mechanism`, generated from its Pinocchio model (one source of truth).

The open tree becomes nested bodies with hinge / slide joints (same names, placements,
masses and inertias as in Pinocchio); the loop closures become MuJoCo equality
constraints:

* a closure between two frames with all three translations and no rotation becomes a
  ``connect`` between two sites; with all six components, a ``weld``. A point closure
  restricted to some translations (a planar loop) also becomes a ``connect`` when the
  other components are held by the tree itself (checked on the home pose);
* a closure against a fixed world placement (e.g. the paper's slider) becomes a
  *carriage*: a body at the target with slide joints along the free translations and
  hinges about the free rotations, welded to the frame. This is the closed chain of
  the real mechanism, e.g. a carriage on a rail welded to link 4 at B (docs/theory.md).

A contact of a legged mechanism (:mod:`projctl.model.legged`) is no equality: its foot gets
its real geometry, a box of the sole (``CONTACT_THICKNESS`` thick, its bottom face in the
sole's plane) or a sphere of ``POINT_RADIUS`` for a point foot, with the contact's friction
coefficient, and the world a floor plane through the sole, normal opposite to gravity. Only
feet and floor collide.

Motors (gear 1, no control limit) act on the active joints; joint position and velocity
sensors sit on the active joints only. Equality constraints are soft in MuJoCo; the stiff
defaults of :class:`MjcfSettings` (solref = 2 timesteps, solimp 0.9999, ``diagexact``)
keep the violation near 1e-7.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ..model.frames import FrameMap
from ..model.mechanism import Mechanism

CARRIAGE_MASS = 1e-3  # [kg]
CONTACT_THICKNESS = 0.01  # [m] a flat foot's box
POINT_RADIUS = 0.01  # [m] a point foot's sphere
MIN_MASS = 1e-6  # [kg] given to massless intermediate bodies (MuJoCo needs mass on moving bodies)


@dataclass(frozen=True)
class MjcfSettings:
    """Solver settings of the generated model: timestep [s] (must divide the control period),
    integrator, and solref / solimp of the equality constraints (solref[0] = 2 timesteps).

    Measured on the paper's experiment at 1 kHz: timestep 0.25 ms keeps the closure
    residual near 1e-7 and x_A within 0.01 mm of the internal plant; 1 ms gives 7e-6 and
    0.17 mm, at the same wall time (the controller dominates).

    ``joint_damping`` [N m s/rad], ``joint_frictionloss`` [N m] and ``joint_armature``
    [kg m^2] are MuJoCo's joint attributes, on every joint: a plant the controller's model
    does not know (0: none).
    """

    timestep: float = 2.5e-4
    integrator: str = "RK4"
    contact_solref: tuple[float, float] = (2e-3, 1.0)  # the feet on the floor: stiff, critically damped
    noslip_iterations: int = 20  # MuJoCo's no-slip pass on the contacts (soft friction creeps without it)
    solref: tuple[float, float] = (5e-4, 1.0)
    solimp: tuple[float, float, float] = (0.9999, 0.9999, 0.001)
    diagexact: bool = True
    joint_damping: float = 0.0
    joint_frictionloss: float = 0.0
    joint_armature: float = 0.0


def _fmt(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def _quat(R: np.ndarray) -> str:
    q = pin.Quaternion(R)
    return _fmt([q.w, q.x, q.y, q.z])


def _joint_xml(model: pin.Model, j: int, s: MjcfSettings, motor: tuple[float, float] = (0.0, 0.0)) -> str:
    """A joint's MJCF element; ``motor``: the (viscous, Coulomb) friction of its motor, added
    to the settings' (MuJoCo's damping and frictionloss)."""
    joint = model.joints[j]
    short = joint.shortname()
    name = quoteattr(model.names[j])
    table = {"JointModelRX": ("hinge", (1, 0, 0)), "JointModelRY": ("hinge", (0, 1, 0)),
             "JointModelRZ": ("hinge", (0, 0, 1)), "JointModelPX": ("slide", (1, 0, 0)),
             "JointModelPY": ("slide", (0, 1, 0)), "JointModelPZ": ("slide", (0, 0, 1))}
    if short in table:
        kind, axis = table[short]
    elif short == "JointModelRevoluteUnaligned":
        kind, axis = "hinge", joint.extract().axis
    elif short == "JointModelPrismaticUnaligned":
        kind, axis = "slide", joint.extract().axis
    else:
        raise ModelError(f"joint {model.names[j]!r} of type {short} has no MJCF counterpart here")
    return (f'<joint name={name} type="{kind}" axis="{_fmt(axis)}" limited="false" '
            f'damping="{s.joint_damping + motor[0]:.17g}" frictionloss="{s.joint_frictionloss + motor[1]:.17g}" '
            f'armature="{s.joint_armature:.17g}"/>')


def _inertial_xml(inertia: pin.Inertia) -> str:
    mass = max(float(inertia.mass), MIN_MASS)
    rot = inertia.inertia
    if float(inertia.mass) < MIN_MASS:
        rot = np.eye(3) * MIN_MASS * 1e-2
    rot = rot + np.eye(3) * 1e-12  # strictly positive definite for the compiler
    full = [rot[0, 0], rot[1, 1], rot[2, 2], rot[0, 1], rot[0, 2], rot[1, 2]]
    return f'<inertial pos="{_fmt(inertia.lever)}" mass="{mass:.17g}" fullinertia="{_fmt(full)}"/>'


def _sites_of(mech: Mechanism) -> dict[int, list[str]]:
    """Frame names needed as sites, by parent joint."""
    names = set()
    for c in mech.closures:
        names.add(c.frame_a)
        if c.frame_b is not None:
            names.add(c.frame_b)
    for t in mech.tasks.values():
        if hasattr(t, "frame_a"):
            names.add(t.frame_a)
    for f in mech.model.frames:
        if f.name.endswith("_tip"):
            names.add(f.name)
    out: dict[int, list[str]] = {}
    for name in sorted(names):
        f = mech.model.frames[mech.model.getFrameId(name)]
        out.setdefault(int(f.parentJoint), []).append(name)
    return out


def _site_xml(mech: Mechanism, name: str) -> str:
    f = mech.model.frames[mech.model.getFrameId(name)]
    p = f.placement
    return f'<site name={quoteattr(name)} pos="{_fmt(p.translation)}" quat="{_quat(p.rotation)}" size="0.005"/>'


def is_planar(mech: Mechanism) -> bool:
    """All joints turn about z or slide in x-y: motion stays in the x-y plane."""
    kinds = {mech.model.joints[j].shortname() for j in range(1, mech.model.njoints)}
    return kinds <= {"JointModelRZ", "JointModelPX", "JointModelPY"}


def _free_components(c: FrameMap, planar: bool = False) -> tuple[list[int], list[int]]:
    """The carriage's free translations and rotations; for a planar mechanism only the in-plane ones
    (the weld then also holds z, theta_x, theta_y, which the planar tree already keeps)."""
    free_t = [i for i in range(3) if i not in c.translation and not (planar and i == 2)]
    free_r = [i for i in range(3) if i not in c.rotation and not (planar and i in (0, 1))]
    return free_t, free_r


def closure_kind(mech: Mechanism, c: FrameMap) -> str:
    """'connect', 'weld', 'carriage' or 'contact' (a foot on the floor): how a closure is
    written in MJCF (see the module docstring)."""
    if c.label in {k.name for k in mech.contacts}:
        return "contact"
    if c.frame_b is None:
        return "carriage"
    if len(c.translation) == 3 and len(c.rotation) == 3:
        return "weld"
    if not c.rotation:
        if len(c.translation) < 3:
            # The components the closure leaves out must be held by the tree (a planar loop).
            pa = mech.frame_position(mech.home, c.frame_a)
            pb = mech.frame_position(mech.home, c.frame_b)
            free = [i for i in range(3) if i not in c.translation]
            gap = np.abs((c.axes.T @ (pa - pb))[free]).max()
            if gap > 1e-9:
                raise ModelError(
                    f"closure {c.label!r} leaves translation components {free} free but they differ by "
                    f"{gap:.3g} m at home; MJCF has no partial point constraint between two bodies"
                )
        return "connect"
    raise ModelError(f"closure {c.label!r} with translation {c.translation} and rotation {c.rotation} between two "
                     "frames has no MJCF counterpart here (use all six, or translations only)")


def _sole(mech: Mechanism, c: FrameMap, contact) -> tuple[np.ndarray, np.ndarray]:
    """The sole's centre [m] and the contact's axes R_c in the foot frame's parent joint frame."""
    f = mech.model.frames[mech.model.getFrameId(c.frame_a)]
    R_local = f.placement.rotation @ c.target.rotation.T @ c.axes  # R_c in the joint's frame
    centre = f.placement.act(np.asarray(contact.offset))
    return centre, R_local


def _feet(mech: Mechanism, s: MjcfSettings) -> dict[int, list[str]]:
    """The feet's collision geometry, by parent joint (see the module docstring)."""
    out: dict[int, list[str]] = {}
    labels = {c.label: c for c in mech.closures}
    for contact in mech.contacts:
        c = labels[contact.name]
        centre, R = _sole(mech, c, contact)
        joint = int(mech.model.frames[mech.model.getFrameId(c.frame_a)].parentJoint)
        # a flat foot's torsional friction as the controller's bound: mu min(L, W) / 4 [m] (condim 4)
        torsion = contact.mu * min(contact.sole) / 4 if contact.kind == "6d" else 0.005
        condim = 4 if contact.kind == "6d" else 3
        friction = f'friction="{contact.mu:.17g} {torsion:.17g} 0.0001"'
        if contact.kind in ("6d", "planar-flat"):
            length, width = contact.sole
            half = np.array([length / 2, (width or length) / 2, CONTACT_THICKNESS / 2])
            pos = centre + R[:, 2] * CONTACT_THICKNESS / 2  # (its bottom face in the sole's plane)
            geom = (f'<geom name={quoteattr("foot_" + contact.frame)} type="box" size="{_fmt(half)}" '
                    f'pos="{_fmt(pos)}" quat="{_quat(R)}"')
        else:
            pos = centre + R[:, 2] * POINT_RADIUS
            geom = (f'<geom name={quoteattr("foot_" + contact.frame)} type="sphere" size="{POINT_RADIUS:.17g}" '
                    f'pos="{_fmt(pos)}"')
        out.setdefault(joint, []).append(geom + f' contype="1" conaffinity="0" condim="{condim}" {friction} mass="0" '
                                                f'solref="{_fmt(s.contact_solref)}" rgba="0.9 0.5 0.1 1"/>')
    return out


def _floor_xml(mech: Mechanism, s: MjcfSettings) -> str:
    """The floor: a plane through the lowest sole at home, its normal opposite to gravity."""
    from ..model.legged import ground_of

    ground = ground_of(mech.model)
    n = ground.normal
    data = mech.model.createData()
    pin.framesForwardKinematics(mech.model, data, mech.home)
    heights = [float(n @ c.centre(mech.model, data)) for c in mech.contacts]
    return (f'<geom name="floor" type="plane" size="5 5 0.1" pos="{_fmt(min(heights) * n)}" quat="{_quat(ground.axes)}" '
            # (MuJoCo takes the larger of two geoms' friction: the floor's is the least foot's)
            f'contype="0" conaffinity="1" condim="3" friction="{min(c.mu for c in mech.contacts):.17g} 0.005 0.0001" '
            f'solref="{_fmt(s.contact_solref)}" rgba="0.8 0.8 0.8 1"/>')


def carriage_coordinates(mech: Mechanism, c: FrameMap, q: np.ndarray, qdot: np.ndarray):
    """Positions and velocities of a carriage's free joints, consistent with (q, qdot)."""
    model, data = mech.model, mech.model.createData()
    pin.forwardKinematics(model, data, q, qdot)
    pin.updateFramePlacements(model, data)
    fid = model.getFrameId(c.frame_a)
    oMa = data.oMf[fid]
    v = pin.getFrameVelocity(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    free_t, free_r = _free_components(c, is_planar(mech))
    R_t = c.target.rotation
    pos = list((c.axes.T @ (oMa.translation - c.target.translation))[free_t])
    vel = list((c.axes.T @ v.linear)[free_t])
    rot = pin.log3(R_t.T @ oMa.rotation)
    pos += list(rot[free_r])
    vel += list((R_t.T @ v.angular)[free_r])
    return np.array(pos), np.array(vel)


def to_mjcf(mech: Mechanism, settings: MjcfSettings | None = None) -> str:
    """The MJCF text of ``mechanism``."""
    s = settings or MjcfSettings()
    model = mech.model
    sites = _sites_of(mech)
    friction: dict[int, tuple[float, float]] = {}  # the robot's motor friction, by joint
    if mech.friction is not None:
        for i, name in enumerate(mech.active_names):
            friction[model.getJointId(name)] = (float(mech.friction.viscous[i]), float(mech.friction.coulomb[i]))
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        children.setdefault(int(model.parents[j]), []).append(j)
    feet = _feet(mech, s)

    def body(j: int, indent: str) -> list[str]:
        P = model.jointPlacements[j]
        out = [f'{indent}<body name={quoteattr("body_" + model.names[j])} pos="{_fmt(P.translation)}" '
               f'quat="{_quat(P.rotation)}">',
               f"{indent}  {_joint_xml(model, j, s, friction.get(j, (0.0, 0.0)))}"]
        # A massless body whose one child joint sits at its origin, unrotated (a ball or universal
        # joint written as one-axis joints, :mod:`projctl.model.joints`): MuJoCo composes several
        # joints of one body in order, about axes of the body's frame, which is the same chain
        # without a body of invented mass between.
        while (float(model.inertias[j].mass) == 0.0 and len(children.get(j, [])) == 1 and j not in sites
               and model.jointPlacements[children[j][0]].isIdentity(1e-15)):
            j = children[j][0]
            out.append(f"{indent}  {_joint_xml(model, j, s, friction.get(j, (0.0, 0.0)))}")
        out.append(f"{indent}  {_inertial_xml(model.inertias[j])}")
        link = [k for k in children.get(j, [])]
        # a thin capsule towards each child joint (or tip site), for rendering only
        ends = [model.jointPlacements[k].translation for k in link]
        ends += [model.frames[model.getFrameId(n)].placement.translation for n in sites.get(j, [])]
        for e in ends:
            if np.linalg.norm(e) > 1e-9:
                out.append(f'{indent}  <geom type="capsule" fromto="0 0 0 {_fmt(e)}" size="0.006" contype="0" '
                           'conaffinity="0" mass="0" rgba="0.2 0.4 0.8 1"/>')
        out += [f"{indent}  {_site_xml(mech, n)}" for n in sites.get(j, [])]
        out += [f"{indent}  {g}" for g in feet.get(j, [])]
        for k in link:
            out += body(k, indent + "  ")
        out.append(f"{indent}</body>")
        return out

    g = model.gravity.linear
    lines = [f'<mujoco model={quoteattr(mech.name)}>',
             '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
             f'  <option timestep="{s.timestep:.17g}" integrator="{s.integrator}" gravity="{_fmt(g)}"'
             + (f' noslip_iterations="{s.noslip_iterations}"' if mech.contacts else "") + ">",
             f'    <flag contact="{"enable" if mech.contacts else "disable"}"'
             f'{" diagexact=" + quoteattr("enable") if s.diagexact else ""}/>',
             "  </option>",
             '  <visual><headlight ambient="0.5 0.5 0.5" diffuse="0.6 0.6 0.6"/></visual>',
             "  <worldbody>",
             '    <light pos="0 0 2" dir="0 0 -1"/>']
    for site in sites.get(0, []):
        lines.append(f"    {_site_xml(mech, site)}")
    if mech.contacts:
        lines.append(f"    {_floor_xml(mech, s)}")
    for j in children.get(0, []):
        lines += body(j, "    ")
    equalities = []
    sol = f'solref="{_fmt(s.solref)}" solimp="{_fmt(s.solimp)}"'
    for k, c in enumerate(mech.closures):
        kind = closure_kind(mech, c)
        if kind == "contact":
            continue
        if kind == "connect":
            equalities.append(f'    <connect name="closure{k}" site1={quoteattr(c.frame_a)} site2={quoteattr(str(c.frame_b))} {sol}/>')
        elif kind == "weld":
            equalities.append(f'    <weld name="closure{k}" site1={quoteattr(c.frame_a)} site2={quoteattr(str(c.frame_b))} {sol}/>')
        else:
            free_t, free_r = _free_components(c, is_planar(mech))
            tgt = c.target
            lines.append(f'    <body name="carriage{k}" pos="{_fmt(tgt.translation)}" quat="{_quat(c.axes)}">')
            for i in free_t:
                lines.append(f'      <joint name="carriage{k}_t{i}" type="slide" axis="{_fmt(np.eye(3)[i])}" limited="false"/>')
            lines.append(f'      <body name="carriage{k}_rot" quat="{_quat(c.axes.T @ tgt.rotation)}">')
            for i in free_r:
                lines.append(f'        <joint name="carriage{k}_r{i}" type="hinge" axis="{_fmt(np.eye(3)[i])}" limited="false"/>')
            lines.append(f'        <inertial pos="0 0 0" mass="{CARRIAGE_MASS}" diaginertia="1e-7 1e-7 1e-7"/>')
            lines.append('        <geom type="box" size="0.02 0.01 0.01" contype="0" conaffinity="0" mass="0" rgba="0.8 0.3 0.2 1"/>')
            lines.append(f'        <site name="carriage{k}_site" size="0.005"/>')
            lines.append("      </body>")
            lines.append("    </body>")
            equalities.append(f'    <weld name="closure{k}" site1="carriage{k}_site" site2={quoteattr(c.frame_a)} {sol}/>')
    lines.append("  </worldbody>")
    if equalities:
        lines += ["  <equality>", *equalities, "  </equality>"]
    lines.append("  <actuator>")
    for name in mech.active_names:
        lines.append(f'    <motor name={quoteattr("motor_" + name)} joint={quoteattr(name)} gear="1" ctrllimited="false"/>')
    lines.append("  </actuator>")
    lines.append("  <sensor>")
    for name in mech.active_names:
        lines.append(f'    <jointpos name={quoteattr("pos_" + name)} joint={quoteattr(name)}/>')
    for name in mech.active_names:
        lines.append(f'    <jointvel name={quoteattr("vel_" + name)} joint={quoteattr(name)}/>')
    lines.append("  </sensor>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"
