r"""Kinematic calibration of a closed chain from encoder readings and task-frame measurements.

The data: at K instants, the motor encoders' readings y_k (n) and an external measurement
x_k of a frame (its position [m], and optionally its rotation vector [rad]: a laser tracker,
a camera), with known noise levels. The unknowns: the geometric parameters theta (the
placements of :mod:`.geometry`, six per placement), the encoder offsets o (n; reading =
q_a + o), and the configuration q_k of each instant, which must close the loops.

The estimate minimizes, over theta, o and the q_k on the constraint manifolds
phi(q_k; theta) = 0,

    sum_k || (S q_k + o - y_k) / sigma_enc ||^2 + || (x(q_k; theta) - x_k) / sigma_x ||^2,

(a total least squares: the encoders are measurements too, which also calibrates the
redundant motors of an over-actuated chain). It is solved by Levenberg-Marquardt on the
manifold, each pose's configuration eliminated from each step (its own small least
squares, the parameters' step from the Schur complement):
each q_k moves in the tangent space, q_k + U_k dz_k, U_k an orthonormal basis of null(A(q_k))
(A over the original coordinates), plus the minimum-norm correction dq_k/dtheta =
-A^+ dphi/dtheta, and is projected back onto phi = 0 after each step. Every derivative is a
column of Pinocchio's frame Jacobians of the calibration model (:mod:`.geometry`).

A parameter whose closure error no motion of the chain can absorb (the part of dphi/dtheta
outside the range of A, as the tilt of one axis of a planar loop closed in 6-d) would change
the chain's mobility; it keeps its nominal value.

Identifiability: the Jacobian of the residuals in (theta, o), its columns taken orthogonal to
those of the configurations (what the encoders and the loops already explain) and scaled to
a common unit (translations [m], rotations and offsets times the mechanism's size [m]), is
examined column by column, encoder offsets first: a parameter whose column adds less than
:data:`IDENTIFIABLE_RTOL` of the largest column norm to those kept is not identifiable from
these data and keeps its nominal value. Its singular values show which combinations the data
determine. The identifiable parameters are estimated with a Gaussian prior at the nominal
geometry (:class:`GeometryPrior`, the CAD tolerances): what the poses determine poorly stays
near nominal rather than absorbing their noise. The standard deviations come from the
measurement noise and the prior: Cov = (J^T J + W_prior^2)^-1 of the residuals weighted by
1/sigma.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import AssemblyError, IdentificationError, InputError
from ..model.frames import FrameTask
from ..model.mechanism import Mechanism
from .data import PoseData
from .geometry import AXES, CalibrationModel, bake, calibration_model
from .regressor import null_space

IDENTIFIABLE_RTOL = 1e-4
"""A parameter is identifiable when its scaled, configuration-orthogonal column adds at least
this fraction of the largest column norm to the span of the columns kept before it."""

MOBILITY_RTOL = 1e-6
"""A placement parameter whose closure derivative leaves more than this fraction outside the
range of A (at some pose) would change the mobility of the chain; it is not estimated."""


@dataclass
class KinematicCalibration:
    """The result of :func:`calibrate`.

    Attributes:
        names: every geometric parameter ("joint q2: x", ...) then every offset ("offset q1").
        nominal, value, sigma: their nominal value, estimate and standard deviation ([m] for
            x, y, z; [rad] for rx, ry, rz and the offsets); sigma is nan where not identified.
        identified: which parameters the data determine (the others keep their nominal value).
        singular_values: of the scaled identification Jacobian (configurations projected out) [1].
        unidentifiable: each combination the data do not determine, as its largest coefficients.
        rms_before, rms_after: the measurement residual rms at the nominal model and after [m] (and [rad]).
        iterations, converged: of Gauss-Newton.
        mechanism: the calibrated mechanism (placements baked in, encoder offsets set).
        configurations: the estimated q_k of the calibrated mechanism.
    """

    names: list[str]
    nominal: np.ndarray
    value: np.ndarray
    sigma: np.ndarray
    identified: np.ndarray
    singular_values: np.ndarray
    unidentifiable: list[list[tuple[str, float]]]
    rms_before: float
    rms_after: float
    iterations: int
    converged: bool
    mechanism: Mechanism = field(repr=False)
    configurations: np.ndarray = field(repr=False)

    @property
    def offsets(self) -> np.ndarray:
        """The identified encoder offsets [rad], one per motor."""
        n = self.mechanism.n
        return self.value[-n:].copy()

    def table(self) -> list[dict[str, object]]:
        """One row per identified parameter: name, nominal, identified, sigma, unit."""
        rows = []
        for i in np.flatnonzero(self.identified):
            unit = "m" if self.names[i].endswith((": x", ": y", ": z")) else "rad"
            rows.append({"parameter": self.names[i], "nominal": float(self.nominal[i]),
                         "identified": float(self.value[i]), "sigma": float(self.sigma[i]), "unit": unit})
        return rows


def _size(mech: Mechanism) -> float:
    """A characteristic length of the mechanism [m]: the largest joint distance from the base at home."""
    import pinocchio as pin

    data = mech.model.createData()
    pin.forwardKinematics(mech.model, data, mech.home)
    size = max((float(np.linalg.norm(data.oMi[j].translation)) for j in range(1, mech.model.njoints)), default=0.0)
    return size if size > 1e-3 else 1.0


class _Problem:
    """The residuals and Jacobians of the calibration at the current estimate."""

    def __init__(self, mech: Mechanism, cal: CalibrationModel, poses: PoseData, offsets0: np.ndarray,
                 extra: np.ndarray | None = None) -> None:
        self.mech, self.cal, self.poses = mech, cal, poses
        self.cm = cal.mechanism
        self.r = self.cm.r
        self.c = poses.values.shape[1]
        self.weights_x = np.concatenate([np.full(len(poses.translation), 1.0 / poses.noise),
                                         np.full(len(poses.rotation), 1.0 / poses.rotation_noise)])
        self.w_enc = 1.0 / poses.encoder_noise
        self.offsets0 = offsets0
        self.values = np.vstack([poses.values, np.full((0 if extra is None else extra.shape[0], self.c), np.nan)])
        self.readings = poses.readings if extra is None else np.vstack([poses.readings, extra])
        self.measured = np.all(np.isfinite(self.values), axis=1)  # (readings-only samples: no measurement rows)

    def project(self, q: np.ndarray, theta: np.ndarray, iters: int = 30) -> np.ndarray:
        """The nearest configuration (minimum-norm Newton over the original coordinates) with phi = 0."""
        cal, cm = self.cal, self.cm
        for _ in range(iters):
            phi, A = cm.constraints(cal.configuration(q, theta))
            if phi.size == 0 or float(np.linalg.norm(phi)) < 1e-13:
                return q
            step = np.linalg.lstsq(A[:, cal.original], phi, rcond=None)[0]
            q = q - step
        phi = cm.phi(cal.configuration(q, theta))
        if float(np.linalg.norm(phi)) > 1e-8:
            raise AssemblyError(f"a measured configuration of {self.mech.name!r} cannot close its loops "
                                f"(||phi|| = {np.linalg.norm(phi):.3g}); the readings may be outside the workspace")
        return q

    def linearize(self, qs: list[np.ndarray], theta: np.ndarray, offsets: np.ndarray):
        """Residuals (weighted) and the blocks of their Jacobian: per pose (rows, U_k), and the
        dense Jacobian in (z_1..z_K, theta, offsets)."""
        cal, cm, mech = self.cal, self.cm, self.mech
        K, n, N = len(qs), mech.n, mech.N
        rows_per = n + self.c
        res = np.zeros(K * rows_per)
        bases, corrections = [], []
        J_theta = np.zeros((K * rows_per, cal.virtual.size))
        J_off = np.zeros((K * rows_per, n))
        z_blocks = []
        S = np.zeros((n, N))
        S[np.arange(n), mech.active] = 1.0
        self.leak = np.zeros(cal.virtual.size)
        for k, q in enumerate(qs):
            qc = cal.configuration(q, theta)
            val, jac = cm.evaluator.maps(qc, True, True)
            A = jac[: self.r]
            U, Ap = null_space(A[:, cal.original], N, mech.rtol)
            dq_dtheta = -Ap @ A[:, cal.virtual] if self.r else np.zeros((N, cal.virtual.size))
            if self.r:  # the part of dphi/dtheta no motion of the chain can absorb
                At = A[:, cal.virtual]
                out = At + A[:, cal.original] @ dq_dtheta
                self.leak = np.maximum(self.leak, np.linalg.norm(out, axis=0) / np.maximum(
                    np.linalg.norm(At, axis=0), 1e-300) * (np.linalg.norm(At, axis=0) > 0))
            L = jac[self.r :]
            sl = slice(k * rows_per, (k + 1) * rows_per)
            enc = q[mech.active] + offsets - self.readings[k]
            wx = self.weights_x * float(self.measured[k])
            meas = self.measured_error(val[self.r :], k) if self.measured[k] else np.zeros(self.c)
            res[sl] = np.concatenate([self.w_enc * enc, wx * meas])
            Jz = np.vstack([self.w_enc * (S @ U), wx[:, None] * (L[:, cal.original] @ U)])
            Jt = np.vstack([self.w_enc * (S @ dq_dtheta),
                            wx[:, None] * (L[:, cal.virtual] + L[:, cal.original] @ dq_dtheta)])
            J_theta[sl] = Jt
            J_off[sl][:n] = self.w_enc * np.eye(n)
            z_blocks.append(Jz)
            bases.append(U)
            corrections.append(dq_dtheta)
        return res, z_blocks, np.hstack([J_theta, J_off]), bases, corrections

    def eliminate(self, res: np.ndarray, z_blocks: list[np.ndarray], J_p: np.ndarray):
        """The configurations eliminated pose by pose: (Q_k^perp r_k, Q_k^perp J_p,k) stacked,
        Q_k^perp the projector onto the complement of the range of pose k's J_z, and the
        per-pose pseudo-inverses of J_z, for the back-substitution dz_k = -J_z,k^+ (r_k + J_p,k dp)."""
        rows = self.mech.n + self.c
        R, A, pinvs = np.empty_like(res), np.empty_like(J_p), []
        for k, Jz in enumerate(z_blocks):
            sl = slice(k * rows, (k + 1) * rows)
            Q = np.linalg.qr(Jz)[0] if Jz.shape[1] else np.zeros((rows, 0))
            R[sl] = res[sl] - Q @ (Q.T @ res[sl])
            A[sl] = J_p[sl] - Q @ (Q.T @ J_p[sl])
            pinvs.append(np.linalg.pinv(Jz))
        return R, A, pinvs

    def measured_error(self, x: np.ndarray, k: int) -> np.ndarray:
        err = x - self.values[k]
        nt = len(self.poses.translation)
        if len(self.poses.rotation):  # rotation vectors: the difference wrapped onto (-pi, pi]
            err[nt:] = np.arctan2(np.sin(err[nt:]), np.cos(err[nt:]))
        return err


def measured_task(mech: Mechanism, frame: str, translation: tuple[int, ...], rotation: tuple[int, ...]) -> FrameTask:
    """The frame map of a measurement: the world position components of ``frame`` [m] and
    the components of its rotation vector log3(R) [rad]."""
    if not mech.model.existFrame(frame):
        raise InputError(f"poses frame must be a frame of {mech.name!r}, got {frame!r}; its frames are "
                         f"{[f.name for f in mech.model.frames][1:]}")
    return FrameTask(frame, None, translation=translation, rotation=rotation, name="measured")


def _select(J: np.ndarray, scale: np.ndarray, order: np.ndarray) -> np.ndarray:
    """The identifiable columns of J (scaled by ``scale``), taken greedily in ``order``."""
    Js = J * scale
    norms = np.linalg.norm(Js, axis=0)
    ref = float(norms.max()) if norms.size else 0.0
    keep = np.zeros(J.shape[1], dtype=bool)
    if ref == 0.0:
        return keep
    basis = np.zeros((J.shape[0], 0))
    for i in order:
        v = Js[:, i] - basis @ (basis.T @ Js[:, i])
        v = v - basis @ (basis.T @ v)  # twice is enough
        nv = float(np.linalg.norm(v))
        if nv > IDENTIFIABLE_RTOL * ref:
            keep[i] = True
            basis = np.hstack([basis, (v / nv)[:, None]])
    return keep


@dataclass(frozen=True)
class GeometryPrior:
    """What is known of the geometry before measuring: the nominal model's tolerances, as
    standard deviations of a Gaussian prior centred on it (a maximum a posteriori estimate).
    A parameter the poses determine well moves freely; one they determine poorly stays near
    its nominal value instead of taking the noise (Tikhonov regularization).

    Attributes:
        translation: [m] of a placement's translation (a CAD tolerance: 1 mm).
        rotation: [rad] of a placement's rotation (10 mrad, about 0.6 deg).
        offset: [rad] of an encoder offset (0.1 rad: offsets are often far off).
    """

    translation: float = 1e-3
    rotation: float = 1e-2
    offset: float = 0.1

    def sigma(self, names: list[str]) -> np.ndarray:
        return np.array([self.offset if nm.startswith("offset ") else
                         self.translation if nm.endswith((": x", ": y", ": z")) else self.rotation for nm in names])


def calibrate(mech: Mechanism, poses: PoseData, offsets: bool = True, max_iter: int = 30,
              tol: float = 1e-12, readings: np.ndarray | None = None,
              prior: GeometryPrior | None = GeometryPrior()) -> KinematicCalibration:
    """Calibrate the geometry and the encoder offsets of ``mech`` from ``poses``.

    Args:
        mech: the nominal mechanism (its ``encoder_offset``, if any, is the starting value).
        poses: encoder readings and measurements of a frame (:class:`.data.PoseData`).
        offsets: estimate the encoder offsets.
        max_iter, tol: Gauss-Newton's iteration limit and its step tolerance (relative).
        readings: more encoder readings (k x n) without a measurement, e.g. samples of the
            excitation log. Where the motors are redundant (n > d) the loops make their
            readings agree, which calibrates what only the loops see (the lengths of the
            links no tracker sees, the offsets of the redundant motors); for n = d they add nothing.
        prior: the nominal geometry's tolerances (:class:`GeometryPrior`), or None for plain
            least squares (which recovers noise-free data exactly).

    Raises:
        IdentificationError: no parameter can be identified from these poses.
        InputError: the poses do not fit the mechanism (their size, frame or components).
    """
    poses.check(mech)
    measured = measured_task(mech, poses.frame, poses.translation, poses.rotation)
    cal = calibration_model(mech, measured)
    n = mech.n
    off0 = np.zeros(n) if mech.encoder_offset is None else mech.encoder_offset.copy()
    if readings is not None:
        readings = np.asarray(readings, dtype=float)
        if readings.ndim != 2 or readings.shape[1] != n or not np.all(np.isfinite(readings)):
            raise InputError(f"readings must be a finite k x {n} array of encoder readings, got shape "
                             f"{readings.shape}")
    prob = _Problem(mech, cal, poses, off0, readings)
    theta = np.zeros(cal.virtual.size)
    off = off0.copy()
    qs = []
    guess = mech.home.copy()
    for k in range(prob.readings.shape[0]):
        q = guess.copy()
        q[mech.active] = prob.readings[k] - off
        try:
            q = mech.assemble(q[mech.active], guess=guess, max_residual=1e-3).q
        except AssemblyError:
            pass  # inconsistent redundant readings: the projection below takes the nearest
        q = prob.project(q, theta)
        qs.append(q)
        guess = q
    res, z_blocks, J_p, bases, corr = prob.linearize(qs, theta, off)
    rms_before = _rms(res, prob)
    # identifiability: the parameters' columns orthogonal to the configurations'
    _, Jp_perp, _ = prob.eliminate(res, z_blocks, J_p)
    size = _size(mech)
    scale = np.array([1.0 if a in ("x", "y", "z") else size for _ in cal.groups for a in AXES] + [size] * n)
    names = cal.parameter_names + [f"offset {nm}" for nm in mech.active_names]
    p = len(names)
    order = np.concatenate([np.arange(p - n, p), np.arange(p - n)]) if offsets else np.arange(p - n)
    # a placement change whose loop error no motion absorbs would change the chain's mobility
    # (tilt one axis of a planar loop): it keeps its nominal value
    mobile = np.concatenate([prob.leak <= MOBILITY_RTOL, np.ones(n, dtype=bool)])
    keep = _select(Jp_perp * mobile, scale, order)
    if not keep.any():
        raise IdentificationError(f"no geometric parameter of {mech.name!r} is identifiable from these "
                                  f"{poses.readings.shape[0]} poses of frame {poses.frame!r}: measure more poses, "
                                  "spread over the workspace, or more components")
    sv = np.linalg.svd(Jp_perp * scale, compute_uv=False)
    unident = _unidentifiable(Jp_perp * scale, names)
    iterations, converged = 0, False
    sel = np.flatnonzero(keep)
    # the prior's rows, w (p - p_nominal), for the parameters estimated
    w_prior = np.zeros(sel.size) if prior is None else 1.0 / prior.sigma([names[i] for i in sel])

    def prior_residual(theta: np.ndarray, off: np.ndarray) -> np.ndarray:
        return w_prior * (np.concatenate([theta, off]) - np.concatenate([np.zeros(p - n), off0]))[sel]

    cost = float(res @ res) + float(np.sum(prior_residual(theta, off) ** 2))
    mu = 1e-4
    state = (res, z_blocks, J_p, bases, corr)
    rows = n + prob.c
    for iterations in range(1, max_iter + 1):
        res, z_blocks, J_p, bases, corr = state
        Rr, Ar, pinvs = prob.eliminate(res, z_blocks, J_p[:, sel])
        D = np.linalg.norm(Ar, axis=0)
        D[D == 0.0] = 1.0
        while True:  # Levenberg-Marquardt on the parameters, the configurations eliminated
            dp = -np.linalg.lstsq(np.vstack([Ar, np.diag(w_prior), np.diag(np.sqrt(mu) * D)]),
                                  np.concatenate([Rr, prior_residual(theta, off), np.zeros(sel.size)]),
                                  rcond=None)[0]
            back = res + J_p[:, sel] @ dp
            dz = np.concatenate([-pinvs[k] @ back[k * rows : (k + 1) * rows] for k in range(len(qs))])
            full = np.zeros(p)
            full[sel] = dp
            dtheta, doff = full[: p - n], full[p - n :]
            try:
                trial_qs, col = [], 0
                for k in range(len(qs)):
                    d_k = bases[k].shape[1]
                    trial_qs.append(prob.project(qs[k] + bases[k] @ dz[col : col + d_k] + corr[k] @ dtheta,
                                                 theta + dtheta))
                    col += d_k
                trial = prob.linearize(trial_qs, theta + dtheta, off + doff)
                trial_cost = float(trial[0] @ trial[0]) + float(np.sum(prior_residual(theta + dtheta,
                                                                                        off + doff) ** 2))
            except AssemblyError:
                trial_cost = np.inf
            if trial_cost <= cost or mu > 1e12:
                break
            mu *= 8.0
        if not trial_cost <= cost:
            break
        small = float(np.linalg.norm(full * scale)) <= tol * max(1.0, float(np.linalg.norm(
            np.concatenate([theta, off]) * scale)))
        flat = cost - trial_cost <= 1e-14 * max(cost, 1e-300)
        theta, off, qs, state, cost = theta + dtheta, off + doff, trial_qs, trial, trial_cost
        mu = max(mu / 8.0, 1e-12)
        if small or flat:
            converged = True
            break
    res, z_blocks, J_p, bases, corr = state
    _, Ar, _ = prob.eliminate(res, z_blocks, J_p[:, sel])
    sigma = np.full(p, np.nan)
    try:  # the parameters' marginal covariance: the inverse of the Schur complement
        cov = np.linalg.inv(Ar.T @ Ar + np.diag(w_prior**2))
        sigma[sel] = np.sqrt(np.abs(np.diag(cov)))
    except np.linalg.LinAlgError:
        pass
    calibrated = bake(mech, cal, theta)
    calibrated.encoder_offset = off.copy() if offsets or mech.encoder_offset is not None else None
    nominal = np.concatenate([np.zeros(p - n), off0])
    value = np.concatenate([theta, off])
    return KinematicCalibration(names, nominal, value, sigma, keep, sv, unident, rms_before, _rms(res, prob),
                                iterations, converged, calibrated, np.array(qs))


def _rms(res: np.ndarray, prob: _Problem) -> float:
    """The rms of the measurement residuals, unweighted ([m], or [rad] for rotation components)."""
    rows = prob.mech.n + prob.c
    meas = res.reshape(-1, rows)[prob.measured, prob.mech.n :] / prob.weights_x
    return float(np.sqrt(np.mean(meas**2))) if meas.size else 0.0


def _unidentifiable(Js: np.ndarray, names: list[str], top: int = 3) -> list[list[tuple[str, float]]]:
    """The combinations of parameters the data do not determine (right singular vectors of the
    scaled Jacobian below the identifiability threshold), each as its ``top`` largest coefficients.
    Parameters whose column is zero are one combination each."""
    out: list[list[tuple[str, float]]] = []
    norms = np.linalg.norm(Js, axis=0)
    if not norms.size or norms.max() == 0.0:
        return [[(nm, 1.0)] for nm in names]
    zero = norms <= IDENTIFIABLE_RTOL * norms.max() * 1e-3
    out += [[(names[i], 1.0)] for i in np.flatnonzero(zero)]
    live = np.flatnonzero(~zero)
    _, s, vt = np.linalg.svd(Js[:, live], full_matrices=True)
    s_full = np.zeros(live.size)
    s_full[: s.size] = s
    for j in np.flatnonzero(s_full <= IDENTIFIABLE_RTOL * s_full.max()):
        v = vt[j]
        idx = np.argsort(-np.abs(v))[:top]
        out.append([(names[live[i]], float(v[i])) for i in idx])
    return out
