r"""Dynamic identification of a closed chain: its base inertial parameters and motor friction.

From an experiment log (encoder readings and motor torques, :mod:`.data`), the inverse
dynamic identification model (IDIM) of the closed chain (:mod:`.regressor`),

    Pi tau_a(t_k) = Y_a(q_k, qdot_k, qdd_k) K^+ pi_b + Pi (b qdot_a + c tanh(qdot_a / v_s)) + noise,

is solved for the base parameters pi_b and the friction (b, c) by weighted least squares:

1. velocities and accelerations (:func:`equations`): the readings and the torques are
   filtered by a zero-phase Butterworth low-pass (``scipy.signal.filtfilt``, order 4) at
   STATE_FACTOR times the cutoff, the readings differentiated by central differences, and
   the rows evaluated there; then both sides of the equations, the rows and the torques,
   pass through the same zero-phase low-pass at ``cutoff_hz`` (Gautier's parallel
   filtering: the equation is linear in the parameters, so it holds filtered, and the
   filter removes the differentiated quantization noise that would otherwise bias least
   squares, where noise in the regressor is not averaged out) and are decimated to its
   bandwidth. The cutoff defaults to eight times the motion's bandwidth
   (:func:`automatic_cutoff`). Measured velocities and accelerations are used as they are.
2. ordinary least squares, then each motor's rows weighted by 1 / sigma_i, sigma_i the rms
   of its residual (Gautier's weighting), and solved again. Cov(pi_b) = sigma^2 (W^T W)^-1
   of the weighted rows; the relative standard deviation 100 sigma_j / |pi_b,j| [%] says how
   well each is determined.
3. physical consistency (:func:`consistent_parameters`): the standard parameters of every
   body are written in the log-Cholesky parametrization of the pseudo-inertia (Rucker and
   Wensing), J = U U^T with U upper triangular and exp on its diagonal, so that every value
   is a mass > 0 and an inertia that is positive definite and meets the triangle inequality.
   The weighted data misfit plus a small pull toward the nominal parameters (which fixes the
   directions the data do not see) is minimized over them and over b, c >= 0 with
   ``scipy.optimize.least_squares``, started at the nominal model, with Pinocchio's
   log-Cholesky Jacobian.

A regressor whose weighted columns are dependent (an excitation too poor, too few samples)
is refused with :class:`~projctl.errors.IdentificationError`, naming the parameters it
cannot separate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import scipy.optimize
import scipy.signal

from ..errors import AssemblyError, IdentificationError, InputError
from ..model.drives import DEFAULT_SMOOTHING, MotorFriction
from ..model.mechanism import Mechanism
from .data import ExperimentLog
from .regressor import (PARAMETERS, UNITS, BaseParameters, ChainRegressor, base_parameters, standard_names,
                        standard_parameters)

STATE_FACTOR = 2.0
"""The states the regressor is evaluated at are filtered at STATE_FACTOR times the cutoff."""
CUTOFF_FACTOR = 8.0
"""The automatic cutoff is this many times the motion's bandwidth (Gautier's rule of thumb: 5-10)."""
BAND_POWER = 0.99
"""The motion's bandwidth: the frequency below which this share of a motor's detrended
reading's power lies (the median over the motors: a motor the loops drive with little motion
is dominated by its quantization noise)."""
SLOW = 5.0
"""Samples where a motor turns slower than SLOW times the Coulomb law's smoothing velocity are
left out of a fit with friction (unless that would leave out half of them): there the
velocity's error flips the Coulomb term."""
CONDITION_LIMIT = 1e8
"""The largest condition number of the column-normalized, weighted regressor that is identified."""
PRIOR_WEIGHT = 1e-10
"""The weight of the pull toward the nominal parameters in the consistent fit, relative to the
data's sensitivity to each parameter (squared)."""


