r"""A redundantly actuated planar 4RRR manipulator: a platform on four RRR legs (4 motors, d = 3).

The geometry is a plausible one of the class A. Mueller used for backlash-avoiding preload
control (a horizontal 4RRR, IEEE Trans. Robotics 21(4), 2005); his exact dimensions are
not reproduced. Four motors at the corners of a 0.6 m square base; each leg a proximal link
(motor) and a distal link (passive elbow), ending in a passive revolute joint on a square
platform whose four attachment points lie 0.06 m from its centre. The machine lies in a
horizontal plane (gravity along -z does no work), so its motor torques are inertial only
and cross zero wherever the platform's acceleration reverses: the case preload is for.

The tree: leg 1 carries the platform (joints ``m1``, ``p1``, ``w1``); legs 2-4 (``m<j>``,
``p<j>``) close on the platform's attachment points ``a<j>`` (three point closures, r = 6,
N = 9, m = 5 passive joints, A_p 6 x 5 with a left inverse). Task ``platform``: the centre's
(x, y) [m] and the platform's angle [rad] (0 at home).

Default motion: a smooth closed path through four poses, 3 cm and 0.15 rad from home,
0.5 s per segment (``trajectory_spec``), on which the minimum-norm torques cross zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..model.frames import Closure, FrameTask
from ..model.mechanism import Mechanism
from .planar import Link, PlanarBuilder, two_link_ik


@dataclass(frozen=True)
class Params:
    half_base: float = 0.30  # [m]: the motors at (+-half_base, +-half_base)
    platform_radius: float = 0.06  # [m]: centre to each attachment point
    proximal: Link = Link(0.25, 2.00, None, None)
    distal: Link = Link(0.25, 1.00, None, None)
    platform_mass: float = 4.0  # [kg]
    platform_inertia: float = 0.01  # [kg m^2], about the centre
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    elbows: tuple[int, int, int, int] = (1, 1, 1, 1)
    torque_limit: float = 5.0  # [N m], each motor
    path_radius: float = 0.03  # [m]
    path_angle: float = 0.15  # [rad]
    segment: float = 0.5  # [s]


def build(params: Params | None = None) -> Mechanism:
    p = params or Params()
    h, rp = p.half_base, p.platform_radius
    # Motors at the corners, counter-clockwise from (-h, -h); attachment j at 225 + 90 (j - 1) deg.
    bases = [(-h, -h), (h, -h), (h, h), (-h, h)]
    angles = [np.pi * (1.25 + 0.5 * j) for j in range(4)]
    attach = [(rp * np.cos(a), rp * np.sin(a)) for a in angles]
    b = PlanarBuilder(p.gravity)
    # The platform is leg 1's third link, from attachment 1 to the centre: at home its x axis
    # points at 45 deg. Its inertia sits at the centre.
    platform = Link(rp, p.platform_mass, p.platform_inertia, rp)
    b.chain([p.proximal, p.distal, platform], ["m1", "p1", "w1"], base=bases[0])
    for j in range(1, 4):
        b.chain([p.proximal, p.distal], [f"m{j + 1}", f"p{j + 1}"], base=bases[j])
    heading = angles[0] + np.pi  # the platform link's angle at home (from attachment 1 to the centre)
    for j in range(1, 4):
        rel = angles[j] - heading  # attachment j seen from the centre, in the platform frame
        b.point(f"a{j + 1}", "w1", rp + rp * np.cos(rel), rp * np.sin(rel))
    jid = b.model.getJointId("w1")
    # The task frame: the centre, turned so that it is aligned with the world at home.
    b.model.addFrame(pin.Frame("platform", jid, pin.SE3(pin.utils.rotate("z", -heading), np.array([rp, 0.0, 0.0])),
                               pin.FrameType.OP_FRAME))
    guess = []
    for j in range(4):
        guess += list(two_link_ik(bases[j], attach[j], p.proximal.length, p.distal.length, p.elbows[j]))
        if j == 0:
            guess.append(heading - guess[0] - guess[1])
    mech = b.build(
        active=["m1", "m2", "m3", "m4"],
        closures=[Closure(f"p{j}_tip", f"a{j}", translation=(0, 1), name=f"leg {j} closes") for j in (2, 3, 4)],
        tasks={"platform": FrameTask("platform", translation=(0, 1), rotation=(2,), name="platform pose")},
        home=np.array(guess),
        name="four-rrr",
        description="planar 4RRR platform, redundantly actuated (4 motors, d = 3, redundancy 1)",
        torque_limit=p.torque_limit,
    )
    mech.home = mech.project(np.array(guess)).q
    mech.params = p
    r, a = p.path_radius, p.path_angle
    waypoints = [[0.0, 0.0, 0.0], [r, 0.0, a], [0.0, r, -a], [-r, 0.0, a], [0.0, -r, -a], [0.0, 0.0, 0.0]]
    mech.trajectory_spec = ({"waypoints": waypoints, "durations": [p.segment] * 5}, Path("."))
    return mech
