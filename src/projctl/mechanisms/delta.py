r"""A spatial 3-DOF Delta-type robot: three motors at the base, passive universal elbows.

Each leg: a motor (revolute about the tangent of the base circle, at angle
gamma_i = 0, 120, 240 deg), an upper arm of length ``upper`` [m], a passive
universal joint (pitch then yaw) and a forearm of length ``lower`` [m]. The
parallelogram forearm of a real Delta keeps the platform translating, which makes
the platform kinematically a point once each base joint is moved inward by the
platform radius (the usual Delta reduction): so the forearm tips of legs 2 and 3
coincide with that of leg 1 (two 3-D point closures, r = 6), and the platform is
a point mass at that point. N = 9, n = 3, m = 6, d = 3. Gravity -9.81 m/s^2 along
z. Task: the platform centre (x, y, z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.frames import Closure, FrameTask
from ..model.mechanism import Mechanism


@dataclass(frozen=True)
class Params:
    base_radius: float = 0.20
    platform_radius: float = 0.05
    upper: float = 0.20
    lower: float = 0.45
    upper_mass: float = 0.30
    lower_mass: float = 0.10
    platform_mass: float = 0.40
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    home_motor: float = 0.5


def _rod(mass: float, length: float) -> pin.Inertia:
    i = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([length / 2, 0.0, 0.0]), np.diag([1e-3 * i + 1e-9, i, i]))


def home_pose(p: Params) -> np.ndarray:
    """The symmetric pose with every motor at ``home_motor`` [rad] (closed form)."""
    th = p.home_motor
    rho = (p.base_radius - p.platform_radius) + p.upper * math.cos(th)
    dz = math.sqrt(p.lower**2 - rho**2)
    pitch = math.atan2(dz, -rho) - th
    return np.array([th, pitch, 0.0] * 3)


def build(params: Params | None = None) -> Mechanism:
    p = params or Params()
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(p.gravity, dtype=float), np.zeros(3))
    R0 = p.base_radius - p.platform_radius
    for i in range(3):
        g = 2.0 * math.pi * i / 3.0
        leg = i + 1
        base = pin.SE3(pin.utils.rotate("z", g), np.array([R0 * math.cos(g), R0 * math.sin(g), 0.0]))
        jm = model.addJoint(0, pin.JointModelRY(), base, f"motor{leg}")
        model.appendBodyToJoint(jm, _rod(p.upper_mass, p.upper), pin.SE3.Identity())
        elbow = pin.SE3(np.eye(3), np.array([p.upper, 0.0, 0.0]))
        jp = model.addJoint(jm, pin.JointModelRY(), elbow, f"elbow{leg}_pitch")
        jy = model.addJoint(jp, pin.JointModelRZ(), pin.SE3.Identity(), f"elbow{leg}_yaw")
        model.appendBodyToJoint(jy, _rod(p.lower_mass, p.lower), pin.SE3.Identity())
        tip = pin.SE3(np.eye(3), np.array([p.lower, 0.0, 0.0]))
        model.addFrame(pin.Frame(f"tip{leg}", jy, tip, pin.FrameType.OP_FRAME))
        if leg == 1:
            model.appendBodyToJoint(jy, pin.Inertia(p.platform_mass, np.array([p.lower, 0.0, 0.0]), 1e-9 * np.eye(3)),
                                    pin.SE3.Identity())
    guess = home_pose(p)
    mech = Mechanism(
        model,
        active=["motor1", "motor2", "motor3"],
        closures=[Closure("tip2", "tip1", name="leg 2 at platform"), Closure("tip3", "tip1", name="leg 3 at platform")],
        tasks={"platform": FrameTask("tip1", translation=(0, 1, 2), name="platform centre")},
        home=guess,
        name="delta",
        description="spatial 3-DOF Delta-type robot (3 motors, universal elbows, 3-D point closures)",
    )
    mech.home = mech.project(guess).q
    mech.params = p
    return mech
