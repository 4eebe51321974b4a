"""A builder for the common case: planar serial chains of revolute joints, closed into loops.

Each link i lies along its own local x axis and turns about z; its joint angle is
relative to the previous link (the convention of the paper's mechanism, docs/reproduction.md). Every chain adds,
for link i, a frame ``<joint>_tip`` at its distal end; :meth:`PlanarBuilder.point`
adds any other point of a link.

Example (a five-bar)::

    b = PlanarBuilder()
    left = b.chain([Link(0.2, 0.3), Link(0.25, 0.3)], ["m1", "p1"], base=(-0.1, 0.0))
    right = b.chain([Link(0.2, 0.3), Link(0.25, 0.3)], ["m2", "p2"], base=(0.1, 0.0))
    mech = b.build(active=["m1", "m2"],
                   closures=[Closure("p1_tip", "p2_tip", translation=(0, 1))],
                   tasks={"tip": FrameTask("p1_tip", translation=(0, 1))})
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ..model.frames import FrameMap, Task
from ..model.mechanism import Mechanism


@dataclass(frozen=True)
class Link:
    """A planar link: length [m], mass [kg], inertia about its COM about z [kg m^2],
    COM distance from its proximal joint along the link [m] (default: the middle)."""

    length: float
    mass: float
    inertia: float | None = None
    com: float | None = None

    def __post_init__(self) -> None:
        if self.length <= 0 or self.mass <= 0:
            raise ModelError(f"Link length and mass must be positive, got {self.length}, {self.mass}")
        if self.inertia is not None and self.inertia <= 0:
            raise ModelError(f"Link inertia must be positive, got {self.inertia}")

    @property
    def izz(self) -> float:
        """Inertia about the COM [kg m^2]; default that of a slender rod, m L^2 / 12."""
        return self.inertia if self.inertia is not None else self.mass * self.length**2 / 12.0

    @property
    def com_x(self) -> float:
        return self.com if self.com is not None else 0.5 * self.length


def two_link_ik(base: Sequence[float], target: Sequence[float], l1: float, l2: float, elbow: int = 1) -> tuple[float, float]:
    """Closed-form inverse kinematics of a planar RR leg: (proximal angle, relative elbow angle) [rad]
    that put the leg's tip at ``target``; ``elbow`` = +1 or -1 picks the branch."""
    dx, dy = target[0] - base[0], target[1] - base[1]
    c = (dx * dx + dy * dy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 <= c <= 1.0:
        raise ModelError(f"target {tuple(target)} is out of reach of a leg at {tuple(base)} ({l1} + {l2} m)")
    e = elbow * float(np.arccos(c))
    return float(np.arctan2(dy, dx) - np.arctan2(l2 * np.sin(e), l1 + l2 * np.cos(e))), e


def planar_inertia(link: Link) -> pin.Inertia:
    """Spatial inertia of a planar link: only I_zz acts in plane; the out-of-plane moments are
    set equal to it, so that the 3-D model stays positive definite."""
    izz = link.izz
    return pin.Inertia(link.mass, np.array([link.com_x, 0.0, 0.0]), np.diag([izz, izz, izz]))


class PlanarBuilder:
    """Builds a Pinocchio model of planar revolute chains in the x-y plane.

    Args:
        gravity: the gravity vector [m/s^2]; default -9.81 along y (a vertical plane).
    """

    def __init__(self, gravity: Sequence[float] = (0.0, -9.81, 0.0)) -> None:
        self.model = pin.Model()
        self.model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
        self.links: dict[str, tuple[int, Link]] = {}

    def chain(
        self,
        links: Sequence[Link],
        joint_names: Sequence[str],
        base: Sequence[float] = (0.0, 0.0),
        angle: float = 0.0,
        parent: str | None = None,
    ) -> list[str]:
        """Append a serial chain; returns its joint names.

        Args:
            links: the links, proximal first.
            joint_names: one name per link, for the joint at its proximal end.
            base: position [m] of the first joint, in the world or, with ``parent``, along
                the parent link's frame.
            angle: fixed rotation [rad] of the first joint's zero position.
            parent: name of a joint already built whose link carries this chain.
        """
        if len(links) != len(joint_names):
            raise ModelError("give one joint name per link")
        parent_id = 0 if parent is None else self.model.getJointId(parent)
        if parent is not None and parent not in self.links:
            raise ModelError(f"unknown parent joint {parent!r}")
        placement = pin.SE3(pin.utils.rotate("z", angle), np.array([base[0], base[1], 0.0]))
        for link, name in zip(links, joint_names):
            if name in self.links:
                raise ModelError(f"joint name {name!r} used twice")
            jid = self.model.addJoint(parent_id, pin.JointModelRZ(), placement, name)
            self.model.appendBodyToJoint(jid, planar_inertia(link), pin.SE3.Identity())
            self.model.addFrame(pin.Frame(f"{name}_tip", jid, pin.SE3(np.eye(3), np.array([link.length, 0.0, 0.0])),
                                          pin.FrameType.OP_FRAME))
            self.links[name] = (jid, link)
            parent_id = jid
            placement = pin.SE3(np.eye(3), np.array([link.length, 0.0, 0.0]))
        return list(joint_names)

    def point(self, name: str, joint: str, x: float, y: float = 0.0) -> str:
        """Add a frame ``name`` at (x, y) [m] in the frame of the link of ``joint``."""
        if joint not in self.links:
            raise ModelError(f"unknown joint {joint!r}")
        jid = self.links[joint][0]
        self.model.addFrame(pin.Frame(name, jid, pin.SE3(np.eye(3), np.array([x, y, 0.0])), pin.FrameType.OP_FRAME))
        return name

    def mass(self, joint: str, mass: float, x: float, y: float = 0.0) -> None:
        """Add a point mass [kg] at (x, y) on the link of ``joint`` (e.g. an end effector)."""
        jid = self.links[joint][0]
        self.model.appendBodyToJoint(jid, pin.Inertia(mass, np.array([x, y, 0.0]), np.eye(3) * 1e-9), pin.SE3.Identity())

    def build(
        self,
        active: Sequence[str],
        closures: Sequence[FrameMap],
        tasks: Mapping[str, Task] | None = None,
        home: np.ndarray | None = None,
        **kwargs,
    ) -> Mechanism:
        """The :class:`Mechanism` of the chains built so far."""
        return Mechanism(self.model, active, closures, tasks, home, **kwargs)