@dataclass
class DynamicIdentification:
    """The result of :func:`identify_dynamics`.

    Attributes:
        base: the base parameters' structure (:class:`.regressor.BaseParameters`).
        names: the base parameters' expressions, then "b <motor>" and "c <motor>", then
            "k <motor>" (the torque constants but the first's, from a log of currents).
        nominal, value, sigma: nominal and identified values of those, and the standard
            deviations of the least-squares estimate ([kg], [kg m], [kg m^2], [N m s/rad], [N m]).
        consistent: the consistent fit's values of the same quantities.
        standard: the consistent standard parameters, ten per body.
        rms: per motor, the rms torque residual of the consistent model [N m].
        condition: the condition number of the column-normalized, weighted regressor.
        samples: the rows used (after decimation).
        mechanism: the identified mechanism (inertias and friction set).
    """

    base: BaseParameters
    names: list[str]
    nominal: np.ndarray
    value: np.ndarray
    sigma: np.ndarray
    consistent: np.ndarray
    standard: np.ndarray
    friction: MotorFriction
    rms: np.ndarray
    condition: float
    samples: int
    mechanism: Mechanism = field(repr=False)

    @property
    def relative_sigma(self) -> np.ndarray:
        """100 sigma / |value| [%]."""
        return 100.0 * self.sigma / np.maximum(np.abs(self.value), 1e-300)

    def table(self) -> list[dict[str, object]]:
        rows = []
        nb = self.base.rank
        for i, name in enumerate(self.names):
            unit = ("N m s/rad" if name.startswith("b ") else "N m" if name.startswith("c ") else
                    "N m/A" if name.startswith("k ") else
                    _unit(name.split()[0]) if i < nb else "")
            rows.append({"parameter": name, "nominal": float(self.nominal[i]), "identified": float(self.consistent[i]),
                         "least_squares": float(self.value[i]), "sigma": float(self.sigma[i]),
                         "relative_sigma_percent": float(self.relative_sigma[i]), "unit": unit})
        return rows


def _unit(standard: str) -> str:
    return UNITS[PARAMETERS.index(standard.split(".")[-1])]


@dataclass
class Equations:
    """The stacked identification equations: rows W [Y_a,b | Pi qdot_a | Pi tanh(qdot_a / v_s)]
    and right-hand side y = Pi tau_a, ``motor[i]`` the motor of row i, over ``samples``
    instants (at most n rows each)."""

    W: np.ndarray
    y: np.ndarray
    motor: np.ndarray
    samples: int
    cutoff_hz: float
    t: np.ndarray
    """The time of each sample [s]."""


def automatic_cutoff(q_a: np.ndarray, fs: float) -> float:
    """The zero-phase filter's cutoff [Hz] for readings sampled at fs [Hz]: CUTOFF_FACTOR times
    the motion's bandwidth (:data:`BAND_POWER`), within [0.5 Hz, fs / 20]."""
    x = scipy.signal.detrend(q_a, axis=0)
    P = np.abs(np.fft.rfft(x, axis=0)) ** 2
    f = np.fft.rfftfreq(x.shape[0], 1.0 / fs)
    total = P.sum(axis=0)
    bands = [float(f[np.searchsorted(np.cumsum(P[:, i]) / total[i], BAND_POWER)]) for i in np.flatnonzero(total > 0)]
    band = float(np.median(bands)) if bands else 0.0
    return float(np.clip(CUTOFF_FACTOR * band, 0.5, 0.05 * fs))


def _butter(fc: float, fs: float):
    return scipy.signal.butter(4, fc / (0.5 * fs))


