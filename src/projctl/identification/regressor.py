r"""The closed chain's torque regressor and its base parameters.

The tree's inverse dynamics is linear in the standard inertial parameters pi (ten per body,
Pinocchio's order m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz, the inertia about
the joint frame's origin [kg], [kg m], [kg m^2]):

    M(q) qdd + h(q, qdot) = Y(q, qdot, qdd) pi         (pinocchio.computeJointTorqueRegressor).

The closed chain adds the constraint forces, M qdd + h = S^T tau_a + A^T lambda. With U an
orthonormal basis of null(A) (the velocities that keep the loops closed), U^T A^T = 0 removes
lambda, and with W = U (S U)^+ (N x n),

    Pi tau_a = W^T Y pi,        Pi = W^T S^T = (S U)(S U)^+,

where Pi is the orthogonal projector onto the range of S U in motor space: the part of the
motor torques that does work on the motion (its complement, null((S U)^T), is the internal
torques of a redundantly actuated chain, which no motion reveals). For n = d, Pi = I and
tau_a = W^T Y pi is the classical parallel-robot model (Briot and Gautier's IDIM), W = dq/dq_a.
Motor friction adds Pi (b qdot_a + c tanh(qdot_a / v_s)), linear in b and c.

Base parameters: the columns of the stacked regressor over many random consistent states are
dependent (parameters that do not act, or act only in combination). QR with column pivoting
gives the rank r and r independent columns Y_1; the others are Y_2 = Y_1 beta, so that
Y pi = Y_1 (pi_1 + beta pi_2): the base parameters pi_b = pi_1 + beta pi_2 = K pi are what
data can determine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..core.tolerance import pinv as tolerance_pinv
from ..core.tolerance import rank as tolerance_rank
from ..errors import AssemblyError, IdentificationError
from ..model.mechanism import Mechanism

PARAMETERS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
"""The ten standard parameters of a body, in Pinocchio's order."""
UNITS = ("kg", "kg m", "kg m", "kg m", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2")
ZERO_COLUMN = 1e-10
"""A regressor column below this fraction of the largest column's norm is zero: its parameter
acts on no consistent motion (rounding leaves ~1e-16 there)."""
BASE_RTOL = 1e-9
"""The rank tolerance of the base parameters' QR (relative to the largest |R_ii|)."""


def standard_names(mech: Mechanism) -> list[str]:
    """One name per standard parameter: "<joint>.<parameter>" (the body the joint carries)."""
    return [f"{mech.model.names[j]}.{p}" for j in range(1, mech.model.njoints) for p in PARAMETERS]


def standard_parameters(mech: Mechanism) -> np.ndarray:
    """pi of the mechanism's model: ten per body, Pinocchio's order."""
    return np.concatenate([mech.model.inertias[j].toDynamicParameters() for j in range(1, mech.model.njoints)])


def null_space(A: np.ndarray, N: int, rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """(U, A^+) from one SVD of A (r x N), by the rank rule (:mod:`projctl.core.tolerance`):
    an orthonormal basis of null(A) (N x d) and the pseudo-inverse of A."""
    if A.shape[0] == 0:
        return np.eye(N), np.zeros((N, 0))
    u, s, vt = np.linalg.svd(A)
    k = tolerance_rank(s, rtol)
    return vt[k:].T, (vt[:k].T / s[:k]) @ u[:, :k].T


def drift_acceleration(mech: Mechanism, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """c = -A^+ Adot qdot [rad/s^2]: the acceleration that keeps the loops closed at (q, qdot)
    with no tangential part; every consistent acceleration is c plus one of null(A)."""
    st = mech.evaluate(q, qdot, tasks=False)
    if not st.A.shape[0]:
        return np.zeros(mech.N)
    return -null_space(st.A, mech.N, mech.rtol)[1] @ st.Adot_qdot


@dataclass
class ChainRows:
    """The closed chain's regressor at one state: Pi tau_a = Y_a pi (+ friction).

    Attributes:
        Y: n x 10 nb, W^T Y(q, qdot, qdd).
        Pi: n x n, the projector (S U)(S U)^+.
        q, qdot, qdd: the consistent state (full coordinates).
    """

    Y: np.ndarray
    Pi: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qdd: np.ndarray


class ChainRegressor:
    """Rows of the closed chain's regressor at states given by the motors alone.

    ``rows(q_a, qdot_a, qdd_a)`` closes the loops at the motor readings (:meth:`closest`,
    from the previous state: a trajectory is followed continuously), makes the velocity and acceleration consistent
    (qdot = W qdot_a, qdd = W (qdd_a - S c) + c with c = -A^+ Adot qdot, the motion
    whose motor part is closest to the given one) and returns the :class:`ChainRows`.
    """

    def __init__(self, mech: Mechanism) -> None:
        self.mech = mech
        self.data = mech.model.createData()
        self.guess = mech.home.copy()
        n, N = mech.n, mech.N
        self.S = np.zeros((n, N))
        self.S[np.arange(n), mech.active] = 1.0

    def weights(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W, Pi) at q: W = U (S U)^+ (N x n) and Pi = (S U)(S U)^+ (n x n)."""
        mech = self.mech
        U, _ = null_space(mech.constraints(q)[1], mech.N, mech.rtol)
        SU = self.S @ U
        SU_pinv = tolerance_pinv(SU, mech.rtol)
        return U @ SU_pinv, SU @ SU_pinv

    def at(self, q: np.ndarray, qdot: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """W^T Y (n x 10 nb) at a consistent full state, and Pi: (Y_a, Pi)."""
        W, Pi = self.weights(q)
        return W.T @ pin.computeJointTorqueRegressor(self.mech.model, self.data, q, qdot, qdd), Pi

    def closest(self, q_a: np.ndarray, iters: int = 30) -> np.ndarray:
        """The closed configuration whose motor coordinates are closest to ``q_a`` (least
        squares where redundant readings disagree), on the branch of the previous one: Newton
        on the optimality conditions of min ||S q - q_a||^2 s.t. phi(q) = 0,

            [S^T S  A^T] [dq    ]   [-S^T (S q - q_a)]
            [A      0  ] [lambda] = [-phi            ],

        nonsingular where A_p has full column rank (Assumption 1)."""
        mech = self.mech
        q = self.guess.copy()
        q[mech.active] = q_a
        N, r = mech.N, mech.r
        StS = self.S.T @ self.S
        K = np.zeros((N + r, N + r))
        K[:N, :N] = StS
        for _ in range(iters):
            phi, A = mech.constraints(q)
            K[:N, N:] = A.T
            K[N:, :N] = A
            rhs = np.concatenate([-self.S.T @ (q[mech.active] - q_a), -phi])
            dq = np.linalg.lstsq(K, rhs, rcond=None)[0][:N]
            q = q + dq
            if float(np.linalg.norm(dq)) < 1e-13:
                break
        phi = mech.phi(q) if r else np.zeros(0)
        if phi.size and float(np.linalg.norm(phi)) > 1e-9:
            raise AssemblyError(f"{mech.name!r} cannot be assembled near the motor readings "
                                f"{np.round(q_a, 6).tolist()} (||phi|| = {np.linalg.norm(phi):.3g})")
        return q

    def rows(self, q_a: np.ndarray, qdot_a: np.ndarray, qdd_a: np.ndarray) -> ChainRows:
        mech = self.mech
        q = self.closest(q_a)
        self.guess = q
        W, Pi = self.weights(q)
        qdot = W @ qdot_a
        c = drift_acceleration(mech, q, qdot)
        qdd = W @ (qdd_a - c[mech.active]) + c
        Y = pin.computeJointTorqueRegressor(mech.model, self.data, q, qdot, qdd)
        return ChainRows(W.T @ Y, Pi, q, qdot, qdd)


    def rows_at(self, coords: tuple[int, ...], x: np.ndarray, v: np.ndarray, acc: np.ndarray,
                iters: int = 50) -> tuple[ChainRows, float]:
        """The rows at the state whose independent coordinates ``coords`` (d of them) have
        position x, velocity v and acceleration acc; and its margin: the smaller of the
        Assumption 1 margin and sigma_min of the coordinates' rows of Z (how well they
        determine the motion: a joint task's margin). The other
        coordinates close the loops (Newton from the previous state); qdot = Z Z_I^-1 v,
        qdd = Z Z_I^-1 (acc - c_I) + c with c = -A^+ Adot qdot."""
        mech = self.mech
        idx = list(coords)
        free = np.setdiff1d(np.arange(mech.N), idx)
        q = self.guess.copy()
        q[idx] = x
        for _ in range(iters):
            phi, A = mech.constraints(q)
            if phi.size == 0 or float(np.linalg.norm(phi)) < 1e-13:
                break
            q[free] -= np.linalg.lstsq(A[:, free], phi, rcond=None)[0]
        if mech.r and float(np.linalg.norm(mech.phi(q))) > 1e-8:
            raise AssemblyError(f"{mech.name!r} cannot be assembled at {dict(zip(idx, np.round(x, 4)))}")
        self.guess = q
        proj = mech.projection(q)
        ZI = proj.Z[idx]
        G = proj.Z @ np.linalg.solve(ZI, np.eye(len(idx)))
        qdot = G @ v
        c = drift_acceleration(mech, q, qdot)
        qdd = G @ (acc - c[idx]) + c
        Ya, Pi = self.at(q, qdot, qdd)
        margin = min(float(proj.assumption1_margin), float(np.linalg.svd(ZI, compute_uv=False)[-1]))
        return ChainRows(Ya, Pi, q, qdot, qdd), margin


@dataclass
class BaseParameters:
    """The base parameters of a closed chain (see the module docstring).

    Attributes:
        independent: indices (into the standard parameters) of pi_1, sorted.
        dependent: indices of pi_2.
        beta: r x (p - r), Y_2 = Y_1 beta.
        names: the standard parameters' names.
    """

    independent: np.ndarray
    dependent: np.ndarray
    beta: np.ndarray
    names: list[str]

    @property
    def rank(self) -> int:
        return int(self.independent.size)

    @property
    def K(self) -> np.ndarray:
        """r x p: pi_b = K pi."""
        K = np.zeros((self.rank, len(self.names)))
        K[np.arange(self.rank), self.independent] = 1.0
        K[:, self.dependent] = self.beta
        return K

    def of(self, pi: np.ndarray) -> np.ndarray:
        """The base parameters of standard parameters pi."""
        return pi[self.independent] + self.beta @ pi[self.dependent]

    def expressions(self, digits: int = 4, threshold: float = 1e-10) -> list[str]:
        """Each base parameter in the standard ones, e.g. "q2.mx + 0.3 q3.m"."""
        out = []
        for i, k in enumerate(self.independent):
            terms = [self.names[k]]
            for j, c in zip(self.dependent, self.beta[i]):
                if abs(c) > threshold:
                    terms.append(f"{'+' if c > 0 else '-'} {abs(c):.{digits}g} {self.names[j]}")
            out.append(" ".join(terms))
        return out

    def unidentifiable(self) -> list[str]:
        """The standard parameters that act on no motion at all (zero columns): never identifiable."""
        return [self.names[j] for j, col in zip(self.dependent, self.beta.T) if not np.any(col)]


def random_configurations(mech: Mechanism, count: int, rng: np.random.Generator, spread: float = 0.5,
                          margin: float = 0.0) -> list[np.ndarray]:
    """Up to ``count`` random consistent configurations around home (a tangent move of at most
    ``spread`` per direction, projected back onto the loops) where Assumption 1 holds with an
    Assumption 1 margin of at least ``margin``; fewer where 20 tries a configuration do not
    find them."""
    out: list[np.ndarray] = []
    Z = mech.projection(mech.home).Z
    for _ in range(20 * count):
        if len(out) == count:
            break
        try:
            q = mech.project(mech.home + Z @ rng.uniform(-spread, spread, Z.shape[1])).q
        except AssemblyError:
            continue
        p = mech.projection(q)
        if p.assumption1 and p.assumption1_margin >= margin:
            out.append(q)
    return out


def random_states(mech: Mechanism, count: int, seed: int = 0, spread: float = 0.5):
    """``count`` random consistent states (q, qdot, qdd) around home
    (:func:`random_configurations`), qdot and qdd drawn in the tangent space (seeded)."""
    rng = np.random.default_rng(seed)
    out = []
    for q in random_configurations(mech, count, rng, spread):
        p = mech.projection(q)
        qdot = p.Z @ rng.normal(0.0, 1.0, p.d)
        out.append((q, qdot, p.Z @ rng.normal(0.0, 3.0, p.d) + drift_acceleration(mech, q, qdot)))
    if len(out) < count:
        raise IdentificationError(f"only {len(out)} of {count} random states of {mech.name!r} could be assembled "
                                  "around its home: check that the home is an assembled, non-singular pose")
    return out


def base_parameters(mech: Mechanism, samples: int = 60, seed: int = 0,
                    independent: np.ndarray | None = None) -> BaseParameters:
    """The base parameters of ``mech``: QR with column pivoting of its closed-chain regressor
    stacked over ``samples`` random consistent states.

    ``independent``: the independent standard parameters, as chosen on another model of the
    same robot (its nominal model). A calibrated model's geometry is the nominal one moved by
    tolerances, which can give a combination that the nominal geometry cancels exactly (say,
    a planar mechanism's out-of-plane terms) an effect of 1e-3 of the others: too small for any
    data to see, large enough for a rank decision to keep it. With the nominal choice, only
    beta (the least-squares coefficients Y_2 ~ Y_1 beta) is taken from this model."""
    reg = ChainRegressor(mech)
    Y = np.vstack([reg.at(q, qd, qdd)[0] for q, qd, qdd in random_states(mech, samples, seed)])
    names = standard_names(mech)
    if independent is not None:
        independent = np.sort(np.asarray(independent, dtype=int))
        dependent = np.setdiff1d(np.arange(Y.shape[1]), independent)
        beta = np.linalg.lstsq(Y[:, independent], Y[:, dependent], rcond=None)[0]
        beta[np.abs(beta) < 1e-10 * max(1.0, float(np.abs(beta).max(initial=0.0)))] = 0.0
        return BaseParameters(independent, dependent, beta, names)
    scale = np.linalg.norm(Y, axis=0)
    live = scale > ZERO_COLUMN * float(scale.max(initial=0.0))  # (a parameter that acts on no motion)
    Ys = np.where(live, Y / np.where(live, scale, 1.0), 0.0)
    _, R, piv = scipy.linalg.qr(Ys, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    r = int(np.sum(diag > BASE_RTOL * diag[0])) if diag.size and diag[0] > 0 else 0
    independent = np.sort(piv[:r])
    dependent = np.setdiff1d(np.arange(Y.shape[1]), independent)
    beta = np.linalg.lstsq(Y[:, independent], Y[:, dependent], rcond=None)[0] if r else np.zeros((0, dependent.size))
    beta[np.abs(beta) < 1e-10 * max(1.0, float(np.abs(beta).max(initial=0.0)))] = 0.0
    return BaseParameters(independent, dependent, beta, names)
