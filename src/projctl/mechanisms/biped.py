r"""A planar biped: two five-bar legs with an ankle motor each, on a floating pelvis.

The frontal plane x-y (gravity -9.81 m/s^2 along y; x sideways). The pelvis is a planar
floating base (``base_px``, ``base_py`` [m], ``base_rz`` [rad]); each leg is a five-bar of
two hip motors ``<side>_m1``, ``<side>_m2`` (0.08 m apart on the pelvis) whose distal links
meet at the ankle (a point closure, x and y), and an ankle motor ``<side>_ankle`` on the
first chain carries the foot, a flat sole 0.12 m long centred on the ankle's frame
``<side>_foot``. Feet 0.2 m apart, the ankles 0.42 m below the hips at home.

In double support (both feet ``planar-flat`` contacts): N = 13, r = 10, d = 3 (the pelvis),
n = 6 motors (redundant by 3: the squeeze between the feet and the ankle moments). In single
support: r = 7, d = 6 (the pelvis and the swing foot), n = 6. Task ``pelvis``: its x, y [m]
and rotation [rad]; task ``pelvis+swing`` adds the other foot's (see :func:`swing_task`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.frames import Closure, FrameTask, StackedTask
from ..model.legged import Contact, floating, stand
from ..model.mechanism import Mechanism
from .planar import Link, PlanarBuilder, two_link_ik

SIDES = ("left", "right")


@dataclass(frozen=True)
class Params:
    hip_spacing: float = 0.08  # between a leg's two hip motors [m]
    stance: float = 0.20  # between the feet [m]
    proximal: Link = Link(0.20, 0.8, None, None)
    distal: Link = Link(0.30, 0.5, None, None)
    foot: Link = Link(0.12, 0.3, None, 0.0)
    height: float = 0.42  # ankle below the hips at home [m]
    pelvis_mass: float = 6.0  # [kg]
    pelvis_inertia: float = 0.06  # about its centre [kg m^2]
    mu: float = 0.8
    torque_limit: float = 60.0  # [N m]
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)


def pelvis_task() -> FrameTask:
    """The pelvis's x, y [m] and its rotation about z [rad]."""
    return FrameTask("base_body", None, translation=(0, 1), rotation=(2,), name="pelvis")


def swing_task(side: str) -> StackedTask:
    """The pelvis and the foot of ``side`` (its x, y [m] and rotation [rad]): the task of single support."""
    foot = FrameTask(f"{side}_foot", None, translation=(0, 1), rotation=(2,), name=f"{side} foot")
    return StackedTask((pelvis_task(), foot), name=f"pelvis+{side}")


def contacts(p: Params | None = None) -> tuple[Contact, ...]:
    p = p or Params()
    return tuple(Contact(f"{side}_foot", "planar-flat", mu=p.mu, sole=(p.foot.length, 0.0), min_normal=5.0)
                 for side in SIDES)


def build(params: Params | None = None) -> Mechanism:
    p = params or Params()
    b = PlanarBuilder(p.gravity)
    guess = []
    closures = []
    for sign, side in zip((-1.0, 1.0), SIDES):
        hip = sign * p.stance / 2
        a, c = (hip - p.hip_spacing / 2, 0.0), (hip + p.hip_spacing / 2, 0.0)
        ankle = (hip, -p.height)
        b.chain([p.proximal, p.distal, p.foot], [f"{side}_m1", f"{side}_p1", f"{side}_ankle"], base=a)
        b.chain([p.proximal, p.distal], [f"{side}_m2", f"{side}_p2"], base=c)
        b.point(f"{side}_foot", f"{side}_ankle", 0.0)
        # the outer chain bends out, the inner in; the foot level
        t1, e1 = two_link_ik(a, ankle, p.proximal.length, p.distal.length, elbow=1)
        t2, e2 = two_link_ik(c, ankle, p.proximal.length, p.distal.length, elbow=-1)
        guess += [t1, e1, -(t1 + e1), t2, e2]
        closures.append(Closure(f"{side}_p1_tip", f"{side}_p2_tip", translation=(0, 1), name=f"{side} ankle"))
    active = [f"{side}_{j}" for side in SIDES for j in ("m1", "m2", "ankle")]
    fixed = b.build(active=active, closures=closures, tasks={}, home=np.array(guess), name="biped",
                    torque_limit=p.torque_limit,
                    description="planar biped: five-bar legs with ankles on a floating pelvis (n = 6)")
    fixed.home = fixed.project(fixed.home).q
    pelvis = pin.Inertia(p.pelvis_mass, np.zeros(3), np.eye(3) * p.pelvis_inertia)
    mech = stand(floating(fixed, planar=True, inertia=pelvis), contacts(p), tasks={"pelvis": pelvis_task()})
    mech.params = p
    # the gains `projctl simulate` takes: a stiffer pelvis asks the feet for more than they hold at
    # a phase switch
    mech.controller_gains = {"kp": 100.0, "kd": 20.0}
    return mech
