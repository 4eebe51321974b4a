"""The compiled core of projctl (C++ against Pinocchio and Eigen)."""

from collections.abc import Sequence
from typing import Annotated, overload

import numpy
from numpy.typing import NDArray

from projctl._core import testing as testing


DEFAULT_RTOL: float = 1e-09

EXACT_RTOL: float = 1e-09

class AllocationSettings:
    """What an allocation reads besides the demand (projctl/allocation.hpp)."""

    def __init__(self, method: str = 'min-norm', limit: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')] | None = None, weights: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')] | None = None, signs: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')] | None = None, floor: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')] | None = None, internal: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')] | None = None, rtol: float = 1e-09) -> None: ...

    @property
    def method(self) -> str: ...

    @property
    def limit(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def weights(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def signs(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def floor(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def internal(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def rtol(self) -> float: ...

class AllocationResult:
    """The torque an allocation sends and what it achieves."""

    @property
    def tau_a(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """The torque [N m] (a read-only view)."""

    @property
    def status(self) -> str:
        """
        "ok", "limited", "clipped", "unreachable", "preload-unmet" or "invalid".
        """

    @property
    def code(self) -> int:
        """The status's index in projctl.core.status.STATUSES."""

    @property
    def method(self) -> str: ...

    @property
    def tangential_error(self) -> float:
        """||Z_a^T tau_a - b|| [N m], the part of the demand not produced."""

    @property
    def demand(self) -> float:
        """||b|| = ||P tau_par|| [N m]."""

    @property
    def limit_ratio(self) -> float:
        """max_i |tau_a,i| / tau_max,i (NaN without limits)."""

    @property
    def clipped(self) -> bool:
        """The demand could not be met within the limits."""

    @property
    def relative_error(self) -> float:
        """tangential_error / demand (0 when the demand is 0)."""

class Allocator:
    """The allocation of one controller, warm-started between steps."""

    def __init__(self, settings: AllocationSettings, n: int) -> None: ...

    def set(self, settings: AllocationSettings, n: int) -> None: ...

    @property
    def settings(self) -> AllocationSettings: ...

    def solve(self, Z_a: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], b: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], G: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')] | None = None, g: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')] | None = None) -> AllocationResult:
        """
        The allocation of Z_a^T tau_a = b; with G, g also G tau_a <= g [N] (a contact set's conditions).
        """

    def preload_feasible(self, Z_a: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], b: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], signs: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], floor: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], limit: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')] | None = None) -> tuple[bool, Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]]: ...

class Actuation:
    """
    The motor side of a step: allocation, near-singular cap, friction, refusal.
    """

    def __init__(self) -> None: ...

    def set_allocation(self, settings: AllocationSettings, n: int) -> None: ...

    def set_singular_margin(self, margin: float) -> None: ...

    def set_singular_cap(self, cap: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> None: ...

    def set_period(self, period: float) -> None: ...

    def set_friction(self, viscous: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], coulomb: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], velocity: float) -> None: ...

    def finish(self, tau_par: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Z_a: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], b: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], scalars: Sequence[float], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], jumped: bool, active: Sequence[int]) -> Command: ...

    def compensate(self, tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> tuple[Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], float]: ...

