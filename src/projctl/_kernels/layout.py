"""The interface between the Python layers and the compiled core, declared once.

What a controller hands the compiled core (``projctl._core``, C++: ``cpp/``): the core's
own structs, bound by nanobind (``LawParams``, ``EstimatorParams``, ``Target``), and the
named tuples of the plan and the log; a control step's result is the core's own
``ControlOutput``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# The core's own structs, bound by nanobind (cpp/python/controller.cpp), taken from the core on
# first use (module __getattr__), so that describing a mechanism loads nothing compiled:
#
# * LawParams (C++ projctl::LawParams): ``name`` one of the core's laws ("paper", eq. (18) as
#   printed; "consistent"; "setpoint", eq. (23)), the registry of names being the core's
#   (law_named); gains Kp, Kd (k x k); the damping of the consistent law; the rank
#   tolerance; the active and passive coordinates.
# * EstimatorParams (projctl::EstimatorParams): K_w = W^T K W (r x r), whether the feedback of
#   (28) applies, and its jump monitor: the feedback's moves of the estimate [rad], summed with
#   a forgetting time ``jump_time`` [s], above ``jump_threshold`` [rad] mean the estimate
#   jumped (a branch switch).
# * Target (projctl::Target): a desired task motion the core evaluates at t (called with t, it
#   gives (x_d, xd_dot, xdd_d)); fields kind, p0..p3, table, t0, h:
#   - TARGET_EXPLICIT: x_d = p0, xd_dot = p1, xdd_d = p2 (the values at this t);
#   - TARGET_SINE: x_d = p0 + p1 sin(p2 t + p3) per component;
#   - TARGET_TABLE: row i of ``table`` = [x_d, xd_dot, xdd_d] at t = t0 + i h (the control
#     instants of a sampled-data run), nearest row;
#   - TARGET_PIECEWISE: polynomials between the knots p0 = (t_0 < ... < t_S) [s]; rows
#     i (D+1) ... i (D+1) + D of ``table`` are segment i's coefficients c_0 ... c_D of
#     x_d = sum_j c_j (t - t_i)^j; held at rest at the end values outside [t_0, t_S].
_CORE_STRUCTS = ("LawParams", "EstimatorParams", "Target")


def __getattr__(name: str):
    if name in _CORE_STRUCTS:
        from .. import _core

        return getattr(_core, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


COORDINATE_MAP = -2
"""``ia`` of a coordinate map, x = q[rc0] (a joint task's row; ``kCoordinateMap`` in C++)."""
COM_MAP = -3
"""``ia`` of the centre-of-mass map, x = S (c - pt) (``kComMap`` in C++)."""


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


class EstimatorState(NamedTuple):
    """The estimate q_hat (N), the feedforward q_p_dot of the previous sample (m), and the jump
    monitor: its value [rad] and whether it has crossed the threshold since the last reset."""

    qhat: np.ndarray
    feedforward: np.ndarray
    monitor: float
    jumped: bool


TARGET_EXPLICIT, TARGET_SINE, TARGET_TABLE, TARGET_PIECEWISE = 0, 1, 2, 3


_EMPTY = np.zeros(0)
_EMPTY_TABLE = np.zeros((0, 0))


def _vec(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def _target(*fields):
    from .. import _core

    return _core.Target(*fields)


def explicit_target(x_d: np.ndarray, xd_dot: np.ndarray, xdd_d: np.ndarray):
    """The values x_d, xd_dot, xdd_d at this instant."""
    return _target(TARGET_EXPLICIT, _vec(x_d), _vec(xd_dot), _vec(xdd_d), _EMPTY, _EMPTY_TABLE, 0.0, 0.0)


def sine_target(center: np.ndarray, amplitude: np.ndarray, omega: np.ndarray, phase: np.ndarray):
    """x_d = center + amplitude sin(omega t + phase), per component."""
    return _target(TARGET_SINE, _vec(center), _vec(amplitude), _vec(omega), _vec(phase), _EMPTY_TABLE, 0.0, 0.0)


def piecewise_target(knots: np.ndarray, coefficients: np.ndarray):
    """Polynomial segments between ``knots`` (S + 1, increasing) [s]; ``coefficients``:
    S x (D+1) x k, segment i's c_0 ... c_D in increasing powers of t - t_i."""
    C = np.asarray(coefficients, dtype=np.float64)
    return _target(TARGET_PIECEWISE, _vec(knots), _EMPTY, _EMPTY, _EMPTY,
                  np.ascontiguousarray(C.reshape(C.shape[0] * C.shape[1], C.shape[2])), 0.0, 0.0)


def table_target(table: np.ndarray, t0: float, h: float):
    """Rows [x_d, xd_dot, xdd_d] at t = t0 + i h [s]."""
    return _target(TARGET_TABLE, _EMPTY, _EMPTY, _EMPTY, _EMPTY, np.ascontiguousarray(table, dtype=np.float64),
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
    contact_wrench: np.ndarray  # (steps, 6 per contact): force [N], moment [N m], in each contact's axes


LOG_FIELDS: tuple[str, ...] = LogArrays._fields
