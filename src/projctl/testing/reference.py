r"""The numpy reference: one control step as a reader of the paper would write it, a
pseudo-inverse per formula, no shared factorization, no compiled code.

It is the oracle of the tests and the yardstick of the benchmarks: the product must
return the same torques. Not for use in a control loop; the library never imports it.

    P = 1 - pinv(A) A                                          (5)
    P1 = P[:, active]                                          (12)
    qdd* = P pinv(Lambda P) (a* - Lambdadot qdot + Lambda pinv(A) Adot qdot) - pinv(A) Adot qdot
    tau_par = P (h + M qdd*)                                   (consistent law, docs/theory.md)
    tau_par = P h + P M pinv(Lambda) (xdd_d - Lambdadot qdot + K_D e_dot + K_P e)   (18)
    tau_par = P (g - Lambda^T (K_D x_dot + K_P (x - x_d)))     (23)
    tau_a = pinv(P1) tau_par                                   (15)
    margins: sigma_m(A_p), sigma_d(P1 restricted), sigma_k(Lambda P) from numpy SVDs
    qhat_p_dot = -pinv(A_p) A_a qdot_a - A_p^T K_w phi          (3), (28)
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model.frames import FrameMap, JointTask
from ..model.mechanism import Mechanism
from ..model.state import State, TaskState

RCOND = 1e-9
_LOCAL = pin.ReferenceFrame.LOCAL
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _hlog3_term(E: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(d/dt Jlog3(E)) w; Pinocchio's Hlog3 is inaccurate for small angles, where the series
    -(1/6) w x (theta x w) is used."""
    theta = pin.log3(E)
    if np.linalg.norm(theta) < 1e-3:
        return -np.cross(w, np.cross(theta, w)) / 6.0
    return pin.Hlog3(E, w) @ w


def frame_map(mech: Mechanism, data: pin.Data, fm: FrameMap, qdot: np.ndarray):
    """Value, Jacobian and drift of a frame map, straight from Pinocchio's frame getters
    (classical accelerations for the translations). Kinematics must be current in ``data``."""
    model = mech.model
    ia = model.getFrameId(fm.frame_a)
    oMa = data.oMf[ia]
    ib = None if fm.frame_b is None else model.getFrameId(fm.frame_b)
    oMb = fm.target if ib is None else data.oMf[ib]
    vals, jacs, drifts = [], [], []
    Ja = pin.getFrameJacobian(model, data, ia, _LOCAL)
    Jb = None if ib is None else pin.getFrameJacobian(model, data, ib, _LOCAL)
    if fm.translation:
        sel = fm.axes.T[list(fm.translation)]
        vals.append(sel @ (oMa.translation - oMb.translation))
        Jt = oMa.rotation @ Ja[:3]
        acc = pin.getFrameClassicalAcceleration(model, data, ia, _LWA).linear
        if Jb is not None:
            Jt = Jt - oMb.rotation @ Jb[:3]
            acc = acc - pin.getFrameClassicalAcceleration(model, data, ib, _LWA).linear
        jacs.append(sel @ Jt)
        drifts.append(sel @ acc)
    if fm.rotation:
        rows = list(fm.rotation)
        E = oMb.rotation.T @ oMa.rotation
        vals.append(pin.log3(E)[rows])
        Jl = pin.Jlog3(E)
        alpha = pin.getFrameAcceleration(model, data, ia, _LOCAL).angular
        Jrel = Ja[3:].copy()
        if Jb is not None:
            Jrel -= E.T @ Jb[3:]
            alpha = alpha - E.T @ pin.getFrameAcceleration(model, data, ib, _LOCAL).angular
        w = Jrel @ qdot
        if Jb is not None:
            alpha = alpha + _skew(w) @ (E.T @ (Jb[3:] @ qdot))
        jacs.append((Jl @ Jrel)[rows])
        drifts.append((Jl @ alpha + _hlog3_term(E, w))[rows])
    return np.concatenate(vals), np.vstack(jacs), np.concatenate(drifts)