class Command:
    """What the motors get from a law's result."""

    @property
    def tau_a(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def tau_perp(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def allocation(self) -> AllocationResult: ...

    @property
    def status(self) -> int: ...

    @property
    def near_singular(self) -> bool: ...

    @property
    def runaway(self) -> bool: ...

    @property
    def contact_wrench(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

class Contact:
    """
    One contact: its closure rows [row, row + size), the map `wrench` (6 x size) from their multipliers to the ground's wrench on the foot (force [N], moment about the sole's centre [N m], in the contact's axes, z the ground's normal), the friction coefficient mu, the normal force's floor min_normal [N], the pyramid's faces and, for a flat foot, the sole's half sides [m] and the torsion lever [m] (|m_z| <= mu torsion f_z); weight [(N m)^2 / N^2] adds weight (|f_t|^2 + |m|^2 / l^2) to the squared torque norm the allocation minimises.
    """

    def __init__(self, name: str, row: int, size: int, wrench: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], mu: float, min_normal: float, faces: int, flat: bool, half_length: float, half_width: float, torsion: float = 0.0, weight: float = 0.0) -> None: ...

    @property
    def name(self) -> str: ...

    @property
    def row(self) -> int: ...

    @property
    def size(self) -> int: ...

    @property
    def wrench(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @property
    def mu(self) -> float: ...

    @property
    def min_normal(self) -> float: ...

    @property
    def faces(self) -> int: ...

    @property
    def flat(self) -> bool: ...

    @property
    def half_length(self) -> float: ...

    @property
    def half_width(self) -> float: ...

    @property
    def torsion(self) -> float: ...

    @property
    def weight(self) -> float: ...

class ContactSet:
    """
    The contacts of a controller: their conditions D lambda <= e on the closure multipliers, and at each state the affine map lambda = lambda_0 + L tau_a of the constrained dynamics, as G tau_a <= g.
    """

    def __init__(self, contacts: Sequence[Contact], r: int) -> None: ...

    @property
    def contacts(self) -> list[Contact]: ...

    @property
    def D(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]:
        """The conditions' rows on the multipliers (conditions x r)."""

    @property
    def e(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """Their bounds [N]."""

    def update(self, M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], h: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], drift: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], active: Sequence[int]) -> None:
        """
        The affine map at a state: M, h = C q_dot + g [N m], A, Adot q_dot and the motors' coordinates.
        """

    def update_projected(self, M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], h: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Z: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Bc: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], qdd_p: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], active: Sequence[int]) -> None:
        """
        The same map from a null space: Z (any basis of null(A)), Bc = A^+'s columns of the contacts' rows and qdd_p = -A^+ Adot q_dot (what a controller's step uses).
        """

    @property
    def contact_rows(self) -> list[int]:
        """The contacts' rows among the multipliers."""

    @property
    def inequalities(self) -> tuple:
        """(G, g) of the last update: the conditions as G tau_a <= g [N]."""

    def wrenches(self, tau_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """
        The wrenches (6 per contact) of the motor torque tau_a [N m] at the last update.
        """

    def wrenches_of(self, lambda_: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """The wrenches (6 per contact) of the closure multipliers."""

    def violation(self, lambda_: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> float:
        """
        The largest violation of the conditions by the multipliers [N] (<= 0: all hold).
        """

    def wrench_violation(self, w: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> float:
        """
        The largest violation of the conditions by the wrenches (6 per contact) [N] (<= 0: all hold).
        """

class LawParams:
    """
    A control law: its name (the core's registry: paper, consistent, setpoint), the gains Kp, Kd (k x k), the damping, the rank tolerance, the motors' and the passive joints' coordinates, and the coordinates the legs share (a floating base's).
    """

    def __init__(self, name: str, Kp: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Kd: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], damping: float, rtol: float, active: Sequence[int], passive: Sequence[int], hub: Sequence[int] = []) -> None: ...

    @property
    def name(self) -> str: ...

    @property
    def Kp(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @property
    def Kd(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @property
    def damping(self) -> float: ...

    @property
    def rtol(self) -> float: ...

    @property
    def active(self) -> list[int]: ...

    @property
    def passive(self) -> list[int]: ...

    @property
    def hub(self) -> list[int]:
        """
        The coordinates the legs share (a floating base's): the null space's route through them.
        """

class EstimatorParams:
    """
    The passive-joint estimator (28): K_w = W^T K W (r x r), whether its feedback applies, and its jump monitor (threshold [rad], forgetting time [s]).
    """

    def __init__(self, Kw: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], dynamic: bool, jump_threshold: float, jump_time: float) -> None: ...

    @property
    def Kw(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @property
    def dynamic(self) -> bool: ...

    @property
    def jump_threshold(self) -> float: ...

    @property
    def jump_time(self) -> float: ...

class Target:
    """
    A desired task motion the core evaluates (law.hpp): kind 0 explicit values, 1 a sine, 2 a table of rows [x_d, xd_dot, xdd_d], 3 piecewise polynomials. Called with t [s], it gives (x_d, xd_dot, xdd_d) as the controller evaluates them.
    """

    def __init__(self, kind: int, p0: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], p1: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], p2: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], p3: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], table: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], t0: float, h: float) -> None: ...

    @property
    def kind(self) -> int: ...

    @property
    def p0(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def p1(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def p2(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def p3(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

    @property
    def table(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]: ...

    @property
    def t0(self) -> float: ...

    @property
    def h(self) -> float: ...

    def __call__(self, t: float) -> tuple: ...

class ControlOutput:
    """
    One control step: the motor torque sent [N m], the law's values and the status.

    From ``update`` and ``torque`` the arrays are read-only views on the controller's buffers:
    valid until the controller's next call of the same entry point, which overwrites them.
    ``copy()`` keeps a step (or ``.copy()`` one array).
    """

    def __init__(self, tau_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau_par: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau_perp: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], x: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], x_d: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], phi: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdd: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], assumption1_margin: float, actuation_margin: float, task_margin: float, near_singular: bool = False, estimator_jump: bool = False) -> None: ...

    @property
    def tau_a(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """
        The motor torque sent [N m]: finite, within the limits when limits are set.
        """

    @property
    def contact_wrench(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """
        The wrench each contact receives under the torque sent, as the model plans it: 6 per contact, force [N] and moment about the sole's centre [N m] in the contact's axes (empty without contacts).
        """

    @property
    def tau_par(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """The tangential torque P tau (N) [N m]."""

    @property
    def tau_perp(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """[tau_a; 0] - tau_par of the torque sent (N) [N m], eqs. (8)-(9)."""

    @property
    def tau_min_norm(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """
        The minimum-norm motor torque (15) of the law's demand [N m], before limits and friction.
        """

    @property
    def x(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """The task value."""

    @property
    def x_d(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """The desired task value."""

    @property
    def q(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """The configuration the law used [rad] (the estimate, from ``update``)."""

    @property
    def qdot(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """The velocity the law used [rad/s]."""

    @property
    def phi(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """The closure residual at q [m, rad]."""

    @property
    def qdd(self) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), writable=False)]:
        """
        The joint acceleration the law commands [rad/s^2] (zero for the set-point law).
        """

    @property
    def assumption1_margin(self) -> float:
        """sigma_min(A_p)."""

    @property
    def actuation_margin(self) -> float:
        """sigma_min(Z_a)."""

    @property
    def task_margin(self) -> float:
        """sigma_min(Lambda P)."""

    @property
    def near_singular(self) -> bool:
        """
        A margin, or the product of the actuation and task margins, is below the controller's singular_margin.
        """

    @property
    def runaway(self) -> bool:
        """
        The commanded acceleration alone would move a joint by more than 0.1 rad (or m) within one control period: a torque out of proportion.
        """

    @property
    def estimator_jump(self) -> bool:
        """The passive-joint estimate has jumped since the last reset."""

    @property
    def restarted(self) -> bool:
        """
        The estimator restarted from its estimate at this step, after a gap longer than max_gap.
        """

    @property
    def status(self) -> str:
        """
        The step's status: "invalid" first, then "estimator-jump", "near-singular", then the allocation's.
        """

    @property
    def allocation(self) -> object:
        """
        The allocation's result (its own status, error and limit ratio); None for a baseline torque form.
        """

    def copy(self) -> ControlOutput:
        """A step of its own, not overwritten by the controller's next call."""

    def __repr__(self) -> str: ...

class Controller:
    """
    The compiled step of a controller: its law, estimator, target and actuation.
    """

    def __init__(self, evaluator: Evaluator, task_start: int, task_stop: int) -> None: ...

    def set_law(self, law: LawParams) -> None: ...

    def set_estimator(self, estimator: EstimatorParams) -> None: ...

    def set_singular_margin(self, margin: float) -> None: ...

    def set_allocation(self, settings: AllocationSettings, n: int) -> None: ...

    def set_singular_cap(self, cap: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> None: ...

    def set_period(self, period: float) -> None:
        """The control period T [s] of the runaway rule (0: none)."""

    def set_drives(self, offset: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], viscous: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], coulomb: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], velocity: float) -> None:
        """
        The encoders' offsets [rad] and the motors' friction (empty vectors: none).
        """

    def set_target(self, target: Target) -> None: ...

    def set_contacts(self, contacts: ContactSet) -> None:
        """The contacts whose conditions every step's allocation keeps."""

    def compensate(self, tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]:
        """tau + the drives' friction at qdot_a [N m], clipped to the limit."""

    def reset(self, q_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qhat_p: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> None:
        """
        Start an episode from the reading q_a [rad] and the passive estimate qhat_p [rad].
        """

    def set_state(self, qhat: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], feedforward: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], monitor: float, jumped: bool, started: bool, t: float) -> None: ...

    @property
    def state(self) -> tuple:
        """
        (q_hat [rad], the feedforward [rad/s], the jump monitor [rad], jumped), copied.
        """

    @property
    def started(self) -> bool: ...

    @property
    def time(self) -> float:
        """The last sample's time [s]."""

    @property
    def restarts(self) -> int: ...

    @property
    def max_gap(self) -> float: ...

    @max_gap.setter
    def max_gap(self, arg: float, /) -> None: ...

    @overload
    def update(self, t: float, q_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)]) -> ControlOutput:
        """
        One step toward the controller's compiled target: the clock, the estimator, the law, the command.
        """

    @overload
    def update(self, t: float, q_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], x_d: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], xd_dot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], xdd_d: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)]) -> ControlOutput:
        """
        One step toward this instant's desired values (of a trajectory computed by the caller).
        """

    @overload
    def torque(self, t: float, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], manifold_tolerance: float, jumped: bool = False) -> ControlOutput:
        """The step from a full state, no estimator (its own buffers)."""

    @overload
    def torque(self, t: float, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], manifold_tolerance: float, jumped: bool, x_d: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], xd_dot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)], xdd_d: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C', device='cpu', writable=False)]) -> ControlOutput: ...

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

