"""Model error: a mechanism whose inertial parameters or link lengths differ from the plant's."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from .mechanism import Mechanism


def perturbed(mech: Mechanism, relative: float, seed: int = 0, com: float = 0.0,
              record: dict | None = None) -> Mechanism:
    """A copy whose body masses and inertias are scaled by independent factors drawn
    uniformly in [1 - relative, 1 + relative] (seeded), and whose centres of mass move by
    independent offsets drawn uniformly in [-com, com]^3 [m]: a controller model with
    parameter mismatch. The kinematics, closures, tasks and home are the same.

    ``record``: a dict that receives the draws, ``mass_factor`` (one per body, in joint order)
    and ``com_offset_m`` (three per body, flattened)."""
    if not 0.0 <= relative < 1.0:
        raise InputError(f"relative must lie in [0, 1), got {relative}")
    if not 0.0 <= com < float("inf"):
        raise InputError(f"com must be a finite offset >= 0 [m], got {com}")
    model = pin.Model(mech.model)
    rng = np.random.default_rng(seed)
    factors, offsets = [], []
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        f = 1.0 + relative * rng.uniform(-1.0, 1.0)
        offset = com * rng.uniform(-1.0, 1.0, 3) if com else np.zeros(3)
        model.inertias[i] = pin.Inertia(inertia.mass * f, inertia.lever.copy() + offset, inertia.inertia * f)
        factors.append(float(f))
        offsets.extend(float(v) for v in offset)
    if record is not None:
        record["mass_factor"] = factors
        record["com_offset_m"] = offsets
    return mech.with_model(model)


def perturbed_geometry(mech: Mechanism, relative: float, seed: int = 0) -> Mechanism:
    """A copy whose link lengths are off: in every joint placement and every frame placement,
    the translation's component across the joint's axis (for a frame: the axis of the joint it
    hangs from; the link's length, the distance between the axes) scaled by its own factor drawn uniformly in
    [1 - relative, 1 + relative] (seeded). The component along that axis and the rotations
    (the joint axes) are kept, so that a planar loop stays planar and closes. The
    home is re-assembled from the same motor positions (the nearest consistent pose where the
    motors are redundant): the robot a CAD model describes
    within its tolerances."""
    if not 0.0 <= relative < 1.0:
        raise InputError(f"relative must lie in [0, 1), got {relative}")
    model = pin.Model(mech.model)
    rng = np.random.default_rng(seed)
    axes = [_axis(model, j) for j in range(model.njoints)]

    def lengthened(t: np.ndarray, axis: np.ndarray | None) -> np.ndarray:
        along = np.zeros(3) if axis is None else axis * float(axis @ t)
        return along + (t - along) * (1.0 + relative * rng.uniform(-1.0, 1.0))

    for j in range(1, model.njoints):
        M = model.jointPlacements[j]  # (across the joint's own axis, in its parent's frame)
        axis = None if axes[j] is None else M.rotation @ axes[j]
        model.jointPlacements[j] = pin.SE3(M.rotation, lengthened(M.translation, axis))
    for i in range(1, len(model.frames)):
        f = model.frames[i]
        if f.type == pin.FrameType.JOINT or not np.any(f.placement.translation):
            continue
        f.placement = pin.SE3(f.placement.rotation, lengthened(f.placement.translation, axes[f.parentJoint]))
        model.frames[i] = f
    return mech.with_model(model, reassemble=True)


def _axis(model: pin.Model, j: int) -> np.ndarray | None:
    """The unit axis of one-axis joint j in its own frame (None for the universe)."""
    if j == 0:
        return None
    name = model.joints[j].shortname()
    if name[-1] in "XYZ" and name[-2] in "RP":
        return np.eye(3)["XYZ".index(name[-1])]
    axis = getattr(model.joints[j].extract(), "axis", None)
    return None if axis is None else np.asarray(axis, dtype=float) / np.linalg.norm(axis)