def evaluate(mech: Mechanism, q: np.ndarray, qdot: np.ndarray) -> State:
    """A :class:`State` computed the straightforward way: Pinocchio getters and numpy per map."""
    model = mech.model
    data = model.createData()
    pin.computeAllTerms(model, data, q, qdot)
    pin.updateFramePlacements(model, data)
    M = np.triu(data.M) + np.triu(data.M, 1).T
    g = data.g.copy()
    parts = [frame_map(mech, data, c, qdot) for c in mech.closures]
    if parts:
        phi, A, drift = (np.concatenate([p[0] for p in parts]), np.vstack([p[1] for p in parts]),
                         np.concatenate([p[2] for p in parts]))
    else:
        phi, A, drift = np.zeros(0), np.zeros((0, mech.N)), np.zeros(0)
    tasks = {}
    for name, t in mech.tasks.items():
        if isinstance(t, JointTask):
            L = np.eye(mech.N)[list(t.coordinates)]
            tasks[name] = TaskState(q[list(t.coordinates)].copy(), L, np.zeros(t.size))
        else:
            tasks[name] = TaskState(*frame_map(mech, data, t, qdot))
    return State(mech, q, qdot, M, data.nle - g, g, phi, A, drift, tasks)


def tracking_torque(state: State, task: str | None, x_d, xd_dot, xdd_d, Kp, Kd, law: str = "consistent") -> np.ndarray:
    """tau_a [N m] of the tracking law with the minimum-norm allocation, a pinv per formula."""
    mech = state.mechanism
    A, M, h, qdot = state.A, state.M, state.h, state.qdot
    N = qdot.size
    P = np.eye(N) - np.linalg.pinv(A, rcond=RCOND) @ A
    P1 = P[:, mech.active]
    ts = state.task(task)
    L = ts.Lambda
    e = x_d - ts.x
    edot = xd_dot - L @ qdot
    if law == "paper":
        tau_par = P @ h + P @ M @ np.linalg.pinv(L, rcond=RCOND) @ (xdd_d - ts.Lambdadot_qdot + Kd @ edot + Kp @ e)
    else:
        a_star = xdd_d + Kd @ edot + Kp @ e
        drift = np.linalg.pinv(A, rcond=RCOND) @ state.Adot_qdot
        qdd = P @ np.linalg.pinv(L @ P, rcond=RCOND) @ (a_star - ts.Lambdadot_qdot + L @ drift) - drift
        tau_par = P @ (h + M @ qdd)
    return np.linalg.pinv(P1, rcond=RCOND) @ tau_par


def setpoint_torque(state: State, task: str | None, x_d, Kp, Kd) -> np.ndarray:
    """tau_a [N m] of the set-point regulator (23) with the minimum-norm allocation."""
    mech = state.mechanism
    P = np.eye(mech.N) - np.linalg.pinv(state.A, rcond=RCOND) @ state.A
    ts = state.task(task)
    tau_par = P @ (state.g - ts.Lambda.T @ (Kd @ (ts.Lambda @ state.qdot) + Kp @ (ts.x - x_d)))
    return np.linalg.pinv(P[:, mech.active], rcond=RCOND) @ tau_par


def margins(state: State, task: str | None = None) -> tuple[float, float, float]:
    """(Assumption 1, actuation, task) margins from numpy SVDs: sigma_m(A_p); sigma_d of the
    motors' rows of an orthonormal basis of null(A) (from ``scipy.linalg.null_space``); sigma_k
    of Lambda times that basis. The singular values do not depend on the basis chosen."""
    import scipy.linalg

    mech = state.mechanism
    A = state.A
    m = mech.m
    sv = np.linalg.svd(A[:, mech.passive], compute_uv=False) if A.size else np.zeros(0)
    a1 = np.inf if m == 0 else (float(sv[m - 1]) if sv.size >= m else 0.0)
    Z = scipy.linalg.null_space(A, rcond=RCOND) if A.shape[0] else np.eye(mech.N)
    d = Z.shape[1]
    sa = np.linalg.svd(Z[mech.active], compute_uv=False)
    act = float(sa[d - 1]) if sa.size >= d else 0.0
    L = state.task(task).Lambda
    k = L.shape[0]
    sl = np.linalg.svd(L @ Z, compute_uv=False)
    return a1, act, float(sl[k - 1]) if sl.size >= k else 0.0


def passive_velocity(state: State, qdot_a: np.ndarray) -> np.ndarray:
    """q_p_dot = -pinv(A_p) A_a q_a_dot, eq. (3)."""
    mech = state.mechanism
    A = state.A
    return -np.linalg.pinv(A[:, mech.passive], rcond=RCOND) @ A[:, mech.active] @ qdot_a
