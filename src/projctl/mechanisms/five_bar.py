r"""A planar five-bar linkage: two motors at the base, n = d = 2 (not redundant).

Motors at (-base/2, 0) and (+base/2, 0) [m]; each leg a proximal link (motor) and a
distal link (passive elbow); the two distal tips coincide (point closure, x and y).
Vertical plane, gravity -9.81 m/s^2 along y. Task: the tip (x, y). Home: the
working mode with the tip at about (0, 0.30) m, elbows out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.frames import Closure, FrameTask
from ..model.mechanism import Mechanism
from .planar import Link, PlanarBuilder, two_link_ik


@dataclass(frozen=True)
class Params:
    base: float = 0.20
    proximal: Link = Link(0.20, 0.30, None, None)
    distal: Link = Link(0.25, 0.25, None, None)
    tip_mass: float = 0.10
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)
    home_tip: tuple[float, float] = (0.0, 0.30)


def build(params: Params | None = None) -> Mechanism:
    p = params or Params()
    b = PlanarBuilder(p.gravity)
    b.chain([p.proximal, p.distal], ["m1", "p1"], base=(-p.base / 2, 0.0))
    b.chain([p.proximal, p.distal], ["m2", "p2"], base=(p.base / 2, 0.0))
    b.mass("p1", p.tip_mass, p.distal.length)
    # Elbows out: the left leg bends clockwise (-1), the right one counter-clockwise (+1).
    left = two_link_ik((-p.base / 2, 0.0), p.home_tip, p.proximal.length, p.distal.length, elbow=-1)
    right = two_link_ik((p.base / 2, 0.0), p.home_tip, p.proximal.length, p.distal.length, elbow=1)
    guess = np.array([*left, *right])
    mech = b.build(
        active=["m1", "m2"],
        closures=[Closure("p1_tip", "p2_tip", translation=(0, 1), name="tips coincide")],
        tasks={"tip": FrameTask("p1_tip", translation=(0, 1), name="tip")},
        home=guess,
        name="five-bar",
        description="planar five-bar linkage (2 motors, d = 2)",
    )
    mech.home = mech.project(guess).q
    mech.params = p
    return mech