class Plant:
    def __init__(self, evaluator: Evaluator, active: Sequence[int], alpha: float, beta: float, rtol: float, h: float, substeps: int) -> None: ...

    def period(self, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]) -> Annotated[NDArray[numpy.float64], dict(shape=(None,))]: ...

    def set_friction(self, viscous: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], coulomb: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], coulomb_velocity: float) -> None: ...

def simulate(plant: Plant, controller: Controller, q: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qhat: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], feedforward: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], monitor: float, jumped: bool, dt: float, divergence2: float, log: tuple) -> tuple: ...

def control_step(M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], h: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], g: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Adot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], L: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Ldot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], x: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], xd: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], vd: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], ad: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], law: LawParams) -> tuple: ...

def estimator_step(A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], phi: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], Kw: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], dt: float, qdot_a: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], active: Sequence[int], passive: Sequence[int], correct: bool, rtol: float, hub: Sequence[int] = []) -> tuple: ...

def jump_monitor(monitor: float, jumped: bool, step: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], dt: float, threshold: float, time: float, residual: float) -> tuple: ...

def constrained_qdd(M: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], h: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], tau: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], A: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')], Adot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], phi: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], qdot: Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')], alpha: float, beta: float, rtol: float) -> Annotated[NDArray[numpy.float64], dict(shape=(None,), order='C')]: ...

def column_blocks(B: Annotated[NDArray[numpy.float64], dict(shape=(None, None), order='F')]) -> tuple:
    """
    The independent blocks of B's columns, as the law reads them (A_p's: the legs): (columns, rows) per block, by first column; a row of zeros is in none.
    """

def near_singular(assumption1: float, actuation: float, task: float, margin: float) -> bool:
    """
    Whether a step with these margins has left the law's domain (projctl/tolerance.hpp).
    """
