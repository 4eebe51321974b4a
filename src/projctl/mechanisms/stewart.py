r"""A 6-6 Gough-Stewart platform: six prismatic motors, passive universal and spherical joints.

Leg i: a universal joint at the base point B_i (Pinocchio's ``JointModelUniversal``, about
x, then y), a prismatic motor along the leg (its coordinate is the leg length [m]); leg 1
carries the platform through a spherical joint at the platform point P_1 (Pinocchio's
quaternion ``JointModelSpherical``, which :mod:`projctl.model.joints` writes as the angles
z, y, x, zero at home); the tips of legs 2-6 close on the platform points P_2..P_6 (3-D
point closures, the other spherical joints). N = 21, n = 6, m = 15, r = 15, d = 6.
Gravity -9.81 m/s^2 along z.
Task: the platform pose (position [m] and rotation vector log3(R) [rad]).

Base points at radius ``base_radius`` and angles ``base_angles``; platform points at
``platform_radius`` and ``platform_angles`` (degrees), the platform ``height`` [m]
above the base at home, level.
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
    base_radius: float = 0.5
    platform_radius: float = 0.3
    base_angles: tuple[float, ...] = (-15.0, 15.0, 105.0, 135.0, 225.0, 255.0)
    platform_angles: tuple[float, ...] = (-45.0, 45.0, 75.0, 165.0, 195.0, 285.0)
    height: float = 0.6
    lower_mass: float = 1.0  # [kg], cylinder of the leg on the universal joint
    upper_mass: float = 0.5  # [kg], rod of the leg on the prismatic joint
    platform_mass: float = 5.0
    platform_inertia: tuple[float, float, float] = (0.1, 0.1, 0.2)
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)


def _points(radius: float, angles, z: float) -> np.ndarray:
    return np.array([[radius * math.cos(math.radians(a)), radius * math.sin(math.radians(a)), z] for a in angles])


def _rod(mass: float, com_z: float, length: float = 0.4) -> pin.Inertia:
    i = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([0.0, 0.0, com_z]), np.diag([i, i, 1e-3 * mass]))


def build(params: Params | None = None) -> Mechanism:
    p = params or Params()
    B = _points(p.base_radius, p.base_angles, 0.0)
    P = _points(p.platform_radius, p.platform_angles, p.height)  # world, at home
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(p.gravity, dtype=float), np.zeros(3))
    guess = []
    for i in range(6):
        leg = i + 1
        u = P[i] - B[i]
        length = float(np.linalg.norm(u))
        u = u / length
        beta = math.asin(u[0])
        alpha = math.atan2(-u[1], u[2])
        ju = model.addJoint(0, pin.JointModelUniversal(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])),
                            pin.SE3(np.eye(3), B[i]), f"u{leg}")
        model.appendBodyToJoint(ju, _rod(p.lower_mass, 0.2), pin.SE3.Identity())
        jp = model.addJoint(ju, pin.JointModelPZ(), pin.SE3.Identity(), f"leg{leg}")
        model.appendBodyToJoint(jp, _rod(p.upper_mass, -0.2), pin.SE3.Identity())
        guess += [alpha, beta, length]
        if leg == 1:
            # Spherical joint at P_1, its zero chosen so that the platform is level at home.
            R_leg = pin.utils.rotate("x", alpha) @ pin.utils.rotate("y", beta)
            s3 = model.addJoint(jp, pin.JointModelSpherical(), pin.SE3(R_leg.T, np.zeros(3)), "s1")
            p1_local = P[0] - np.array([0.0, 0.0, p.height])  # P_1 from the platform centre
            centre = pin.SE3(np.eye(3), -p1_local)
            model.appendBodyToJoint(s3, pin.Inertia(p.platform_mass, -p1_local, np.diag(p.platform_inertia)),
                                    pin.SE3.Identity())
            model.addFrame(pin.Frame("platform", s3, centre, pin.FrameType.OP_FRAME))
            for k in range(1, 6):
                pk = P[k] - np.array([0.0, 0.0, p.height]) - p1_local
                model.addFrame(pin.Frame(f"attach{k + 1}", s3, pin.SE3(np.eye(3), pk), pin.FrameType.OP_FRAME))
            guess += [0.0, 0.0, 0.0]
        else:
            model.addFrame(pin.Frame(f"tip{leg}", jp, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    home_guess = np.array(guess)  # in projctl's coordinates: the ball's angles z, y, x
    mech = Mechanism(
        model,
        active=[f"leg{i}" for i in range(1, 7)],
        closures=[Closure(f"tip{k}", f"attach{k}", name=f"leg {k} at the platform") for k in range(2, 7)],
        tasks={"platform": FrameTask("platform", translation=(0, 1, 2), rotation=(0, 1, 2), name="platform pose")},
        home=home_guess,
        name="stewart",
        description="6-6 Gough-Stewart platform (6 prismatic motors, universal and spherical joints)",
    )
    mech.home = mech.project(home_guess).q
    mech.params = p
    return mech