def equations(mech: Mechanism, log: ExperimentLog, base: BaseParameters, cutoff_hz: float | None = None,
              decimate: int | None = None, friction: bool = True, smoothing: float = DEFAULT_SMOOTHING,
              parameters: np.ndarray | None = None) -> Equations:
    """The identification equations of ``log`` on ``mech`` (see the module docstring).

    With ``parameters`` (standard pi), the columns are replaced by the model's prediction:
    W is then one column, Y_a pi + Pi tau_f (the model's friction), for a validation.

    A log of currents i (``log.currents``): tau = k i with k the torque constants. The first
    motor's k_1 is the mechanism's nominal one (``torque_constant``, else 1 N m/A) and the
    others are unknowns: the right-hand side is Pi[:, 0] k_1 i_1 and the columns gain
    -Pi[:, j] i_j, j >= 2 (a common scale of every torque is not identifiable without a known
    load). With ``parameters``, the mechanism's torque constants convert the currents."""
    constants = mech.torque_constant if mech.torque_constant is not None else np.ones(mech.n)
    t = log.t
    fs = 1.0 / float(np.median(np.diff(t)))
    offset = mech.encoder_offset if mech.encoder_offset is not None else 0.0
    if log.qdot_a is not None:
        fc = float("nan")
        step = decimate or 1
        index = np.arange(0, t.size, step)
        q, qd, qdd, tau = log.q_a[index], log.qdot_a[index], log.qddot_a[index], log.tau_a[index]
        final = None
    else:
        fc = automatic_cutoff(log.q_a, fs) if cutoff_hz is None else float(cutoff_hz)
        if not (np.isfinite(fc) and 0.0 < fc < 0.1 * fs):
            raise InputError(f"cutoff_hz must lie in (0, {0.1 * fs:g}) Hz (a tenth of the log's {fs:g} Hz rate), got "
                             f"{cutoff_hz}")
        fstate = min(STATE_FACTOR * fc, 0.2 * fs)
        b, a = _butter(fstate, fs)
        if t.size <= 3 * max(len(a), len(b)) + 10:
            raise InputError(f"{log.source}: {t.size} samples are too few to filter at {fc:g} Hz")
        qf = scipy.signal.filtfilt(b, a, log.q_a, axis=0)
        tauf = scipy.signal.filtfilt(b, a, log.tau_a, axis=0)
        qdf = np.gradient(qf, t, axis=0)
        qddf = np.gradient(qdf, t, axis=0)
        step = max(1, int(fs / (5.0 * fstate)))
        edge = max(2, int(round(0.5 * fs / fstate)))
        index = np.arange(edge, t.size - edge, step)
        q, qd, qdd, tau = qf[index], qdf[index], qddf[index], tauf[index]
        final = (fc, fs / step, decimate)
    reg = ChainRegressor(mech)
    fr = MotorFriction.checked(0.0, 0.0, mech.n, smoothing)
    blocks, rhs = [], []
    for k in range(index.size):
        try:
            cr = reg.rows(q[k] - offset, qd[k], qdd[k])
        except AssemblyError as exc:
            raise IdentificationError(f"{log.source}: the sample at t = {t[index[k]]:.4g} s cannot be assembled "
                                      f"({exc}); the readings leave the workspace of the model, or its encoder "
                                      "offsets are wrong: calibrate first") from exc
        if parameters is not None:
            tau_f = mech.friction.torque(qd[k]) if mech.friction is not None else np.zeros(mech.n)
            block = [(cr.Y @ parameters + cr.Pi @ tau_f)[:, None]]
            rhs.append(cr.Pi @ (constants * tau[k] if log.currents else tau[k]))
        else:
            block = [cr.Y[:, base.independent]]
            if friction:
                cv, cc = fr.columns(qd[k])
                block += [cr.Pi * cv, cr.Pi * cc]
            if log.currents:
                block.append(-cr.Pi[:, 1:] * tau[k][1:])
                rhs.append(cr.Pi[:, 0] * constants[0] * tau[k][0])
            else:
                rhs.append(cr.Pi @ tau[k])
        blocks.append(np.hstack(block))
    Wt, yt = np.array(blocks), np.array(rhs)  # (samples, n, columns), (samples, n)
    if final is not None:  # parallel filtering: both sides through the same low-pass, then decimation
        fc, fg, dec = final
        b, a = _butter(fc, fg)
        if Wt.shape[0] > 3 * max(len(a), len(b)) + 10:
            Wt = scipy.signal.filtfilt(b, a, Wt, axis=0)
            yt = scipy.signal.filtfilt(b, a, yt, axis=0)
        keep = np.arange(0, Wt.shape[0], dec or max(1, int(fg / (5.0 * fc))))
        Wt, yt, qd, index = Wt[keep], yt[keep], qd[keep], index[keep]
    n = mech.n
    rows = np.ones((Wt.shape[0], n), dtype=bool)
    if friction and parameters is None:
        # a motor that nearly stands still: the sign of its Coulomb term is uncertain, its row is left out
        moving = np.abs(qd) >= SLOW * smoothing
        if np.count_nonzero(moving) >= 0.5 * moving.size:
            rows = moving
    rows = rows.reshape(-1)
    return Equations(Wt.reshape(-1, Wt.shape[2])[rows], yt.reshape(-1)[rows], np.tile(np.arange(n), Wt.shape[0])[rows],
                     Wt.shape[0], fc, t[index])


