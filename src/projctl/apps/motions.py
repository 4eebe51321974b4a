"""The motion an application runs on a mechanism when the user names none.

The robot file's ``trajectory:`` when it has one; for the paper's mechanism, the paper's
path and set point from its initial state; for any other mechanism, a smooth 2 cm move of
its task point from the home pose, at rest.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..control.trajectory import Sinusoid, Trajectory, trajectory_from_spec
from ..mechanisms import aghili_slider
from ..model.mechanism import Mechanism


class Motion(NamedTuple):
    """A default run: the trajectory, a set point, and the consistent initial state."""

    trajectory: Trajectory
    setpoint: np.ndarray
    q0: np.ndarray
    qdot0: np.ndarray


def default_motion(mech: Mechanism) -> Motion:
    """The :class:`Motion` for ``mech`` (see the module docstring)."""
    if mech.trajectory_spec is not None:  # the robot file's own motion
        spec, folder = mech.trajectory_spec
        traj = trajectory_from_spec(spec, folder)
        return Motion(traj, np.asarray(traj(1e9)[0]), mech.home.copy(), np.zeros(mech.N))
    if isinstance(mech.params, aghili_slider.Params):
        from .experiments.paper import SETPOINT, desired_path

        q0, qd0 = mech.initial_state()
        return Motion(desired_path(), np.array(SETPOINT), q0, qd0)
    x0 = mech.task_value(mech.home)
    amp = np.zeros_like(x0)
    amp[: min(2, x0.size)] = 0.02  # [m]
    # x_d = x0 + amp (1 - cos(omega t)): starts at the home point, at rest.
    traj = Sinusoid(x0 + amp, -amp, np.linspace(np.pi, 1.5 * np.pi, x0.size), np.pi / 2)
    return Motion(traj, x0 + amp, mech.home.copy(), np.zeros(mech.N))
