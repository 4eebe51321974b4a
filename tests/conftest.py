"""Shared fixtures of the test suite. Every random draw is seeded."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import settings

import projctl
from projctl.model import Closure, FrameTask, Mechanism

# Hypothesis draws from a fixed seed: the suite is the same on every machine, every run.
settings.register_profile("projctl", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("projctl")

MODELS = Path(__file__).resolve().parents[1].parent / "shared" / "models"


@pytest.fixture(scope="session")
def models_dir() -> Path:
    """The third-party robot models (../shared/models); the test is skipped where they are absent."""
    if not MODELS.is_dir():
        pytest.skip(f"the shared models folder {MODELS} is absent")
    return MODELS


def _weld_mechanism() -> Mechanism:
    """A spatial chain closed by a 6-D weld to a moving frame: exercises log3, Jlog3 and Hlog3.
    Its inertias are drawn from a seeded generator."""
    rng = np.random.default_rng(7)
    model = pin.Model()
    parent = 0
    axes = [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ, pin.JointModelRY, pin.JointModelRX,
            pin.JointModelRZ, pin.JointModelRY]
    for i, J in enumerate(axes):
        parent = model.addJoint(parent, J(), pin.SE3(np.eye(3), np.array([0.1, 0.02 * i, 0.05])), f"j{i}")
        B = rng.standard_normal((3, 3))
        inertia = pin.Inertia(float(rng.uniform(0.5, 2.0)), rng.uniform(-0.05, 0.05, 3), B @ B.T * 0.01 + 0.01 * np.eye(3))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.addFrame(pin.Frame("end", parent, pin.SE3(pin.utils.rotate("x", 0.3), np.array([0.1, 0, 0])),
                             pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("mid", 2, pin.SE3(pin.utils.rotate("y", -0.2), np.array([0.0, 0.1, 0])),
                             pin.FrameType.OP_FRAME))
    return Mechanism(model, ["j0", "j3", "j6"], [Closure("end", "mid", rotation=(0, 1, 2), translation=(0, 2))],
                     tasks={"end": FrameTask("end", translation=(0,), rotation=(2,))}, home=np.full(7, 0.3),
                     name="weld")


def _off_manifold_state(mech: Mechanism, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A state near home, off the manifold on purpose: every term of an evaluation is nonzero."""
    rng = np.random.default_rng(seed)
    return mech.home + 0.2 * rng.standard_normal(mech.N), rng.standard_normal(mech.N)


def _on_manifold_state(mech: Mechanism, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A consistent state: a random tangent step from home, projected, with a tangent velocity."""
    rng = np.random.default_rng(seed)
    proj = mech.projection(mech.home)
    q = mech.project(mech.home + 0.1 * proj.Z @ rng.standard_normal(proj.d)).q
    return tuple(mech.project(q, rng.standard_normal(mech.N)))  # type: ignore[return-value]


def _paper_setup():
    """The paper's mechanism, its path and its initial state."""
    mech = projctl.mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    path = projctl.Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
    return mech, path, q0, qd0


# The helpers as fixtures (each returns the function, which builds fresh objects per call).
@pytest.fixture(scope="session")
def weld_mechanism() -> Callable[[], Mechanism]:
    return _weld_mechanism


@pytest.fixture(scope="session")
def make_mechanism() -> Callable[[str], Mechanism]:
    """A built-in by name, or "weld" for the weld mechanism."""
    return lambda name: _weld_mechanism() if name == "weld" else projctl.mechanisms.load(name)


@pytest.fixture(scope="session")
def off_manifold_state() -> Callable[[Mechanism, int], tuple[np.ndarray, np.ndarray]]:
    return _off_manifold_state


@pytest.fixture(scope="session")
def on_manifold_state() -> Callable[[Mechanism, int], tuple[np.ndarray, np.ndarray]]:
    return _on_manifold_state


@pytest.fixture(scope="session")
def paper_setup():
    return _paper_setup


def _write_slider_robot(folder: Path, visuals: bool = False) -> Path:
    """The paper's mechanism written as URDF + YAML (projctl's extensions: closures, tasks, home)
    into ``folder``; with ``visuals``, its links carry box and cylinder visual geometry."""
    from projctl.mechanisms import aghili_slider

    links = aghili_slider.TABLE_I
    joints, bodies = [], []
    for i, link in enumerate(links, start=1):
        origin = 0.0 if i == 1 else links[i - 2].length
        parent = "base" if i == 1 else f"link{i - 1}"
        shape = (f'<box size="{link.length} 0.02 0.02"/>' if i % 2 else
                 f'<cylinder radius="0.01" length="{link.length}"/>')
        visual = (f'<visual><origin xyz="{link.length / 2} 0 0" rpy="0 1.5708 0"/><geometry>{shape}</geometry>'
                  '</visual>') if visuals else ""
        bodies.append(f'<link name="link{i}">{visual}<inertial><origin xyz="{link.com_x} 0 0"/>'
                      f'<mass value="{link.mass}"/>'
                      f'<inertia ixx="{link.izz}" iyy="{link.izz}" izz="{link.izz}" ixy="0" ixz="0" iyz="0"/>'
                      '</inertial></link>')
        joints.append(f'<joint name="q{i}" type="revolute"><parent link="{parent}"/><child link="link{i}"/>'
                      f'<origin xyz="{origin} 0 0"/><axis xyz="0 0 1"/>'
                      '<limit lower="-10" upper="10" effort="10" velocity="10"/></joint>')
    a = np.hypot(0.15, 0.12)
    urdf = ('<robot name="slider"><link name="base"/>' + "".join(bodies) + "".join(joints)
            + '<link name="A"/><joint name="fA" type="fixed"><parent link="link2"/><child link="A"/>'
            f'<origin xyz="{a} 0 0"/></joint>'
            + '<link name="B"/><joint name="fB" type="fixed"><parent link="link4"/><child link="B"/>'
            '<origin xyz="0.05 0 0"/></joint></robot>')
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "robot.urdf").write_text(urdf)
    (folder / "robot.yaml").write_text(
        "closed_loop: []\ntype: []\nname_mot: [q1, q2, q3]\ngravity: [0, -9.81, 0]\n"
        "closures:\n  - frame: B\n    translation: [1]\n    rotation: [2]\n"
        f"    target: {{xyz: [0, {aghili_slider.Y_S}, 0], rpy: [0, 0, {aghili_slider.THETA_S}]}}\n"
        "tasks:\n  A: {frame: A, translation: [0, 1]}\n"
        f"home: {list(aghili_slider.Q0)}\n")
    return folder


@pytest.fixture(scope="session")
def slider_robot_files() -> Callable[..., Path]:
    """Write the paper's mechanism as robot files: ``slider_robot_files(folder, visuals=False)``."""
    return _write_slider_robot
