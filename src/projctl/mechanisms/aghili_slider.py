r"""The paper's experiment (section VI), as reconstructed in ``docs/reproduction.md``.

Four revolute joints about z in a vertical plane (gravity -9.81 m/s^2 along y),
relative angles, link i along its local x axis; Table I of the paper (inertia
about the COM). Motors on q1, q2, q3; q4 (the hinge between links 3 and 4) is
passive. The slider cuts the chain at B, the distal tip of link 4:

    phi(q) = ( y_B(q) - y_s ,  wrap(q1 + q2 + q3 + q4 - theta_s) ) = 0,

theta_s = atan2(-4, 3) [rad], y_s = -0.011060990489115144 [m]; r = 2, d = 2, one
degree of actuation redundancy. Task: x = (x_A, y_A) of point A on link 2, at
a = sqrt(0.15^2 + 0.12^2) [m] from joint 2 along the link. Home: q(0) of the
reconstruction, the start of the desired path, refined onto phi = 0; its initial
velocity q_dot(0) is the mechanism's ``home_velocity``, so ``mech.initial_state()`` is the
experiment's initial state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..model.frames import Closure, FrameTask
from ..model.mechanism import Mechanism
from .planar import Link, PlanarBuilder

TABLE_I = (
    Link(0.30, 0.773, 0.058, 0.25),
    Link(0.20, 0.407, 0.015, 0.18),
    Link(0.12, 0.327, 2.4e-3, 0.05),
    Link(0.05, 0.15, 3e-4, 0.04),
)
THETA_S = math.atan2(-4.0, 3.0)
Y_S = -0.011060990489115144
A_DISTANCE = math.sqrt(0.15**2 + 0.12**2)
Q0 = (1.198884019, 2.922305964, 1.380786118, -0.146086011)
QDOT0 = (-5.672889213, -0.103562032, 5.477714656, 0.298736589)


@dataclass(frozen=True)
class Params:
    """Parameters of the slider mechanism (defaults: the reconstruction of docs/reproduction.md)."""

    links: tuple[Link, ...] = TABLE_I
    theta_s: float = THETA_S
    y_s: float = Y_S
    a: float = A_DISTANCE
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)
    home: tuple[float, ...] = Q0
    home_velocity: tuple[float, ...] = QDOT0
    joint_names: tuple[str, ...] = field(default=("q1", "q2", "q3", "q4"))


def build(params: Params | None = None) -> Mechanism:
    """The "aghili-slider" mechanism, q = (q1, q2, q3, q4), task "A" = (x_A, y_A)."""
    p = params or Params()
    b = PlanarBuilder(p.gravity)
    names = b.chain(p.links, p.joint_names)
    b.point("A", names[1], p.a)
    target = pin.SE3(pin.utils.rotate("z", p.theta_s), np.array([0.0, p.y_s, 0.0]))
    slider = Closure(f"{names[3]}_tip", None, translation=(1,), rotation=(2,), target=target, name="slider at B")
    mech = b.build(
        active=list(names[:3]),
        closures=[slider],
        tasks={"A": FrameTask("A", translation=(0, 1), name="point A")},
        home=np.array(p.home),
        home_velocity=np.array(p.home_velocity),
        name="aghili-slider",
        description="Aghili's four-link mechanism with a slider at B (3 motors, d = 2)",
    )
    mech.home = mech.project(mech.home).q  # the 9 digits of the reconstruction leave |phi| ~ 1e-9
    mech.params = p
    return mech
