r"""The geometric parameters of a closed chain, as coordinates of virtual joints.

Calibration changes placements: each joint's placement in its parent (a URDF joint origin),
the placement of each closure or measured frame on its body, and the world target of a
closure against the world. A placement M is perturbed as

    M' = M Tx(a) Ty(b) Tz(c) Rx(alpha) Ry(beta) Rz(gamma)       [m], [rad],

and these six numbers are the coordinates of six one-axis virtual joints (PX, PY, PZ, RX,
RY, RZ) inserted in the tree right after M. The *calibration model* is the mechanism's tree
with these virtual joints; its closures and the measured frame are the mechanism's own frame
maps. Pinocchio's frame Jacobians of the calibration model then give the exact derivatives of
every closure and measurement in the geometric parameters (the virtual joints' columns of A
and of the measurement Jacobian), and the same evaluator as the mechanism's computes them.
At zero virtual coordinates the calibration model is the mechanism.

:func:`bake` writes identified coordinates back into placements, giving the calibrated
mechanism.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.frames import Closure, FrameTask
from ..model.mechanism import Mechanism

AXES = ("x", "y", "z", "rx", "ry", "rz")
"""The six coordinates of a perturbed placement: translations [m], then rotations [rad]."""
_VIRTUAL = (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ, pin.JointModelRX, pin.JointModelRY,
            pin.JointModelRZ)


@dataclass(frozen=True)
class PlacementGroup:
    """One perturbable placement: ``kind`` "joint" (a joint's placement in its parent), "frame"
    (a frame's placement on its body) or "target" (a closure's world target), and its name
    (the joint, the frame, or the closure's label)."""

    kind: str
    name: str

    @property
    def label(self) -> str:
        return f"{self.kind} {self.name}"


@dataclass
class CalibrationModel:
    """A mechanism's tree with six virtual joints after every perturbable placement.

    Attributes:
        mechanism: the calibration model as a :class:`Mechanism` (its closures are the
            original ones, a world target turned into a frame on a virtual chain; its one task
            "measured" is the measured frame).
        groups: the perturbable placements, six coordinates each, in order.
        virtual: the coordinates (indices in q of the calibration model) of the virtual joints,
            6 per group.
        original: for each coordinate of the original mechanism, its index in the calibration model.
    """

    mechanism: Mechanism
    groups: list[PlacementGroup]
    virtual: np.ndarray
    original: np.ndarray

    @property
    def parameter_names(self) -> list[str]:
        return [f"{g.label}: {a}" for g in self.groups for a in AXES]

    def configuration(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The calibration model's q from the mechanism's q and the virtual coordinates theta."""
        out = np.zeros(self.mechanism.N)
        out[self.original] = q
        out[self.virtual] = theta
        return out


def _frame_groups(mech: Mechanism, frames: list[str]) -> list[str]:
    """The frames among ``frames`` whose placement on their body is a parameter: every frame
    but a joint's own frame and a moving link's body frame (those move with the joint's placement)."""
    out = []
    model = mech.model
    for name in frames:
        f = model.frames[model.getFrameId(name)]
        if f.type == pin.FrameType.JOINT:
            continue
        if f.type == pin.FrameType.BODY and f.placement.isIdentity(1e-12):
            continue
        if name not in out:
            out.append(name)
    return out


def calibration_model(mech: Mechanism, measured: FrameTask | None) -> CalibrationModel:
    """The calibration model of ``mech`` with the measured frame map ``measured`` as its task
    (None: no measurement, the closures only)."""
    model = mech.model
    used = [c.frame_a for c in mech.closures] + [c.frame_b for c in mech.closures if c.frame_b is not None]
    if measured is not None:
        used.append(measured.frame_a)
    frame_groups = _frame_groups(mech, used)
    groups: list[PlacementGroup] = []
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    virtual: list[int] = []

    def chain(parent: int, placement: pin.SE3, label: str) -> int:
        for k, jm in enumerate(_VIRTUAL):
            parent = new.addJoint(parent, jm(), placement if k == 0 else pin.SE3.Identity(), f"{label}@{AXES[k]}")
            virtual.append(parent)
        return parent

    joint_map = {0: 0}
    for j in range(1, model.njoints):
        parent, placement = joint_map[model.parents[j]], model.jointPlacements[j]
        groups.append(PlacementGroup("joint", model.names[j]))
        parent = chain(parent, placement, f"joint {model.names[j]}")
        iv, iq = model.joints[j].idx_v, model.joints[j].idx_q
        jid = new.addJoint(parent, model.joints[j], pin.SE3.Identity(), model.names[j],
                           model.effortLimit[iv : iv + 1], model.velocityLimit[iv : iv + 1],
                           model.lowerPositionLimit[iq : iq + 1], model.upperPositionLimit[iq : iq + 1])
        new.inertias[jid] = model.inertias[j]
        joint_map[j] = jid
    for f in list(model.frames)[1:]:
        if f.name in frame_groups:
            groups.append(PlacementGroup("frame", f.name))
            parent = chain(joint_map[f.parentJoint], f.placement, f"frame {f.name}")
            new.addFrame(pin.Frame(f.name, parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        else:
            new.addFrame(pin.Frame(f.name, joint_map[f.parentJoint], 0, f.placement, f.type))
    closures = []
    for c in mech.closures:
        if c.frame_b is None:
            groups.append(PlacementGroup("target", c.label))
            parent = chain(0, c.target, f"target {c.label}")
            fname = f"target {c.label}@frame"
            new.addFrame(pin.Frame(fname, parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
            c = dataclasses.replace(c, frame_b=fname, target=pin.SE3.Identity())
        closures.append(c)
    q_index = {new.names[j]: new.joints[j].idx_q for j in range(1, new.njoints)}
    original = np.array([q_index[name] for name in mech.coordinate_names], dtype=int)
    virt = np.array([new.joints[j].idx_q for j in virtual], dtype=int)
    home = np.zeros(new.nq)
    home[original] = mech.home
    tasks = {"measured": measured} if measured is not None else {}
    cal = Mechanism(new, [mech.coordinate_names[i] for i in mech.active], closures, tasks, home,
                    name=f"{mech.name} (calibration)", rtol=mech.rtol)
    return CalibrationModel(cal, groups, virt, original)


def _delta(theta: np.ndarray) -> pin.SE3:
    """Tx(a) Ty(b) Tz(c) Rx(alpha) Ry(beta) Rz(gamma) of six virtual coordinates."""
    a, b, c, al, be, ga = (float(v) for v in theta)
    R = pin.utils.rotate("x", al) @ pin.utils.rotate("y", be) @ pin.utils.rotate("z", ga)
    return pin.SE3(R, np.array([a, b, c]))


def bake(mech: Mechanism, cal: CalibrationModel, theta: np.ndarray) -> Mechanism:
    """A copy of ``mech`` with the placements perturbed by the virtual coordinates ``theta``
    (6 per group of ``cal``): the calibrated mechanism. Its home is re-assembled from the same motors
    (:meth:`~projctl.model.mechanism.Mechanism.with_model`)."""
    theta = np.asarray(theta, dtype=float)
    if theta.size != 6 * len(cal.groups):
        raise InputError(f"theta must have 6 values per placement ({6 * len(cal.groups)}), got {theta.size}")
    model = pin.Model(mech.model)
    closures = list(mech.closures)
    for g, th in zip(cal.groups, theta.reshape(-1, 6)):
        if not np.any(th):
            continue
        d = _delta(th)
        if g.kind == "joint":
            j = model.getJointId(g.name)
            model.jointPlacements[j] = model.jointPlacements[j] * d
        elif g.kind == "frame":
            fid = model.getFrameId(g.name)
            frame = model.frames[fid]
            frame.placement = frame.placement * d
            model.frames[fid] = frame
        else:
            k = next(i for i, c in enumerate(closures) if c.frame_b is None and c.label == g.name)
            closures[k] = dataclasses.replace(closures[k], target=closures[k].target * d)
    return mech.with_model(model, closures, reassemble=True)


__all__ = ["AXES", "CalibrationModel", "PlacementGroup", "bake", "calibration_model", "Closure"]
