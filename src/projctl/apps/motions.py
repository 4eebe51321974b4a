"""The motion an application runs on a mechanism when the user names none, and the named
motions of legged mechanisms.

The robot file's ``trajectory:`` when it has one; for the paper's mechanism, the paper's
path and set point from its initial state; for a mechanism standing on the ground, the
pelvis's sway (:func:`sway`); for any other mechanism, a smooth 2 cm move of its task point
from the home pose, at rest. :func:`weight_shift` is the phases of shifting the weight onto
one foot, lifting the other 3 cm and setting it down.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..control.trajectory import Sinusoid, Trajectory, trajectory_from_spec
from ..errors import AssemblyError, InputError
from ..model.frames import FrameTask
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
    if mech.contacts:
        return Motion(sway(mech), mech.task_value(mech.home), mech.home.copy(), np.zeros(mech.N))
    x0 = mech.task_value(mech.home)
    amp = np.zeros_like(x0)
    amp[: min(2, x0.size)] = 0.02  # [m]
    # x_d = x0 + amp (1 - cos(omega t)): starts at the home point, at rest.
    traj = Sinusoid(x0 + amp, -amp, np.linspace(np.pi, 1.5 * np.pi, x0.size), np.pi / 2)
    return Motion(traj, x0 + amp, mech.home.copy(), np.zeros(mech.N))


def _base_axes(mech: Mechanism) -> tuple[FrameTask, np.ndarray]:
    """The base task (the first, a frame task) and the world direction of each of its rows
    (zero for a rotation row)."""
    task = mech.tasks[mech.task_name()]
    if not isinstance(task, FrameTask):
        raise InputError(f"mechanism {mech.name!r}: a legged motion moves the base's frame task, but its first task "
                         f"is a {type(task).__name__}")
    directions = np.zeros((task.size, 3))
    for row, comp in enumerate(task.translation):
        directions[row] = task.axes[:, comp]
    return task, directions


def _across(mech: Mechanism) -> np.ndarray:
    """The horizontal unit vector from the first contact to the second at the home (zero
    with fewer than two contacts)."""
    import pinocchio as pin

    from ..model.legged import ground_of

    feet = mech.contact_catalog
    if len(feet) < 2:
        return np.zeros(3)
    data = mech.model.createData()
    pin.framesForwardKinematics(mech.model, data, mech.home)
    gap = ground_of(mech.model).along(data.oMf[mech.model.getFrameId(feet[1].frame)].translation
                                      - data.oMf[mech.model.getFrameId(feet[0].frame)].translation)
    size = float(np.linalg.norm(gap))
    return gap / size if size > 0 else np.zeros(3)


def base_over(mech: Mechanism, point: np.ndarray, rounds: int = 12,
              max_step: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(x, q): the base task's value x, and the pose q, at which the centre of mass lies over
    ``point`` along the ground (its horizontal distance below 0.1 mm, or after ``rounds``),
    the feet in contact kept: each round poses the robot with the base's frame displaced horizontally
    (:meth:`Mechanism.project` with the base task's rows along the ground and its rotation
    rows held at the displaced base, as one more closure: its height, and the rows a robot of
    fewer degrees of freedom leaves out of its base task, the nearest to the home's) and
    corrects the displacement by the CoM's remaining offset over the share the CoM moved, per
    round, of what the base moved (secant; one half at first), at most ``max_step`` [m] a
    round. Where the legs do not reach a step, it is halved (up to five times); where they
    reach no further, or the step brings the centre of mass no closer, the last pose is
    returned: the caller checks how close it came."""
    import pinocchio as pin

    from ..model.frames import Closure
    from ..model.legged import ground_of

    task, _ = _base_axes(mech)
    ground = ground_of(mech.model)
    model, data = mech.model, mech.model.createData()
    pin.framesForwardKinematics(model, data, mech.home)
    start = pin.SE3(data.oMf[model.getFrameId(task.frame_a)])

    # the base task's rows along the ground and its rotations: its height free (a robot with
    # fewer degrees of freedom than the base's six holds only the task's rows)
    axes = np.asarray(task.axes, dtype=float)
    along = tuple(i for i in task.translation if abs(axes[:, i] @ ground.normal) < 0.1)

    def com_with(shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        base = Closure(task.frame_a, None, translation=along, rotation=task.rotation, axes=axes,
                       target=pin.SE3(start.rotation, start.translation + shift), name="base over")
        q = mech.with_model(model, closures=list(mech.closures) + [base], tasks={}).project(mech.home).q
        return ground.along(pin.centerOfMass(model, data, q)), q

    goal = ground.along(point)
    shift, share = np.zeros(3), 0.5
    com, q = com_with(shift)
    for _ in range(rounds):
        miss = goal - com
        if np.linalg.norm(miss) < 1e-4:
            break
        step = miss / share
        step *= min(1.0, max_step / float(np.linalg.norm(step)))
        for _ in range(5):  # (where the legs do not reach that far: half the step, and again)
            try:
                moved, posed = com_with(shift + step)
                break
            except AssemblyError:
                step = step / 2
        else:
            break  # (the legs reach no further: the last pose)
        if not np.linalg.norm(goal - moved) < np.linalg.norm(miss):
            break  # (moving the base brings the centre of mass no closer: the last pose)
        share = float(np.clip(np.linalg.norm(moved - com) / max(np.linalg.norm(step), 1e-12), 0.1, 1.0))
        shift, com, q = shift + step, moved, posed
    return mech.task_value(q), q


def sway(mech: Mechanism, amplitude: float = 0.02, sideways_hz: float = 0.5, vertical_hz: float = 1.0) -> Sinusoid:
    """The pelvis swaying: sideways (the base task's horizontal row nearest the line between
    the first two feet, the first horizontal row for one foot) by
    ``amplitude`` [m] either side of a centre ``amplitude`` aside, and up and down by
    ``amplitude`` [m], from rest at the home (x_d = x0 + A (1 - cos(omega t)))."""
    from ..model.legged import ground_of

    task, directions = _base_axes(mech)
    n = ground_of(mech.model).normal
    x0 = mech.task_value(mech.home)
    amp, omega = np.zeros(task.size), np.full(task.size, 2 * np.pi * sideways_hz)
    vertical = [i for i in range(task.size) if abs(directions[i] @ n) > 0.9]
    horizontal = [i for i in range(task.size) if np.linalg.norm(directions[i]) > 0 and abs(directions[i] @ n) < 0.1]
    if horizontal:
        amp[max(horizontal, key=lambda i: abs(directions[i] @ _across(mech)))] = amplitude
    for i in vertical:
        amp[i], omega[i] = amplitude, 2 * np.pi * vertical_hz
    return Sinusoid(x0 + amp, -amp, omega, np.full(task.size, np.pi / 2))


LOADED_SHARE = 0.075
"""The share of the robot's weight each foot keeps in the double support of a weight shift
(its ``min_normal``), the foot about to lift included."""


def _over_sole(mech: Mechanism, contact, q: np.ndarray) -> None:
    """Refuse a pose whose centre of mass does not lie over the contact's sole, within its
    margin (the stance of single support)."""
    from ..model.legged import com_from_sole, contact_closure, ground_of

    axes = contact_closure(mech, contact, q).axes  # (the contact's axes: x and y along the ground)
    offset = axes.T @ ground_of(mech.model).along(com_from_sole(mech, contact, q))
    half = (1.0 - contact.margin) * np.asarray(contact.sole, dtype=float) / 2
    rows = {"6d": [0, 1], "planar-flat": [0]}.get(contact.kind, [])  # (a point foot: no sole to check)
    if np.any(np.abs(offset[rows]) > half[rows] + 1e-4):
        raise InputError(f"mechanism {mech.name!r}: a weight shift needs the centre of mass over the sole of "
                         f"{contact.frame!r}, but moving the base brings it no nearer than "
                         f"{float(np.linalg.norm(offset[rows])):.3f} m from the sole's centre (its half sides "
                         f"{half[0]:.3f} x {half[1]:.3f} m within its margin): its legs cannot carry the weight onto "
                         "one foot with both feet flat (docs/legged.md)")


def weight_shift(mech: Mechanism, lift: float = 0.03, duration: float = 1.5):
    """The phases (:class:`projctl.simulation.gait.Phase`) of a weight shift: in double
    support the base moves until the centre of mass lies over the first contact's sole
    (:func:`base_over`), the second contact lifts by ``lift`` [m] along the ground's normal
    and is set down, and the base moves back; each phase ``duration`` [s].

    In double support each foot keeps :data:`LOADED_SHARE` of the weight, so the foot about
    to lift is not left unloaded on the floor while the estimator still takes it for fixed.
    On one foot the base's rows take :func:`projctl.model.legged.balance_gains`; the swing
    foot keeps the controller's gains."""
    import pinocchio as pin

    from ..control.trajectory import MinimumJerk, Waypoints
    from ..model.legged import KINDS, balance_gains, weight_of
    from ..simulation.gait import Phase

    if len(mech.contact_catalog) < 2:
        raise InputError(f"mechanism {mech.name!r}: a weight shift needs two contacts, it has "
                         f"{[c.frame for c in mech.contact_catalog]}")
    stance, swing = mech.contact_catalog[0], mech.contact_catalog[1]
    model, data = mech.model, mech.model.createData()
    pin.framesForwardKinematics(model, data, mech.home)
    sole = stance.centre(model, data)
    x0 = mech.task_value(mech.home)
    x1, q1 = base_over(mech, sole)
    _over_sole(mech, stance, q1)
    zero = np.zeros(swing.size)  # the swing map's rows: its translations, then its rotations
    up = zero.copy()
    up[KINDS[swing.kind][0].index(2)] = lift  # the normal
    both = (stance.frame, swing.frame)
    floor = LOADED_SHARE * weight_of(mech)
    return [Phase(both, duration, MinimumJerk(x0, x1, duration), name="shift", min_normal=floor),
            Phase((stance.frame,), duration,
                  Waypoints([np.r_[x1, zero], np.r_[x1, up], np.r_[x1, zero]], [duration / 2, duration / 2]),
                  swing=swing.frame, name="lift", base_gains=balance_gains(mech, stance.frame, q1)),
            Phase(both, duration, MinimumJerk(x1, x0, duration), name="back", min_normal=floor)]

