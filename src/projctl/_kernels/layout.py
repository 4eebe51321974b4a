"""The interface between the Python layers and the compiled core, declared once.

What a controller hands the compiled core (``projctl._core``, C++: ``cpp/``) travels in
these named tuples, and the one packed result of a control step is laid out by
:class:`StepLayout` (``cpp/python/module.cpp`` writes it in this order; the equality tests
read every field). This module imports nothing compiled.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


COORDINATE_MAP = -2
"""``ia`` of a coordinate map, x = q[rc0] (a joint task's row; ``kCoordinateMap`` in C++)."""


class FramePlan(NamedTuple):
    """The frame maps flattened for the kernels (see :class:`projctl.model.plan.EvaluationPlan`).

    Per map k: ``ints[k] = (ia, ib, nt, nr, row, rc0, rc1, rc2)`` (frame slots, ib = -1 for
    a fixed world target; numbers of translation and rotation components; first row;
    rotation components), ``S[k]`` the translation selection rows (R_ref^T rows), ``Rt[k]``,
    ``pt[k]`` the target placement. A coordinate map (ia = :data:`COORDINATE_MAP`) is the one
    row x = q[rc0]."""

    ints: np.ndarray
    S: np.ndarray
    Rt: np.ndarray
    pt: np.ndarray


class PlanSizes(NamedTuple):
    """Counts of an evaluation plan: the closures' frames and maps come first."""

    closure_frames: int
    frames: int
    closure_maps: int
    maps: int
    r: int
    rows: int
    task_start: int  # the rows of the controlled task in the stacked map values
    task_stop: int


LAW_PAPER, LAW_CONSISTENT, LAW_SETPOINT = 0, 1, 2


class LawParams(NamedTuple):
    """A control law: ``law`` one of LAW_PAPER (eq. (18) as printed), LAW_CONSISTENT, LAW_SETPOINT
    (eq. (23)); gains Kp, Kd (k x k); the damping of the consistent law; the rank tolerance;
    the active and passive coordinates."""

    law: int
    Kp: np.ndarray
    Kd: np.ndarray
    damping: float
    rtol: float
    active: np.ndarray
    passive: np.ndarray


class EstimatorParams(NamedTuple):
    """The passive-joint estimator (28): K_w = W^T K W (r x r), whether the feedback applies, and
    its jump monitor: the feedback's moves of the estimate [rad], summed with a forgetting time
    ``jump_time`` [s], above ``jump_threshold`` [rad] mean the estimate jumped (a branch switch)."""

    Kw: np.ndarray
    dynamic: bool
    jump_threshold: float
    jump_time: float


class EstimatorState(NamedTuple):
    """The estimate q_hat (N), the feedforward q_p_dot of the previous sample (m), and the jump
    monitor: its value [rad] and whether it has crossed the threshold since the last reset."""

    qhat: np.ndarray
    feedforward: np.ndarray
    monitor: float
    jumped: bool


TARGET_EXPLICIT, TARGET_SINE, TARGET_TABLE = 0, 1, 2


class Target(NamedTuple):
    """A desired task motion the kernels evaluate at t.

    * TARGET_EXPLICIT: x_d = p0, xd_dot = p1, xdd_d = p2 (the values at this t);
    * TARGET_SINE: x_d = p0 + p1 sin(p2 t + p3) per component;
    * TARGET_TABLE: row i of ``table`` = [x_d, xd_dot, xdd_d] at t = t0 + i h (the control
      instants of a sampled-data run), nearest row.
    """

    kind: int
    p0: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    p3: np.ndarray
    table: np.ndarray
    t0: float
    h: float


_EMPTY = np.zeros(0)
_EMPTY_TABLE = np.zeros((0, 0))


def _vec(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def explicit_target(x_d: np.ndarray, xd_dot: np.ndarray, xdd_d: np.ndarray) -> Target:
    """The values x_d, xd_dot, xdd_d at this instant."""
    return Target(TARGET_EXPLICIT, _vec(x_d), _vec(xd_dot), _vec(xdd_d), _EMPTY, _EMPTY_TABLE, 0.0, 0.0)


def sine_target(center: np.ndarray, amplitude: np.ndarray, omega: np.ndarray, phase: np.ndarray) -> Target:
    """x_d = center + amplitude sin(omega t + phase), per component."""
    return Target(TARGET_SINE, _vec(center), _vec(amplitude), _vec(omega), _vec(phase), _EMPTY_TABLE, 0.0, 0.0)


def table_target(table: np.ndarray, t0: float, h: float) -> Target:
    """Rows [x_d, xd_dot, xdd_d] at t = t0 + i h [s]."""
    return Target(TARGET_TABLE, _EMPTY, _EMPTY, _EMPTY, _EMPTY, np.ascontiguousarray(table, dtype=np.float64),
                  float(t0), float(h))


# The scalars of a control step, in the order the kernel writes them.
SCALARS = ("rank", "assumption1_margin", "actuation_margin", "task_margin", "tangential_error", "demand",
           "estimator_monitor", "estimator_jumped")
SC_RANK, SC_A1, SC_ACTUATION, SC_TASK, SC_ERROR, SC_DEMAND, SC_MONITOR, SC_JUMPED = range(len(SCALARS))


# The command's scalars (the allocation and the step's status), after the command's vectors.
COMMAND_SCALARS = ("status", "allocation_status", "tangential_error", "demand", "limit_ratio", "near_singular")
CS_STATUS, CS_ALLOCATION, CS_ERROR, CS_DEMAND, CS_RATIO, CS_NEAR = range(len(COMMAND_SCALARS))


class StepLayout(NamedTuple):
    """Offsets of the fields in the packed result of one compiled control step; ``end`` is
    its length. b = Z^T tau_par (d) and Z_a (n x d, row-major) have room for d = N; their
    actual d is N - rank."""

    qhat: int  # the estimator's q (a copy: the controller keeps it)
    q: int
    qdot: int
    qdot_p: int  # the estimator's feedforward
    phi: int
    x: int
    x_d: int
    tau_par: int
    tau_a: int  # the minimum-norm torque (15)
    tau_perp: int
    qdd: int
    scalars: int
    b: int
    Z_a: int
    command: int  # the motor torque sent (n), after the allocation and the drives' compensation
    command_perp: int  # [tau_a; 0] - tau_par (N)
    command_scalars: int
    end: int


def step_layout(N: int, n: int, m: int, r: int, k: int) -> StepLayout:
    """The layout for N coordinates, n motors, m passive joints, r closure rows, a task of size k."""
    sizes = (N, N, N, m, r, k, k, N, n, N, N, len(SCALARS), N, n * N, n, N, len(COMMAND_SCALARS))
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    return StepLayout(*(int(o) for o in offsets))


class LogArrays(NamedTuple):
    """The preallocated log of a run (one row per control step); ``status`` holds codes of
    :data:`projctl.core.status.STATUSES`."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qhat_p: np.ndarray
    tau_a: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    phi: np.ndarray
    tau_par_norm: np.ndarray
    tangential_error: np.ndarray
    status: np.ndarray
    assumption1_margin: np.ndarray
    actuation_margin: np.ndarray
    task_margin: np.ndarray


LOG_FIELDS: tuple[str, ...] = LogArrays._fields
