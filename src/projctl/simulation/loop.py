r"""The sampled-data loop, as on hardware.

The controller runs at a fixed ``rate`` [Hz]; its torque is held constant (zero-order
hold) while the plant is integrated over the period. The controller sees only the
encoders of the active joints (optionally quantized and noisy) unless
``measure="full"``.
"""

from __future__ import annotations

import logging
import math
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from .._kernels.layout import LOG_FIELDS, EstimatorState, LogArrays, table_target
from ..core.status import CODE, NEAR_SINGULAR, RUNAWAY, STATUSES
from ..core.validation import as_number, as_vector, choice
from ..errors import InputError, SimulationError
from ..model.mechanism import Mechanism
from .plant import InternalPlant, PlantSettings
from .results import Results

_LOG = logging.getLogger("projctl")


@dataclass
class Encoder:
    """Encoder model of the active joints: quantization step [rad], white noise std [rad] and
    [rad/s], and a seed for reproducibility.

    ``velocity``: "measured" (the true velocity, plus ``velocity_noise``: a velocity sensor) or
    "differentiate" (what a drive without one computes: the backward difference of the
    quantized, noisy positions, (q_k - q_{k-1}) / dt, through a first-order low-pass filter
    of cutoff ``velocity_filter_hz`` [Hz], v_f += (1 - exp(-2 pi f dt)) (v - v_f); no filter
    when it is 0). The filter starts from the initial velocity."""

    resolution: float = 0.0
    noise: float = 0.0
    velocity_noise: float = 0.0
    seed: int = 0
    velocity: str = "measured"
    velocity_filter_hz: float = 0.0
    rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("resolution", "noise", "velocity_noise", "velocity_filter_hz"):
            setattr(self, name, as_number(f"encoder {name}", getattr(self, name), nonnegative=True))
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral):
            raise InputError(f"encoder seed must be an integer, got {self.seed!r}")
        choice("encoder velocity", self.velocity, ("measured", "differentiate"))
        self.rng = np.random.default_rng(self.seed)
        self._previous: np.ndarray | None = None
        self._filtered: np.ndarray | None = None
        self._dt: float = 0.0

    def reset(self, q_a: np.ndarray, qdot_a: np.ndarray, dt: float) -> None:
        """Start a run at the readings' initial state, sampled every dt [s] (the seed restarts too)."""
        self.rng = np.random.default_rng(self.seed)
        self._dt = float(dt)
        self._previous = None
        self._filtered = np.array(qdot_a, dtype=float)

    def read(self, q_a: np.ndarray, qdot_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = q_a + (self.rng.normal(0.0, self.noise, q_a.size) if self.noise else 0.0)
        if self.resolution:
            q = np.round(q / self.resolution) * self.resolution
        if self.velocity == "measured" or self._dt <= 0.0:
            v = qdot_a + (self.rng.normal(0.0, self.velocity_noise, q_a.size) if self.velocity_noise else 0.0)
            return q, v
        raw = self._filtered if self._previous is None else (q - self._previous) / self._dt
        self._previous = q
        if self.velocity_filter_hz > 0.0 and self._filtered is not None:
            gain = 1.0 - math.exp(-2.0 * math.pi * self.velocity_filter_hz * self._dt)
            self._filtered = self._filtered + gain * (raw - self._filtered)
        else:
            self._filtered = raw
        return q, np.array(self._filtered)


def _make_plant(mechanism: Mechanism, plant, settings: PlantSettings | None, mjcf_settings=None):
    if plant is None or (isinstance(plant, str) and plant == "internal"):
        return InternalPlant(mechanism, settings)
    if isinstance(plant, str) and plant == "mujoco":
        from .mujoco_plant import MujocoPlant

        return MujocoPlant(mechanism, settings=mjcf_settings)
    if hasattr(plant, "advance") and hasattr(plant, "state"):
        return plant
    raise InputError(f"plant must be 'internal', 'mujoco' or a plant object, got {plant!r}")


def simulate(
    mechanism: Mechanism,
    controller,
    duration: float,
    rate: float = 1000.0,
    q0: np.ndarray | None = None,
    qdot0: np.ndarray | None = None,
    *,
    plant="internal",
    settings: PlantSettings | None = None,
    mjcf_settings=None,
    encoder: Encoder | None = None,
    measure: str = "active",
    qhat_p0: np.ndarray | None = None,
    progress: bool = False,
    divergence: float = 1e4,
    transmission=None,
) -> Results:
    r"""Run the controller against a plant of ``mechanism`` for ``duration`` [s].

    The plant's encoders read q_a + ``mechanism.encoder_offset`` where the plant mechanism has
    offsets (a robot as calibration finds it); the controller removes its own model's offsets.

    Args:
        mechanism: the plant's mechanism (the controller may hold a perturbed one).
        controller: a TrackingController or SetpointController.
        rate: control rate [Hz].
        q0, qdot0: initial state; None: the home pose, at rest. It must be consistent
            (||phi|| <= 1e-8, ||A q_dot|| <= 1e-8): the loop refuses a state off the
            manifold rather than silently moving it; use ``mechanism.project(q0, qdot0)``.
        plant: "internal" (constrained dynamics, RK4), "mujoco", or a plant object.
        settings: internal plant settings (substeps, adaptive, Baumgarte gains).
        mjcf_settings: MuJoCo settings of the generated model (``plant="mujoco"``); its
            timestep must divide the control period.
        encoder: quantization and noise of the active encoders.
        measure: "active" (the controller sees q_a, q_a_dot and estimates q_p) or
            "full" (the controller sees the true full state).
        qhat_p0: the estimator's initial passive estimate; None: the true q_p(0).
        progress: show a progress bar.
        divergence: |q_dot| above this [rad/s] stops the run as diverged.
        transmission: a model of the motors' transmission between the controller and the
            plant, with ``apply(tau_a) -> tau_a`` [N m] (e.g. a backlash
            :class:`~projctl.simulation.backlash.DeadZone`); None: the torque is applied as sent.
            The log keeps the commanded torque.

    The common case (the internal RK4 plant, a projected controller whose step is fused,
    the minimum-norm allocation without limits, exact encoders, no progress bar) runs as
    one compiled call with the same kernels and the same numbers as the loop below, for
    any trajectory (one without a compiled form is sampled at the control instants first);
    ``results.meta["loop"]`` says which ran.

    Raises:
        SimulationError: NaN or divergence; ``exc.results`` holds the log up to there.
    """
    from ..control.laws import ProjectedController

    if not isinstance(mechanism, Mechanism):
        raise InputError(f"mechanism must be a projctl Mechanism, got {type(mechanism).__name__}")
    if not isinstance(controller, ProjectedController):
        raise InputError(f"controller must be a TrackingController or SetpointController, got "
                         f"{type(controller).__name__}")
    rate = as_number("rate", rate, positive=True)
    duration = as_number("duration", duration, positive=True)
    divergence = as_number("divergence", divergence, positive=True)
    if duration * rate < 1.0:
        raise InputError(f"duration {duration} s is shorter than one control period (1/rate = {1.0 / rate:g} s): "
                         "lengthen it or raise the rate")
    if duration * rate > 1e9:
        raise InputError(f"duration x rate = {duration * rate:.3g} control steps is too many for one run (at most 1e9)")
    choice("measure", measure, ("active", "full"))
    if encoder is not None and not isinstance(encoder, Encoder):
        raise InputError(f"encoder must be an Encoder or None, got {type(encoder).__name__}")
    if transmission is not None and not callable(getattr(transmission, "apply", None)):
        raise InputError(f"transmission must have an apply(tau_a) method (e.g. a DeadZone), got "
                         f"{type(transmission).__name__}")
    mech = mechanism
    cm = controller.mechanism
    if cm.N != mech.N or not np.array_equal(cm.active, mech.active):
        raise InputError(f"the controller was built for {cm.name!r} (N = {cm.N}, motors {cm.active_names}), "
                         f"not for the plant's {mech.name!r} (N = {mech.N}, motors {mech.active_names}); build it "
                         "on this mechanism or on a copy of it (e.g. mechanism.perturbed(...))")
    q0 = mech.home.copy() if q0 is None else as_vector("q0", q0, mech.N)
    qdot0 = np.zeros(mech.N) if qdot0 is None else as_vector("qdot0", qdot0, mech.N)
    st0 = mech.evaluate(q0, qdot0, tasks=False)
    if np.linalg.norm(st0.phi) > 1e-8 or np.linalg.norm(st0.A @ qdot0) > 1e-8 * max(1.0, float(np.linalg.norm(qdot0))):
        raise InputError(
            f"the initial state is off the constraint manifold (||phi|| = {np.linalg.norm(st0.phi):.2e}, "
            f"||A qdot|| = {np.linalg.norm(st0.A @ qdot0):.2e}); pass mechanism.project(q0, qdot0) instead"
        )
    pl = _make_plant(mech, plant, settings, mjcf_settings)
    pl.reset(q0, qdot0)
    dt = 1.0 / rate
    steps = int(round(duration * rate)) + 1
    qhat_p0 = q0[cm.passive] if qhat_p0 is None else as_vector("qhat_p0", qhat_p0, cm.m)
    controller.reset(q0[cm.active], qhat_p0)
    if encoder is not None:
        encoder.reset(q0[mech.active], qdot0[mech.active], dt)
    reset = getattr(transmission, "reset", None)
    if callable(reset):
        reset(mech.n)
    n, m, k, r = mech.n, cm.m, controller.k, mech.r
    log = LogArrays(np.zeros(steps), np.zeros((steps, mech.N)), np.zeros((steps, mech.N)), np.zeros((steps, m)),
                    np.zeros((steps, n)), np.zeros((steps, k)), np.zeros((steps, k)), np.zeros((steps, r)),
                    np.zeros(steps), np.zeros(steps), np.zeros(steps, dtype=np.int64), np.zeros(steps),
                    np.zeros(steps), np.zeros(steps), np.zeros((steps, 6 * len(cm.contacts))))
    task = controller.task

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=f"simulate {mech.name}", unit="step", leave=False)
    compiled = None if transmission is not None else _compiled_loop(mech, controller, pl, encoder, measure, bar,
                                                                     steps, dt)
    status_names = np.array(STATUSES)

    def results(upto: int, wall: float) -> Results:
        columns = {name: getattr(log, name)[:upto].copy() for name in LOG_FIELDS}
        columns["status"] = status_names[columns["status"]]
        return Results(mech.name, cm.passive.copy(), **columns, task_units=mech.task_units(task),
                       motor_units=mech.motor_units, wall_time_s=wall,
                       meta={"rate": rate, "duration": duration, "plant": getattr(pl, "name", "custom"),
                             "loop": "python" if compiled is None else "compiled"})

    start = time.perf_counter()
    if compiled is not None:
        done, diverged = compiled(log, divergence**2)
        near = np.flatnonzero(log.status[:done] == CODE[NEAR_SINGULAR])
        if near.size:
            _LOG.warning("%s on %r: near a singularity at t = %.4g s (%d steps): a margin, or the actuation x task "
                         "product, below singular_margin %.3g; its torques may grow without bound", type(controller).__name__, mech.name, near[0] * dt,
                         near.size, controller.singular_margin)
        runaway = np.flatnonzero(log.status[:done] == CODE[RUNAWAY])
        if runaway.size:
            _LOG.warning("%s on %r: the law commanded accelerations more than a control period can take at t = %.4g s "
                         "(%d steps, status 'runaway'): its torques were out of proportion", type(controller).__name__,
                         mech.name, runaway[0] * dt, runaway.size)
        if diverged:
            raise SimulationError(f"the simulation diverged at t = {done * dt:.4f} s (non-finite or |qdot| > "
                                  f"{divergence})", results(done, time.perf_counter() - start))
        return results(steps, time.perf_counter() - start)
    # The log's columns as locals: a dictionary lookup per entry per step adds up at 1 kHz.
    (log_t, log_q, log_qdot, log_qhat, log_tau, log_x, log_xd, log_phi, log_norm, log_err, log_status, log_a1,
     log_act, log_task, log_wrench) = log
    wrenches = log_wrench.shape[1] > 0
    observe = getattr(pl, "observe", None)
    sensors = getattr(pl, "sensors", None)
    active, passive = mech.active, cm.passive
    reading_offset = mech.encoder_offset
    divergence2 = divergence**2
    for i in range(steps):
        t = i * dt
        q, qdot = pl.state()
        speed2 = qdot.dot(qdot)
        if not math.isfinite(q.dot(q) + speed2) or speed2 > divergence2:
            if bar:
                bar.close()
            raise SimulationError(f"the simulation diverged at t = {t:.4f} s (non-finite or |qdot| > {divergence})",
                                  results(i, time.perf_counter() - start))
        if measure == "full":
            out = controller.torque(t, q, qdot)
        else:
            qa, va = sensors() if sensors is not None else (q[active], qdot[active])
            if reading_offset is not None:  # the plant's encoders read q_a + o
                qa = qa + reading_offset
            if encoder is not None:
                qa, va = encoder.read(qa, va)
            out = controller.update(t, qa, va)
        tau = out.tau_a
        if not np.all(np.isfinite(tau)):
            if bar:
                bar.close()
            raise SimulationError(f"the controller produced a non-finite torque at t = {t:.4f} s",
                                  results(i, time.perf_counter() - start))
        log_t[i] = t
        log_q[i] = q
        log_qdot[i] = qdot
        log_qhat[i] = out.q[passive]
        log_tau[i] = tau
        if observe is not None:
            log_x[i], log_phi[i] = observe(task)
        else:
            log_x[i] = mech.task_value(q, task)
            log_phi[i] = mech.phi(q) if r else 0.0
        log_xd[i] = out.x_d
        log_norm[i] = math.sqrt(out.tau_par.dot(out.tau_par))
        alloc = out.allocation
        log_err[i] = alloc.tangential_error if alloc else 0.0
        log_status[i] = CODE[out.status]
        log_a1[i] = out.assumption1_margin
        log_act[i] = out.actuation_margin
        log_task[i] = out.task_margin
        if wrenches:
            log_wrench[i] = out.contact_wrench
        if i < steps - 1:
            pl.advance(tau if transmission is None else transmission.apply(tau), dt)
        if bar:
            bar.update()
    if bar:
        bar.close()
    return results(steps, time.perf_counter() - start)


