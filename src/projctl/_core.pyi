"""The compiled core of projctl (C++ against Pinocchio and Eigen)."""

from collections.abc import Sequence
import enum
from typing import Annotated

import numpy
from numpy.typing import NDArray


DEFAULT_RTOL: float = 1e-09

EXACT_RTOL: float = 1e-09

def threshold(s_max: float, rtol: float) -> float: ...

def is_exact(error: float, demand: float) -> bool: ...

class Evaluator:
    def __init__(self, model_text: str, frames: Sequence[int], ints: Annotated[NDArray[numpy.int64], dict(shape=(None, None), order='F')], S: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='C')], Rt: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='C')], pt: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='C')], sizes: Sequence[int]) -> None: ...

    @property
    def nq(self) -> int: ...

    @property
    def nv(self) -> int: ...

    def terms(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tasks: bool) -> tuple: ...

    def maps(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], jacobians: bool, tasks: bool) -> tuple: ...

    def values(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    def qdd(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], alpha: float, beta: float, rtol: float) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    def bare_seconds(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], v: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], repeats: int) -> float: ...

class Controller:
    def __init__(self, evaluator: Evaluator, task_start: int, task_stop: int) -> None: ...

    def set_law(self, law: int, Kp: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Kd: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], damping: float, rtol: float, active: Sequence[int], passive: Sequence[int]) -> None: ...

    def set_estimator(self, Kw: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], dynamic: bool, jump_threshold: float, jump_time: float) -> None: ...

    def set_singular_margin(self, margin: float) -> None: ...

    def set_target(self, kind: int, p0: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], p1: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], p2: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], p3: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], table: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], t0: float, h: float) -> None: ...

    def set_state(self, qhat: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], feedforward: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], monitor: float, jumped: bool) -> None: ...

    def update(self, q_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], dt: float, correct: bool, t: float, out: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu')], xd: object | None = None, vd: object | None = None, ad: object | None = None) -> bool: ...

class Plant:
    def __init__(self, evaluator: Evaluator, active: Sequence[int], alpha: float, beta: float, rtol: float, h: float, substeps: int) -> None: ...

    def period(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,))]: ...

    def set_friction(self, viscous: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], coulomb: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], coulomb_velocity: float) -> None: ...

def simulate(plant: Plant, controller: Controller, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qhat: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], feedforward: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], monitor: float, jumped: bool, dt: float, divergence2: float, log: tuple) -> tuple: ...

def control_step(M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], h: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], g: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Adot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], L: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Ldot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], x: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], xd: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], vd: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], ad: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], law: int, Kp: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Kd: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], damping: float, rtol: float, active: Sequence[int], passive: Sequence[int]) -> tuple: ...

def estimator_step(A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], phi: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Kw: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], dt: float, qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], active: Sequence[int], passive: Sequence[int], correct: bool, rtol: float) -> tuple: ...

def jump_monitor(monitor: float, jumped: bool, step: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], dt: float, threshold: float, time: float) -> tuple: ...

def constrained_qdd(M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], h: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Adot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], phi: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], alpha: float, beta: float, rtol: float) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

def constrained_qdd_projected(M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], h: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), writable=False)], Adot: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], phi: Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], alpha: float, beta: float, rtol: float) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

def thin_svd(B: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], rtol: float) -> tuple: ...

def sine(center: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], amplitude: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], omega: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], phase: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], t: float) -> tuple: ...

def null_space(A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], N: int, rtol: float) -> tuple: ...

def null_space_split(A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], active: Sequence[int], passive: Sequence[int], rtol: float, b: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> tuple: ...

def singular_values(B: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

class Extremes:
    def __init__(self) -> None: ...

    def __call__(self, B: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]) -> tuple: ...

    @property
    def X(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]:
        """
        the estimates of the smallest right singular vectors (the next call's start)
        """

    @X.setter
    def X(self, arg: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], /) -> None: ...

    @property
    def warm(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]:
        """the right singular vectors of the last full SVD's matrix"""

class Triangle(enum.Enum):
    """Which triangle of T a triangular_solve takes, and whether transposed."""

    LOWER = 0

    UNIT_LOWER = 1

    UPPER = 2

    LOWER_TRANSPOSED = 3

    UNIT_LOWER_TRANSPOSED = 4

    UPPER_TRANSPOSED = 5

def triangular_solve(T: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], which: Triangle, B: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

def gram_of_rows(T: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], n: int) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]:
    """
    G = T[:n] T[:n]^T by the estimator's register tiles (T: at least n rounded up to 8 rows)
    """

def rotation_log(E: Annotated[NDArray[numpy.float64], dict(shape=(3, 3), order='F')]) -> Annotated[NDArray[numpy.float64], dict(shape=(3), order='C')]:
    """
    log3(E) = theta u [rad] of a rotation matrix E (the frame maps' rotation vector)
    """

def busy(iterations: int) -> float: ...

def description_info(path: str) -> tuple: ...

def realtime_seconds(path: str, q_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], calls: int) -> float: ...

def realtime_latencies(path: str, q_a: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='C')], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='C')], t: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qhat_p: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], out: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu')]) -> None: ...

def busy_latencies(iterations: int, out: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu')]) -> float: ...
