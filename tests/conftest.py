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
