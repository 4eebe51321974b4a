r"""The sampled-data loop, as on hardware.

The controller runs at a fixed ``rate`` [Hz]; its torque is held constant (zero-order
hold) while the plant is integrated over the period. The controller sees only the
encoders of the active joints (optionally quantized and noisy) unless
``measure="full"``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._validation import as_vector
from ..errors import InputError, SimulationError
from ..mechanism import Mechanism
from .plant import InternalPlant, PlantSettings
from .results import Results


@dataclass
class Encoder:
    """Encoder model of the active joints: quantization step [rad], white noise std [rad] and
    [rad/s], and a seed for reproducibility."""

    resolution: float = 0.0
    noise: float = 0.0
    velocity_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def read(self, q_a: np.ndarray, qdot_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = q_a + (self.rng.normal(0.0, self.noise, q_a.size) if self.noise else 0.0)
        v = qdot_a + (self.rng.normal(0.0, self.velocity_noise, q_a.size) if self.velocity_noise else 0.0)
        if self.resolution:
            q = np.round(q / self.resolution) * self.resolution
        return q, v


def _make_plant(mechanism: Mechanism, plant, settings: PlantSettings | None, mjcf_settings=None):
    if plant is None or plant == "internal":
        return InternalPlant(mechanism, settings)
    if plant == "mujoco":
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
) -> Results:
    r"""Run the controller against a plant of ``mechanism`` for ``duration`` [s].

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

    The common case (the internal RK4 plant, a projected controller whose step is fused,
    the minimum-norm allocation without limits, a Sinusoid or set-point target, exact
    encoders, no progress bar) runs as one compiled call with the same kernels and the
    same numbers as the loop below; ``results.meta["loop"]`` says which ran.

    Raises:
        SimulationError: NaN or divergence; ``exc.results`` holds the log up to there.
    """
    if not rate > 0:
        raise InputError(f"rate must be positive [Hz], got {rate}")
    if not duration > 0:
        raise InputError(f"duration must be positive [s], got {duration}")
    if measure not in ("active", "full"):
        raise InputError(f"measure must be 'active' or 'full', got {measure!r}")
    mech = mechanism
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
    cm = controller.mechanism
    qhat_p0 = q0[cm.passive] if qhat_p0 is None else as_vector("qhat_p0", qhat_p0, cm.m)
    controller.reset(q0[cm.active], qhat_p0)
    n, m, k, r = mech.n, cm.m, controller.k, mech.r
    log = {
        "t": np.zeros(steps), "q": np.zeros((steps, mech.N)), "qdot": np.zeros((steps, mech.N)),
        "qhat_p": np.zeros((steps, m)), "tau_a": np.zeros((steps, n)), "x": np.zeros((steps, k)),
        "x_d": np.zeros((steps, k)), "phi": np.zeros((steps, r)), "tau_par_norm": np.zeros(steps),
        "tangential_error": np.zeros(steps), "status": np.empty(steps, dtype="<U12"),
        "assumption1_margin": np.zeros(steps), "actuation_margin": np.zeros(steps), "task_margin": np.zeros(steps),
    }
    task = controller.task

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=f"simulate {mech.name}", unit="step", leave=False)
    compiled = _compiled_loop(mech, controller, pl, encoder, measure, bar)

    def results(upto: int, wall: float) -> Results:
        return Results(mech.name, cm.passive.copy(), **{kk: v[:upto].copy() for kk, v in log.items()},
                       wall_time_s=wall, meta={"rate": rate, "duration": duration, "plant": getattr(pl, "name", "custom"),
                                             "loop": "python" if compiled is None else "compiled"})

    start = time.perf_counter()
    if compiled is not None:
        done, diverged = compiled(log, dt, divergence**2)
        if diverged:
            raise SimulationError(f"the simulation diverged at t = {done * dt:.4f} s (non-finite or |qdot| > "
                                  f"{divergence})", results(done, time.perf_counter() - start))
        return results(steps, time.perf_counter() - start)
    # The log's columns as locals: a dictionary lookup per entry per step adds up at 1 kHz.
    (log_t, log_q, log_qdot, log_qhat, log_tau, log_x, log_xd, log_phi, log_norm, log_err, log_status, log_a1,
     log_act, log_task) = (log[key] for key in ("t", "q", "qdot", "qhat_p", "tau_a", "x", "x_d", "phi",
                                                 "tau_par_norm", "tangential_error", "status",
                                                 "assumption1_margin", "actuation_margin", "task_margin"))
    observe = getattr(pl, "observe", None)
    sensors = getattr(pl, "sensors", None)
    active, passive = mech.active, cm.passive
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
            out = controller.step(t, q, qdot)
        else:
            qa, va = sensors() if sensors is not None else (q[active], qdot[active])
            if encoder is not None:
                qa, va = encoder.read(qa, va)
            out = controller.update(t, qa, va)
        tau = out.tau_a
        if not math.isfinite(tau.dot(tau)):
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
        log_status[i] = alloc.status if alloc else "baseline"
        log_a1[i] = out.assumption1_margin
        log_act[i] = out.actuation_margin
        log_task[i] = out.task_margin
        if i < steps - 1:
            pl.advance(tau, dt)
        if bar:
            bar.update()
    if bar:
        bar.close()
    return results(steps, time.perf_counter() - start)


_STATUS = np.array(["ok", "unreachable", "invalid"])


def _compiled_loop(mech: Mechanism, controller, pl, encoder, measure: str, bar):
    """The whole loop as one compiled call (:func:`_kernels.native_simulate`), where it
    applies: the internal RK4 plant and a projected controller with the fused step, the
    minimum-norm allocation without limits, a target the kernel can evaluate (a Sinusoid or
    a set point), exact encoders and no progress bar. Same numbers as the Python loop
    (tested); None where it does not apply."""
    from .. import _kernels as _K
    from ..control.laws import SetpointController, TrackingController

    if (type(pl) is not InternalPlant or pl.settings.adaptive or encoder is not None or measure != "active"
            or bar is not None or not isinstance(controller, (TrackingController, SetpointController))
            or controller.allocation != "min-norm" or controller.torque_limit is not None):
        return None
    cm = controller.mechanism
    sizes = controller._fused_sizes()
    rows = mech._task_rows.get(controller.task)
    evp, ev = mech._native(), cm._native()
    if sizes is None or rows is None or evp is None or ev is None or mech.n != cm.n:
        return None
    if isinstance(controller, TrackingController):
        if controller._sine is None:
            return None
        targets, sine = controller._sine, True
    else:
        zero = np.zeros(controller.k)
        targets, sine = (controller.setpoint, zero, zero, zero), False
    est = controller.estimator
    s = pl.settings

    def run(log: dict, dt: float, divergence2: float) -> tuple[int, bool]:
        values = pl._values
        if values is None:
            values = _K.native_values(evp, mech._plan, pl.q, len(mech._frames), mech._maps, mech._rows)
        status = np.zeros(log["t"].size, dtype=np.int64)
        psizes = (len(mech._frames), mech._closure_frames, mech._maps, mech._closure_maps, mech._rows, mech.r,
                  rows[0], rows[1])
        done, diverged, q, v, values, qhat, ff, t_last = _K.native_simulate(
            evp, mech._plan, psizes, mech.active, s.alpha, s.beta, mech.rtol, dt / s.substeps, s.substeps, ev,
            cm._plan, sizes, est.qhat, est._feedforward, est.method == "dynamic", est.K_w, targets, sine,
            controller.Kp, controller.Kd, cm.active, cm.passive, controller._law, cm.rtol, controller.damping,
            pl.q, pl.qdot, values, dt, divergence2, log["t"], log["q"], log["qdot"], log["qhat_p"], log["tau_a"],
            log["x"], log["x_d"], log["phi"], log["tau_par_norm"], log["tangential_error"], status,
            log["assumption1_margin"], log["actuation_margin"], log["task_margin"])
        log["status"][:done] = _STATUS[status[:done]]
        pl.q, pl.qdot, pl._values, pl._stage1 = q, v, values, None
        if done > 0:
            est.qhat, est._feedforward, est._t = qhat, ff, t_last
        return done, diverged

    return run
