r"""A Delta robot as it is built: three motors, each forearm a parallelogram of two rods with a
ball joint at each end.

Leg i (base angle gamma_i = 0, 120, 240 deg): a motor at the base point B_i, radius
``base_radius`` [m], turning about the tangent t_i of the base circle; an upper arm of length
``upper``; at its end two ball joints, ``half_width`` either side along t_i, each carrying a
rod of length ``lower`` to a ball joint on the platform (radius ``platform_radius``). The two
rods of a leg stay parallel and equal, so the platform only translates.

The tree: leg 1's rod ``a`` carries the platform through its platform ball; the other five
rod tips close on the platform's ball centres (3-D point closures, r = 15). Every ball is
Pinocchio's quaternion ``JointModelSpherical`` (written as three angles z, y, x by
:mod:`projctl.model.joints`, zero at home). N = 3 + 7 x 3 = 24.

Each rod can spin about its own axis between its two balls: six idle motions (they move no
motor and no point of the mechanism, :mod:`projctl.model.idle`), locked at home as a robot
file's are by default, one ball angle each; after that N = 18, m = 15 and d = 3. Gravity
-9.81 m/s^2 along z. Task: the platform centre (x, y, z) [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.frames import Closure, FrameTask
from ..model.idle import lock_idle
from ..model.mechanism import Mechanism


@dataclass(frozen=True)
class Params:
    base_radius: float = 0.20
    platform_radius: float = 0.05
    upper: float = 0.20
    lower: float = 0.45
    half_width: float = 0.03  # [m], half the spacing of a parallelogram's two rods
    upper_mass: float = 0.30
    rod_mass: float = 0.05  # [kg], each of the six rods
    platform_mass: float = 0.40
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    home_motor: float = 0.5  # [rad], every motor at home


def _rod(mass: float, length: float) -> pin.Inertia:
    """A thin rod along its local z from the origin."""
    i = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([0.0, 0.0, length / 2]), np.diag([i, i, 1e-3 * i]))


def _z_to(u: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis to the unit vector u."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, u)
    s, c = float(np.linalg.norm(axis)), float(z @ u)
    return np.eye(3) if s < 1e-12 else pin.AngleAxis(math.atan2(s, c), axis / s).matrix()


def build(params: Params | None = None) -> Mechanism:
    p = params or Params()
    th = p.home_motor
    rho = p.base_radius - p.platform_radius + p.upper * math.cos(th)
    if rho >= p.lower:
        raise ValueError("delta-parallelogram: the rods are too short to reach the platform at home_motor")
    height = p.upper * math.sin(th) + math.sqrt(p.lower**2 - rho**2)
    centre = np.array([0.0, 0.0, -height])  # the platform centre at home [m]
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(p.gravity, dtype=float), np.zeros(3))
    platform_ball = np.zeros(3)
    closures = []
    for i in range(3):
        leg = i + 1
        g = 2.0 * math.pi * i / 3.0
        e_r, t = np.array([math.cos(g), math.sin(g), 0.0]), np.array([-math.sin(g), math.cos(g), 0.0])
        R_motor = pin.utils.rotate("z", g)
        jm = model.addJoint(0, pin.JointModelRY(), pin.SE3(R_motor, p.base_radius * e_r), f"motor{leg}")
        model.appendBodyToJoint(jm, pin.Inertia(p.upper_mass, np.array([p.upper / 2, 0.0, 0.0]),
                                                np.diag([1e-6, 1.0, 1.0]) * p.upper_mass * p.upper**2 / 12.0),
                                pin.SE3.Identity())
        R_arm = R_motor @ pin.utils.rotate("y", th)  # the upper arm's frame in the world at home
        elbow = p.base_radius * e_r + R_arm @ np.array([p.upper, 0.0, 0.0])
        u = (centre + p.platform_radius * e_r - elbow) / p.lower  # both rods' direction at home
        R_rod_local = _z_to(R_arm.T @ u)
        for side, sign in (("a", 1.0), ("b", -1.0)):
            rod = f"rod{leg}{side}"
            jb = model.addJoint(jm, pin.JointModelSpherical(),
                                pin.SE3(R_rod_local, np.array([p.upper, sign * p.half_width, 0.0])), f"{rod}_elbow")
            model.appendBodyToJoint(jb, _rod(p.rod_mass, p.lower), pin.SE3.Identity())
            tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, p.lower]))
            point = centre + p.platform_radius * e_r + sign * p.half_width * t  # its platform ball [m]
            if leg == 1 and side == "a":
                # The platform hangs from this rod's tip, its ball zero with the platform level.
                R_rod = R_arm @ R_rod_local
                js = model.addJoint(jb, pin.JointModelSpherical(), pin.SE3(R_rod.T, tip.translation), "platform_ball")
                platform_ball = point
                model.appendBodyToJoint(js, pin.Inertia(p.platform_mass, centre - point, 1e-4 * np.eye(3)),
                                        pin.SE3.Identity())
                model.addFrame(pin.Frame("platform", js, pin.SE3(np.eye(3), centre - point), pin.FrameType.OP_FRAME))
            else:
                model.addFrame(pin.Frame(f"{rod}_tip", jb, tip, pin.FrameType.OP_FRAME))
                closures.append((rod, point))
    js = model.getJointId("platform_ball")
    for rod, point in closures:
        model.addFrame(pin.Frame(f"{rod}_seat", js, pin.SE3(np.eye(3), point - platform_ball), pin.FrameType.OP_FRAME))
    mech = Mechanism(
        model,
        active=["motor1", "motor2", "motor3"],
        closures=[Closure(f"{rod}_tip", f"{rod}_seat", name=f"{rod} at the platform") for rod, _ in closures],
        tasks={"platform": FrameTask("platform", translation=(0, 1, 2), name="platform centre")},
        home=np.r_[th, np.zeros(9), th, np.zeros(6), th, np.zeros(6)],  # the balls at their zero
        name="delta-parallelogram",
        description="Delta robot with ball-jointed parallelogram forearms (3 motors, 6 rods, idle spins locked)",
    )
    mech.home = mech.project(mech.home).q
    mech = lock_idle(mech)
    mech.params = p
    return mech