def _compiled_loop(mech: Mechanism, controller, pl, encoder, measure: str, bar, steps: int, dt: float):
    """The whole loop as one compiled call (``projctl._core.simulate``), where it applies:
    the internal RK4 plant, a projected controller with the compiled step (any allocation and
    limits, the controller's friction compensation), no encoder offsets, exact encoders and
    no progress bar. Same numbers
    as the Python loop (tested); None where it does not apply."""
    from ..control.laws import ProjectedController

    if (type(pl) is not InternalPlant or encoder is not None or measure != "active" or bar is not None
            or not isinstance(controller, ProjectedController) or not controller.compiled_allocation
            or mech.encoder_offset is not None
            or controller.mechanism.encoder_offset is not None):
        return None
    cm = controller.mechanism
    fused = controller.compiled_step()
    plant = pl.compiled(dt)
    if fused is None or plant is None or mech.plan.tasks.get(controller.task) is None or mech.n != cm.n:
        return None
    target = controller.compiled_target
    if target is None:
        # A Python trajectory: its values at the control instants, sampled once before the loop
        # (in one vectorised call where the trajectory can).
        from ..control.trajectory import sample_on_grid

        table = sample_on_grid(getattr(controller, "trajectory"), np.arange(steps) * dt, controller.k)
        target = table_target(table, 0.0, dt)
    est = controller.estimator

    def run(log: LogArrays, divergence2: float) -> tuple[int, bool]:
        st = est.state
        fused.set_target(target)
        try:
            (done, diverged, q, qdot, values, qhat, feedforward, monitor, jumped,
             t_last) = _core.simulate(plant, fused, pl.q, pl.qdot, st.qhat, st.feedforward, st.monitor,
                                      bool(st.jumped), dt, divergence2, tuple(log))
        finally:
            controller._target_changed()  # the controller's own target again
        pl.set_state(q, qdot, values)
        if done > 0:
            est.accept(t_last, EstimatorState(qhat, feedforward, monitor, jumped))
        return done, diverged

    return run
