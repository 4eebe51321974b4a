"""The interface between the Python layers and the compiled core, declared once.

What a controller hands the compiled core (``projctl._core``, C++: ``cpp/``) travels in
these named tuples; a control step's result is the core's own ``ControlOutput``. This
module imports nothing compiled.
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


TARGET_EXPLICIT, TARGET_SINE, TARGET_TABLE, TARGET_PIECEWISE = 0, 1, 2, 3


class Target(NamedTuple):
    """A desired task motion the kernels evaluate at t.

    * TARGET_EXPLICIT: x_d = p0, xd_dot = p1, xdd_d = p2 (the values at this t);
    * TARGET_SINE: x_d = p0 + p1 sin(p2 t + p3) per component;
    * TARGET_TABLE: row i of ``table`` = [x_d, xd_dot, xdd_d] at t = t0 + i h (the control
      instants of a sampled-data run), nearest row;
    * TARGET_PIECEWISE: polynomials between the knots p0 = (t_0 < ... < t_S) [s]; rows
      i (D+1) ... i (D+1) + D of ``table`` are segment i's coefficients c_0 ... c_D of
      x_d = sum_j c_j (t - t_i)^j; held at rest at the end values outside [t_0, t_S].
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


def piecewise_target(knots: np.ndarray, coefficients: np.ndarray) -> Target:
    """Polynomial segments between ``knots`` (S + 1, increasing) [s]; ``coefficients``:
    S x (D+1) x k, segment i's c_0 ... c_D in increasing powers of t - t_i."""
    C = np.asarray(coefficients, dtype=np.float64)
    return Target(TARGET_PIECEWISE, _vec(knots), _EMPTY, _EMPTY, _EMPTY,
                  np.ascontiguousarray(C.reshape(C.shape[0] * C.shape[1], C.shape[2])), 0.0, 0.0)


def table_target(table: np.ndarray, t0: float, h: float) -> Target:
    """Rows [x_d, xd_dot, xdd_d] at t = t0 + i h [s]."""
    return Target(TARGET_TABLE, _EMPTY, _EMPTY, _EMPTY, _EMPTY, np.ascontiguousarray(table, dtype=np.float64),
                  float(t0), float(h))


# The scalars of a control step, in the order the kernel writes them.
SCALARS = ("rank", "assumption1_margin", "actuation_margin", "task_margin", "tangential_error", "demand",
           "estimator_monitor", "estimator_jumped")
SC_RANK, SC_A1, SC_ACTUATION, SC_TASK, SC_ERROR, SC_DEMAND, SC_MONITOR, SC_JUMPED = range(len(SCALARS))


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
