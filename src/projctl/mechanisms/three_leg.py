r"""A redundantly actuated planar manipulator: three RR legs joined at one point (3 motors, d = 2).

Motors at the corners of a triangle; each leg a proximal link (motor) and a distal
link (passive elbow); the distal tips of legs 2 and 3 coincide with that of leg 1
(two point closures, r = 4 > m = 3, so A_p has a left inverse). An end-effector
mass sits at the common point. Vertical plane, gravity -y. Task: the common point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.frames import Closure, FrameTask
from ..model.mechanism import Mechanism
from .planar import Link, PlanarBuilder, two_link_ik


@dataclass(frozen=True)
class Params:
    bases: tuple[tuple[float, float], ...] = ((-0.25, 0.0), (0.25, 0.0), (0.0, 0.45))
    proximal: Link = Link(0.20, 0.30, None, None)
    distal: Link = Link(0.20, 0.25, None, None)
    effector_mass: float = 0.20
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)
    home_effector: tuple[float, float] = (0.0, 0.20)
    elbows: tuple[int, int, int] = (1, -1, 1)


def build(params: Params | None = None) -> Mechanism:
    p = params or Params()
    b = PlanarBuilder(p.gravity)
    for i, base in enumerate(p.bases, start=1):
        b.chain([p.proximal, p.distal], [f"m{i}", f"p{i}"], base=base)
    b.mass("p1", p.effector_mass, p.distal.length)
    guess = np.array([v for base, e in zip(p.bases, p.elbows)
                      for v in two_link_ik(base, p.home_effector, p.proximal.length, p.distal.length, e)])
    mech = b.build(
        active=["m1", "m2", "m3"],
        closures=[
            Closure("p2_tip", "p1_tip", translation=(0, 1), name="leg 2 closes"),
            Closure("p3_tip", "p1_tip", translation=(0, 1), name="leg 3 closes"),
        ],
        tasks={"effector": FrameTask("p1_tip", translation=(0, 1), name="end effector")},
        home=guess,
        name="three-leg",
        description="three RR legs joined at one point (3 motors, d = 2, redundancy 1)",
    )
    mech.home = mech.project(guess).q
    mech.params = p
    return mech