def _log_cholesky(inertia: pin.Inertia) -> np.ndarray:
    """The log-Cholesky parameters (Pinocchio's order) of a physically consistent inertia."""
    J = pin.PseudoInertia.FromInertia(inertia).toMatrix()
    P = np.eye(4)[::-1]
    L = np.linalg.cholesky(P @ J @ P)
    U = P @ L @ P  # upper triangular, J = U U^T
    a = np.log(U[3, 3])
    e = np.exp(a)
    return np.array([a, np.log(U[0, 0] / e), np.log(U[1, 1] / e), np.log(U[2, 2] / e), U[0, 1] / e, U[1, 2] / e,
                     U[0, 2] / e, U[0, 3] / e, U[1, 3] / e, U[2, 3] / e])


def _nearest_consistent(pi: np.ndarray) -> pin.Inertia:
    """A body's parameters made consistent, for a starting point: mass floored, pseudo-inertia
    eigenvalues floored."""
    J = pin.PseudoInertia.FromDynamicParameters(pi).toMatrix()
    w, V = np.linalg.eigh(0.5 * (J + J.T))
    w = np.maximum(w, 1e-6 * max(float(w.max()), 1e-9))
    return pin.PseudoInertia.FromMatrix(V @ np.diag(w) @ V.T).toInertia()


