r"""Idle motions: internal motions that move no motor and no point of the mechanism.

Many legs model a rod between two 3-axis joints. The rod can spin about its own axis; that
spin moves neither a motor nor any joint or frame origin (the rod's ends lie on the axis).
It is a degree of freedom d of the closed chain, so with the motors fixed (n < d) projctl
would call the mechanism underactuated, though nothing that matters is undetermined.

A velocity v is idle when

    A v = 0 (it keeps the loops closed),  v_a = 0 (no motor moves),  J_p v = 0,

J_p stacking the translational Jacobians of every joint origin and of the closure and task
frames: each body at most turns about an axis through its attachment points. The idle subspace is the
set of motions with the motors still (the null space of [A; S_a], by the rank rule) along which
J_p is below :data:`IDLE_RTOL` of its scale.

:func:`lock_idle` removes them: one passive joint per idle direction, chosen greedily (the
joint that carries the largest share of the remaining idle motion), locked at its home value
with Pinocchio's reduced model. The mechanism keeps its frames, closures, tasks and motors;
Assumption 1 and Proposition 2 are then judged on the motions that matter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.tolerance import rank
from ..errors import ModelError
from .frames import FrameTask, JointTask
from .mechanism import Mechanism


@dataclass(frozen=True)
class IdleMotion:
    """One idle direction at a configuration.

    Attributes:
        velocity: the unit joint velocity (N), in the tree's coordinates.
        joints: the joints it moves (components above a tenth of the largest), largest first.
    """

    velocity: np.ndarray
    joints: tuple[str, ...]

    @property
    def description(self) -> str:
        if len(self.joints) == 1:
            return f"idle spin about joint {self.joints[0]}"
        return f"idle spin of the body between joints {self.joints[0]} and {self.joints[-1]}" + (
            f" (moving {', '.join(self.joints)})" if len(self.joints) > 2 else "")


def _point_jacobians(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """The translational Jacobians of every joint origin and of the frames the description
    names (closures and tasks): the points that matter. (A URDF's other frames, of links and
    visuals, may sit off a rod's axis and turn with it.)"""
    model = mech.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    rows = [pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED)[:3] for j in range(1, model.njoints)]
    names = {c.frame_a for c in mech.closures} | {c.frame_b for c in mech.closures if c.frame_b is not None}
    names |= {t.frame_a for t in mech.tasks.values() if isinstance(t, FrameTask)}
    names |= {t.frame_b for t in mech.tasks.values() if isinstance(t, FrameTask) and t.frame_b is not None}
    rows += [pin.getFrameJacobian(model, data, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:3] for f in sorted(names)]
    return np.vstack(rows)


IDLE_RTOL = 1e-2
"""An internal motion counts as idle when it moves the points that matter by at most this
share of the largest point velocity any joint rate gives (sigma_max of J_p): the files' rods
are drawn to a millimetre, so a spin that moves a closure point by 2 mm per radian on a leg of
decimetres is a modelling offset, not a motion of the mechanism (talos_like has one)."""


def idle_basis(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """An orthonormal basis (N x k) of the idle velocities at q (see the module docstring):
    the motions with the motors still (the null space of [A; S_a], by the rank rule) that
    move the points of J_p by at most :data:`IDLE_RTOL` of their scale."""
    st = mech.evaluate(q, np.zeros(mech.N), tasks=False)
    S = np.zeros((mech.n, mech.N))
    S[np.arange(mech.n), mech.active] = 1.0
    _, s, vt = np.linalg.svd(np.vstack([st.A, S]), full_matrices=True)
    U = vt[rank(s, mech.rtol):].T  # the motions with the motors still
    if U.shape[1] == 0:
        return U
    G = _point_jacobians(mech, q)
    scale = float(np.linalg.svd(G, compute_uv=False)[0]) if G.size else 0.0
    if scale == 0.0:
        return U.copy()
    _, sg, wt = np.linalg.svd(G @ U, full_matrices=True)
    sg = np.concatenate([sg, np.zeros(U.shape[1] - sg.size)])
    return (U @ wt[sg <= IDLE_RTOL * scale].T).copy()


def idle_motions(mech: Mechanism, q: np.ndarray | None = None) -> list[IdleMotion]:
    """The idle directions at q (default: home), each with the joints it moves."""
    q = mech.home if q is None else q
    V = idle_basis(mech, q)
    out = []
    for i in range(V.shape[1]):
        v = V[:, i]
        big = np.flatnonzero(np.abs(v) > 0.1 * np.abs(v).max())
        order = big[np.argsort(-np.abs(v[big]))]
        out.append(IdleMotion(v.copy(), tuple(mech.coordinate_names[j] for j in order)))
    return out


def joints_to_lock(mech: Mechanism, q: np.ndarray | None = None) -> list[str]:
    """One passive joint per idle direction whose locking removes it (greedy, see the module
    docstring); empty when there is no idle motion."""
    q = mech.home if q is None else q
    V = idle_basis(mech, q)
    passive = set(int(p) for p in mech.passive)
    chosen: list[int] = []
    while V.shape[1]:
        weights = np.linalg.norm(V, axis=1)
        weights[[j for j in range(mech.N) if j not in passive or j in chosen]] = 0.0
        j = int(np.argmax(weights))
        if weights[j] <= 1e-9:
            break
        chosen.append(j)
        # The idle motions that keep joint j still: the null space of V's row j within span(V).
        _, s, vt = np.linalg.svd(V[j : j + 1], full_matrices=True)
        V = V @ vt[rank(s, mech.rtol):].T
    return [mech.coordinate_names[j] for j in chosen]


def lock_joints(mech: Mechanism, joints: list[str], q: np.ndarray | None = None) -> Mechanism:
    """A copy of ``mech`` with ``joints`` locked at their values in q (default: home)."""
    q = mech.home if q is None else q
    model = mech.model
    ids = [model.getJointId(j) for j in joints]
    try:
        reduced = pin.buildReducedModel(model, ids, q)
    except ValueError as exc:  # frames without their joint frames (a model built by hand, not from a URDF)
        raise ModelError(f"{mech.name!r}: cannot lock {joints}: Pinocchio's reduced model needs every frame's "
                         f"parent frame, as its URDF parser makes them ({exc})") from exc
    keep = [i for i in range(mech.N) if mech.coordinate_names[i] not in set(joints)]
    tasks = dict(mech.tasks)
    index = {old: new for new, old in enumerate(keep)}
    for name, task in list(tasks.items()):
        if isinstance(task, JointTask):
            tasks[name] = JointTask(tuple(index[c] for c in task.coordinates), name=task.name)
    other = Mechanism(reduced, list(mech.active_names), mech.closures, tasks, q[keep], name=mech.name,
                      description=mech.description, torque_limit=mech.torque_limit, rtol=mech.rtol)
    other.params, other.urdf, other.trajectory_spec = mech.params, mech.urdf, mech.trajectory_spec
    other.locked_idle = list(joints)
    other.chart = mech.chart
    return other


def lock_idle(mech: Mechanism) -> Mechanism:
    """``mech`` with one joint per idle motion locked at its home value (itself when there is
    none); the locked joints in ``.locked_idle``."""
    joints = joints_to_lock(mech)
    if not joints:
        return mech
    return lock_joints(mech, joints)