def consistent_parameters(mech: Mechanism, base: BaseParameters, R: np.ndarray, rhs: np.ndarray, n_friction: int,
                          prior: np.ndarray, linear0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    r"""min over consistent standard parameters pi and the linear parameters f >= 0 (the
    ``n_friction`` friction coefficients, and torque constants) of
    ||R [K pi; f] - rhs||^2 + PRIOR_WEIGHT ||(pi - pi_prior) / s||^2 (the weighted data misfit in
    its triangular form, and the pull toward the prior). Bodies whose prior mass is 0 stay at 0.
    The search starts at the prior and at ``linear0`` (floored at 0; None: 0).
    Returns (pi, f)."""
    nb = mech.model.njoints - 1
    K = base.K
    moving = [j for j in range(nb) if prior[10 * j] > 0.0]
    theta0 = np.concatenate([_log_cholesky(_nearest_consistent(prior[10 * j : 10 * j + 10])) for j in moving])
    f0 = np.zeros(n_friction) if linear0 is None else np.maximum(np.asarray(linear0, dtype=float), 0.0)
    # the pull's weight per parameter: PRIOR_WEIGHT of the data's own sensitivity to it (of a
    # typical parameter's where the data do not see it)
    sens = np.linalg.norm(R[:, : base.rank] @ K, axis=0)
    typical = float(np.mean(sens[sens > 0])) if np.any(sens > 0) else 1.0
    w = np.sqrt(PRIOR_WEIGHT) * np.maximum(sens, 1e-3 * typical)

    def standard(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pi = prior.copy()
        jac = np.zeros((pi.size, theta.size))
        for i, j in enumerate(moving):
            lc = pin.LogCholeskyParameters(theta[10 * i : 10 * i + 10])
            pi[10 * j : 10 * j + 10] = lc.toDynamicParameters()
            jac[10 * j : 10 * j + 10, 10 * i : 10 * i + 10] = lc.calculateJacobian()
        return pi, jac

    nt = theta0.size

    def fun(x: np.ndarray) -> np.ndarray:
        pi, _ = standard(x[:nt])
        return np.concatenate([R @ np.concatenate([K @ pi, x[nt:]]) - rhs, w * (pi - prior)])

    def jac(x: np.ndarray) -> np.ndarray:
        _, dpi = standard(x[:nt])
        top = np.hstack([R[:, : base.rank] @ K @ dpi, R[:, base.rank :]])
        bottom = np.hstack([w[:, None] * dpi, np.zeros((prior.size, n_friction))])
        return np.vstack([top, bottom])

    x0 = np.concatenate([theta0, f0])
    lower = np.concatenate([np.full(nt, -np.inf), np.zeros(n_friction)])
    # (a trial step far out may overflow exp; the trust region then shrinks: no warning for it)
    with np.errstate(over="ignore", invalid="ignore"):
        sol = scipy.optimize.least_squares(fun, x0, jac=jac, bounds=(lower, np.full(x0.size, np.inf)), method="trf",
                                           x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=500)
    return standard(sol.x[:nt])[0], sol.x[nt:]


def identify_dynamics(mech: Mechanism, log: ExperimentLog, *, base: BaseParameters | None = None,
                      cutoff_hz: float | None = None, decimate: int | None = None, friction: bool = True,
                      smoothing: float = DEFAULT_SMOOTHING) -> DynamicIdentification:
    """Identify the base inertial parameters and the motor friction of ``mech`` from ``log``.

    Args:
        mech: the model (calibrated first where its geometry is uncertain); its inertias are
            the nominal values and the prior of the consistent fit.
        log: the experiment (encoder readings [rad] as read: the mechanism's encoder
            offsets are removed).
        base: the base parameters (None: computed, :func:`.regressor.base_parameters`).
        cutoff_hz, decimate: the filter's cutoff [Hz] and the decimation (None: defaults).
        friction: identify viscous and Coulomb friction per motor.
        smoothing: v_s of the Coulomb law [rad/s].

    Raises:
        InputError: the log does not fit the mechanism.
        IdentificationError: the excitation does not determine the parameters (named).
    """
    log.check(mech)
    base = base or base_parameters(mech)
    eq = equations(mech, log, base, cutoff_hz, decimate, friction, smoothing)
    Wm, y, motor_of = eq.W, eq.y, eq.motor
    n = mech.n
    fr = MotorFriction.checked(0.0, 0.0, n, smoothing)
    names = base.expressions() + ([f"b {m}" for m in mech.active_names] + [f"c {m}" for m in mech.active_names]
                                  if friction else []) + ([f"k {m}" for m in mech.active_names[1:]] if log.currents
                                                          else [])
    n_linear = (2 * n if friction else 0) + (n - 1 if log.currents else 0)
    constants0 = mech.torque_constant if mech.torque_constant is not None else np.ones(n)
    p = Wm.shape[1]
    _check_excitation(Wm, names, log.source)
    x = np.linalg.lstsq(Wm, y, rcond=None)[0]
    res = y - Wm @ x
    sig_m = np.array([np.sqrt(np.mean(res[motor_of == i] ** 2)) for i in range(n)])
    sig_m = np.maximum(sig_m, 1e-12 * max(float(sig_m.max()), 1e-300))
    wrow = 1.0 / sig_m[motor_of]
    Ww, yw = Wm * wrow[:, None], y * wrow
    cond = _check_excitation(Ww, names, log.source)
    x = np.linalg.lstsq(Ww, yw, rcond=None)[0]
    resw = yw - Ww @ x
    dof = max(1, eq.samples * _rank_per_sample(mech) - p)
    s2 = float(resw @ resw) / dof
    cov = s2 * np.linalg.pinv(Ww.T @ Ww)
    sigma = np.sqrt(np.abs(np.diag(cov)))
    nominal_pi = standard_parameters(mech)
    nominal = np.concatenate([base.of(nominal_pi), np.zeros(2 * n if friction else 0),
                              constants0[1:] if log.currents else np.zeros(0)])
    Q, R = np.linalg.qr(Ww)
    # (friction starts at 0, where the data leave it undetermined it stays there; torque
    # constants start at least squares: at 0 the motors would produce no torque)
    start = np.concatenate([np.zeros(2 * n if friction else 0), x[base.rank + (2 * n if friction else 0) :]])
    pi_c, lin = consistent_parameters(mech, base, R, Q.T @ yw, n_linear, nominal_pi, start)
    f_c = lin[: 2 * n] if friction else np.zeros(0)
    consistent = np.concatenate([base.of(pi_c), lin])
    res_c = y - Wm @ consistent
    rms = np.array([np.sqrt(np.mean(res_c[motor_of == i] ** 2)) for i in range(n)])
    friction_model = MotorFriction.checked(f_c[:n], f_c[n:], n, smoothing) if friction else fr
    ident = with_parameters(mech, pi_c, friction_model if friction else mech.friction)
    if log.currents:
        ident.torque_constant = np.concatenate([constants0[:1], lin[2 * n if friction else 0 :]])
    return DynamicIdentification(base, names, nominal, x, sigma, consistent, pi_c, friction_model, rms, cond,
                                 eq.samples, ident)


def _rank_per_sample(mech: Mechanism) -> int:
    return mech.projection(mech.home).d


def _check_excitation(W: np.ndarray, names: list[str], source: str) -> float:
    """The condition number of the column-normalized W; IdentificationError naming the
    parameters it cannot separate when it exceeds CONDITION_LIMIT."""
    norms = np.linalg.norm(W, axis=0)
    dead = [names[i] for i in np.flatnonzero(norms == 0.0)]
    if dead:
        raise IdentificationError(f"{source}: the excitation does not move the parameters {dead} at all (their "
                                  "regressor columns are zero): move every motor, in both directions, at varied "
                                  "speeds (projctl excite designs such a trajectory)")
    _, s, vt = np.linalg.svd(W / norms, full_matrices=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    if not cond <= CONDITION_LIMIT:
        weak = vt[-1]
        idx = np.argsort(-np.abs(weak))[:4]
        combo = " + ".join(f"{weak[i]:.2g} [{names[i]}]" for i in idx)
        raise IdentificationError(f"{source}: the excitation does not separate the parameters (condition number "
                                  f"{cond:.3g} > {CONDITION_LIMIT:g}); the least determined combination is {combo}: "
                                  "excite longer and richer motions (projctl excite)")
    return cond


def with_parameters(mech: Mechanism, pi: np.ndarray, friction: MotorFriction | None) -> Mechanism:
    """A copy of ``mech`` with standard parameters ``pi`` (ten per body) and this friction."""
    model = pin.Model(mech.model)
    for j in range(1, model.njoints):
        p = np.asarray(pi[10 * (j - 1) : 10 * j], dtype=float)
        # (a massless body has no centre of mass: Pinocchio's conversion would divide by zero)
        model.inertias[j] = pin.Inertia.FromDynamicParameters(p) if p[0] > 0.0 else pin.Inertia.Zero()
    out = mech.with_model(model)
    out.friction = friction
    return out


__all__ = ["DynamicIdentification", "identify_dynamics", "consistent_parameters", "equations", "standard_names"]
