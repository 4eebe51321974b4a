"""Benchmarks: ``projctl bench [--json FILE]`` (also ``python benchmarks/run.py``).

Median and spread (interquartile range) over repeated runs of:

* one control step (``update``: model evaluation, projection, allocation, estimator), per
  law and allocation, on "aghili-slider";
* the bare Pinocchio evaluation of the same quantities (the floor any implementation on
  Pinocchio pays): the Pinocchio calls alone, through the Python bindings and made in C++
  (the compiled core's pass, timed in a C++ loop);
* the reference implementation (:mod:`projctl.testing.reference`, a pinv per formula), in the
  same run;
* one constrained forward-dynamics evaluation (the plant's right-hand side);
* the paper experiment, 3 s at 1 kHz with the RK4 plant: wall time, real-time factor, with the
  built-in sinusoid, a user's Python callable and a spline through waypoints;
* scale: every built-in and a family of generated k-leg mechanisms of growing N and r;
* legged: each robot standing on a floating base (the built-in biped, the two-leg test robot,
  and the shared digit_like_2legs_6D and disney_robot where ../shared has them), its ``update``
  along a closed-loop sway against the same floor, and the statuses along it;
* tail latency: 10^5 consecutive ``update`` calls on the paper's path, from Python with the garbage
  collector on and off and from C++, each beside fixed arithmetic timed the same way for as long;
* memory over a 60 s simulation: traced Python allocations sampled every simulated second on
  the Python loop, and the resident size of a process after runs of the compiled loop of two lengths.

Benchmarks are not tests: nothing here asserts a time.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import platform
import time
import tracemalloc
from collections.abc import Callable
from typing import Any
from functools import partial

import numpy as np
import pinocchio as pin

from .. import mechanisms
from ..control import TrackingController
from ..model.frames import FrameTask
from ..simulation import simulate
from ..simulation.plant import InternalPlant
from ..testing import reference
from .motions import default_motion

_LOCAL = pin.ReferenceFrame.LOCAL


def _batch_size(fn: Callable[[], object], min_time: float, growth: int) -> int:
    """Calls per timed batch: grown by ``growth`` until a batch lasts ``min_time`` [s]."""
    fn()
    number = 1
    while True:
        t = time.perf_counter()
        for _ in range(number):
            fn()
        if time.perf_counter() - t > min_time or number > 1_000_000:
            return number
        number *= growth


def measure(fn: Callable[[], object], repeats: int = 7, min_time: float = 0.05) -> dict:
    """Per-call time [us]: median and interquartile range over ``repeats`` timed batches."""
    number = _batch_size(fn, min_time, 4)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t) / number * 1e6)
    q1, med, q3 = np.percentile(times, [25, 50, 75])
    return {"median_us": float(med), "iqr_us": float(q3 - q1), "calls": number * repeats}


def paired(fa: Callable[[], object], fb: Callable[[], object], rounds: int = 15, min_time: float = 0.02) -> dict:
    """The ratio time(fa) / time(fb), from ``rounds`` pairs of back-to-back batches.

    The machine's speed drifts by up to 2x over seconds (other tenants): timing the two
    in alternation and taking the median of the per-round ratios keeps that drift out of
    the ratio, where two separate medians would not."""
    numbers = [_batch_size(fn, min_time, 2) for fn in (fa, fb)]
    ta: list[float] = []
    tb: list[float] = []
    for _ in range(rounds):
        for fn, number, acc in ((fa, numbers[0], ta), (fb, numbers[1], tb)):
            t = time.perf_counter()
            for _ in range(number):
                fn()
            acc.append((time.perf_counter() - t) / number * 1e6)
    ratios = np.array(ta) / np.array(tb)
    q1, med, q3 = np.percentile(ratios, [25, 50, 75])
    return {"ratio_median": float(med), "ratio_iqr": float(q3 - q1), "a_median_us": float(np.median(ta)),
            "b_median_us": float(np.median(tb)), "rounds": rounds}


def bare_pinocchio(mech) -> Callable[[np.ndarray, np.ndarray], None]:
    """The Pinocchio calls of one ``update`` and the reads of their results, nothing else:
    the floor any implementation on Pinocchio pays for the same quantities.

    One pass at the estimate (the estimator reads the closures' maps from it, the law
    everything): M, C q_dot + g, g, and the placements, Jacobians and accelerations of the
    closure and task frames.
    """
    model, data = mech.model, mech.model.createData()
    frames = []
    for c in list(mech.closures) + [t for t in mech.tasks.values() if isinstance(t, FrameTask)]:
        for name in (c.frame_a, c.frame_b):
            if name is not None and model.getFrameId(name) not in frames:
                frames.append(model.getFrameId(name))

    def run(q, qdot):
        # The reads are part of the floor: a Python implementation must fetch the results.
        pin.computeAllTerms(model, data, q, qdot)
        pin.updateFramePlacements(model, data)
        _ = (data.M, data.nle, data.g)
        for f in frames:
            _ = data.oMf[f].homogeneous
            pin.getFrameJacobian(model, data, f, _LOCAL)
            _ = pin.getFrameAcceleration(model, data, f, _LOCAL).vector

    return run


def bindings_floor(mech) -> Callable[[np.ndarray, np.ndarray], None]:
    """One ``computeAllTerms`` and ``updateFramePlacements`` through Pinocchio's Python bindings:
    the least a Python caller pays for a step's dynamics on this model (the floor the Python
    ``update`` and ``torque`` are compared with)."""
    model, data = mech.model, mech.model.createData()

    def run(q, qdot):
        pin.computeAllTerms(model, data, q, qdot)
        pin.updateFramePlacements(model, data)

    return run


def bare_native_us(mech, q: np.ndarray, qdot: np.ndarray, repeats: int, calls: int = 20_000) -> dict:
    """The Pinocchio calls of one ``update`` made and timed in a C++ loop (no Python in
    between): median and IQR over ``repeats`` batches of ``calls`` [us]."""
    core = mech.evaluator.core
    core.bare_seconds(q, qdot, calls // 10)
    times = [core.bare_seconds(q, qdot, calls) * 1e6 for _ in range(repeats)]
    q1, med, q3 = np.percentile(times, [25, 50, 75])
    return {"median_us": float(med), "iqr_us": float(q3 - q1), "calls": calls * repeats}


def _trajectory(mech, samples: int = 200):
    """Consistent states along the mechanism's default motion (from a short simulation)."""
    traj, _, q0, qd0 = default_motion(mech)
    ctrl = TrackingController(mech, traj, 480, 45)
    res = simulate(mech, ctrl, samples / 1000.0, 1000.0, q0, qd0, measure="full")
    return traj, res


def _update_step(ctrl, res, readings) -> Callable[[], object]:
    """One ``update`` per call along a logged path (``readings``: (t, q_a, qdot_a) per step),
    the controller reset to the log's first state each time the path starts over."""
    mech = ctrl.mechanism
    it = {"k": 0}

    def step():
        k = it["k"] % len(readings)
        if k == 0:
            ctrl.reset(res.q[0, mech.active], res.q[0, mech.passive])
        it["k"] += 1
        return ctrl.update(*readings[k])

    return step


def control_step_benchmarks(repeats: int) -> dict:
    mech = mechanisms.load("aghili-slider")
    traj, res = _trajectory(mech)
    states = list(zip(res.t, res.q, res.qdot))
    # The encoder readings, made once: the step is timed, not the indexing of a log.
    readings = [(t, q[mech.active].copy(), qdot[mech.active].copy()) for t, q, qdot in states]
    out: dict = {}
    steps: dict[str, Callable[[], object]] = {}
    cases = [(mech, law, alloc) for law in ("paper", "consistent") for alloc in ("min-norm", "bounded", "min-max")]
    for m, law, alloc in cases:
        ctrl = TrackingController(m, traj, 480, 45, law=law, allocation=alloc,
                                  torque_limit=3.2 if alloc != "min-norm" else None)
        ctrl.reset(res.q[0, mech.active], res.q[0, mech.passive])
        step = _update_step(ctrl, res, readings)
        out[f"update {law} {alloc}"] = measure(step, repeats)
        steps[f"update {law} {alloc}"] = step
    it = {"k": 0}
    bare = bare_pinocchio(mech)

    def bare_step():
        _, q, qdot = states[it["k"] % len(states)]
        it["k"] += 1
        bare(q, qdot)

    out["bare pinocchio"] = measure(bare_step, repeats)
    steps["bare pinocchio"] = bare_step
    out["bare pinocchio (C++)"] = bare_native_us(mech, res.q[0], res.qdot[0], repeats)
    Kp, Kd = 480.0 * np.eye(2), 45.0 * np.eye(2)

    def ref_step():
        t, q, qdot = states[it["k"] % len(states)]
        it["k"] += 1
        st = reference.evaluate(mech, q, qdot)
        reference.passive_velocity(st, qdot[mech.active])
        xd, vd, ad = traj(t)
        return reference.tracking_torque(st, None, xd, vd, ad, Kp, Kd, "consistent")

    out["reference consistent min-norm"] = measure(ref_step, repeats)
    plant = InternalPlant(mech)
    plant.hold(np.full(mech.n, 0.5))

    def fd_step():
        t, q, qdot = states[it["k"] % len(states)]
        it["k"] += 1
        return plant.qdd(q, qdot)

    out["forward dynamics"] = measure(fd_step, repeats)
    main = steps["update consistent min-norm"]
    out["paired"] = {"update_over_bare": paired(main, steps["bare pinocchio"], 3 * repeats),
                     "reference_over_update": paired(ref_step, main, 3 * repeats)}
    out["paired"]["update_over_bare_cpp"] = paired_cpp(main, mech, res.q[0], res.qdot[0], 3 * repeats)
    return out


def redundancy_benchmarks(repeats: int) -> dict:
    """The allocations of redundant actuation on the 4RRR's default path (n = 4, d = 3): the
    update with the bounded allocation when no limit binds (no QP), when its limit binds (the
    QP of (16)), weighted, min-max (its LP every step) and preload (its QP every step: the
    floors always bind), paired."""
    from ..simulation.backlash import plan_preload

    mech = mechanisms.load("four-rrr")
    motion = default_motion(mech)
    base = TrackingController(mech, motion.trajectory, 400.0, 40.0)
    res = simulate(mech, base, 3.0, 1000.0, motion.q0, motion.qdot0)
    plan = plan_preload(base, res, 0.1, samples=300)
    readings = [(t, q[mech.active].copy(), qdot[mech.active].copy()) for t, q, qdot in zip(res.t, res.q, res.qdot)]
    settings: dict[str, dict[str, Any]] = {
        "bounded, no limit binding": {"allocation": "bounded"},
        "bounded, limit binding": {"allocation": "bounded", "torque_limit": 0.6},
        "weighted": {"allocation": "weighted", "weights": [1.0, 2.0, 1.0, 2.0]},
        "min-max, limit binding": {"allocation": "min-max", "torque_limit": 0.6},
        "preload": {"allocation": "preload", "preload": plan.schedule},
    }
    steps: dict[str, Callable[[], object]] = {}
    out: dict = {}
    for name, kw in settings.items():
        ctrl = TrackingController(mech, motion.trajectory, 400.0, 40.0, **kw)
        steps[name] = step = _update_step(ctrl, res, readings)
        out[f"update four-rrr {name}"] = measure(step, repeats)
    out["paired"] = {
        "preload_over_bounded_binding": paired(steps["preload"], steps["bounded, limit binding"], 3 * repeats),
        "weighted_over_bounded_binding": paired(steps["weighted"], steps["bounded, limit binding"], 3 * repeats),
        "preload_over_bounded_free": paired(steps["preload"], steps["bounded, no limit binding"], 3 * repeats),
        "bounded_binding_over_free": paired(steps["bounded, limit binding"], steps["bounded, no limit binding"],
                                            3 * repeats),
        "min_max_over_bounded_binding": paired(steps["min-max, limit binding"], steps["bounded, limit binding"],
                                               3 * repeats),
        "bounded_binding_over_floor": paired(steps["bounded, limit binding"],
                                             partial(bindings_floor(mech), res.q[0], res.qdot[0]), 3 * repeats),
    }
    return out


def study_benchmark(quick: bool) -> dict:
    """The study machinery on the paper's experiment (3 s at 1 kHz, consistent law, ideal
    conditions: the compiled loop, the shortest trial and so the hardest case for overhead):
    trials per second per core, the study's time per trial against the same runs made by bare
    ``simulate`` calls in a loop, and the speed-up from one to two local workers (clusters
    started and warmed before the clock; the summary and figures, written once per study, left
    out)."""
    import tempfile

    try:
        from distributed import Client, LocalCluster
    except ImportError:
        return {"error": "dask[distributed] is not installed (pip install 'projctl[studies]')"}
    from .experiments.paper import desired_path
    from .studies import parse, run_study

    draws = 16 if quick else 48
    spec_data = {"name": "bench", "mechanism": "aghili-slider", "motion": "paper", "duration": 3.0, "seed": 1,
                 "draws": draws, "controllers": [{"name": "consistent", "law": "consistent"}],
                 "scenarios": [{"name": "ideal", "velocity": "measured"}]}
    spec = parse(spec_data)
    mech = mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()

    def bare() -> float:
        start = time.perf_counter()
        for _ in spec.trials():
            simulate(mech, TrackingController(mech, desired_path(), 480.0, 45.0), 3.0, 1000.0, q0, qd0)
        return time.perf_counter() - start

    # Both clusters stay up, and the three measurements alternate over the rounds (the medians
    # are taken): the machine's speed drifts, as for the paired ratios above.
    rounds = 1 if quick else 3
    times: dict[str, list[float]] = {"bare": [], "1": [], "2": []}
    with contextlib.ExitStack() as stack:
        clients = {}
        for workers in (1, 2):
            cluster = stack.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                       dashboard_address=None, silence_logs=40))
            client = stack.enter_context(Client(cluster))
            client.wait_for_workers(workers)
            # A warm-up study first: each worker imports projctl and builds the mechanism once.
            warm = parse({**spec_data, "draws": 2 * workers, "seed": 99})
            with tempfile.TemporaryDirectory() as tmp:
                run_study(warm, tmp, client=client, progress=False, report=False, batch=1)
            clients[workers] = client
        for _ in range(rounds):
            times["bare"].append(bare())
            for workers, client in clients.items():
                with tempfile.TemporaryDirectory() as tmp:
                    start = time.perf_counter()
                    run_study(spec, tmp, client=client, progress=False, report=False)
                    times[str(workers)].append(time.perf_counter() - start)
    med = {k: float(np.median(v)) for k, v in times.items()}
    out: dict = {"trials": draws, "rounds": rounds, "bare_simulate_s": med["bare"] / draws,
                 "study_1_workers_s": med["1"], "study_2_workers_s": med["2"]}
    per_trial = out["study_1_workers_s"] / draws
    out["trials_per_second_per_core"] = 1.0 / per_trial
    out["overhead_per_trial"] = per_trial / out["bare_simulate_s"] - 1.0
    out["speedup_1_to_2_workers"] = out["study_1_workers_s"] / out["study_2_workers_s"]
    return out


def paired_cpp(fn: Callable[[], object], mech, q: np.ndarray, qdot: np.ndarray, rounds: int,
               calls: int = 2000) -> dict:
    """The ratio of ``fn``'s time per call to the C++ time of the same Pinocchio calls
    (:func:`bare_native_us`), measured in alternating batches of one run."""
    core = mech.evaluator.core
    ta, tb = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        ta.append((time.perf_counter() - start) / calls * 1e6)
        tb.append(core.bare_seconds(q, qdot, calls) * 1e6)
    ratios = np.array(ta) / np.array(tb)
    q1, med, q3 = np.percentile(ratios, [25, 50, 75])
    return {"ratio_median": float(med), "ratio_iqr": float(q3 - q1), "a_median_us": float(np.median(ta)),
            "b_median_us": float(np.median(tb)), "rounds": rounds}


def experiment_benchmark(repeats: int) -> dict:
    from .experiments.paper import desired_path

    from ..control.trajectory import Waypoints

    mech = mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    path = desired_path()

    def user_callable(t):  # a user's own trajectory: a plain Python function, no compiled form
        return path(t)  # (the sinusoid's scalar evaluation: it does not take an array of times)

    c, a, w, ph = (np.asarray(getattr(path, f)) for f in ("center", "amplitude", "omega", "phase"))

    def numpy_callable(t):  # the same function written with numpy: one call on the whole grid
        s, co = np.sin(w * t + ph), np.cos(w * t + ph)
        return c + a * s, a * w * co, -a * w * w * s

    # a spline through points of the paper's path (inside the workspace), quintic segments
    waypoints = Waypoints([path(t)[0] for t in (0.0, 0.75, 1.5, 2.25, 3.0)], [0.75] * 4)
    out = {}
    for label, traj in (("", path), ("callable_", user_callable), ("numpy_callable_", numpy_callable),
                        ("waypoints_", waypoints)):
        simulate(mech, TrackingController(mech, traj, 480, 45), 0.1, 1000.0, q0, qd0)
        walls = []
        for _ in range(repeats):
            ctrl = TrackingController(mech, traj, 480, 45)
            t = time.perf_counter()
            simulate(mech, ctrl, 3.0, 1000.0, q0, qd0)
            walls.append(time.perf_counter() - t)
        wall = float(np.median(walls))
        out.update({f"{label}wall_s": wall, f"{label}iqr_s": float(np.subtract(*np.percentile(walls, [75, 25]))),
                    f"{label}real_time_factor": 3.0 / wall})
    out["runs"] = repeats
    return out


def k_leg(k: int):
    """A generated planar mechanism: k RR legs joined at one point (N = 2k, r = 2(k-1), d = 2)."""
    from ..mechanisms.planar import Link, PlanarBuilder, two_link_ik
    from ..model.frames import Closure

    b = PlanarBuilder()
    guess = []
    target = (0.05, 0.08)  # off centre: the symmetric pose is singular for k = 2
    for i in range(k):
        ang = 2 * np.pi * i / k
        base = (0.3 * np.cos(ang), 0.3 * np.sin(ang))
        b.chain([Link(0.2, 0.3), Link(0.2, 0.25)], [f"m{i + 1}", f"p{i + 1}"], base=base)
        guess += list(two_link_ik(base, target, 0.2, 0.2, 1))
    closures = [Closure(f"p{i + 1}_tip", "p1_tip", translation=(0, 1)) for i in range(1, k)]
    mech = b.build([f"m{i + 1}" for i in range(k)], closures,
                   {"tip": FrameTask("p1_tip", translation=(0, 1))}, np.array(guess), name=f"{k}-leg")
    mech.home = mech.project(np.array(guess)).q
    return mech


SHARED_MODELS = os.environ.get("PROJCTL_MODELS", os.path.join("..", "shared", "models"))
"""Where the third-party robots are looked for (a folder of robot folders)."""


def _reason(exc: Exception) -> str:
    """Why a robot is left out of a benchmark: the error's message on one line, at most 160
    characters."""
    return " ".join(str(exc).split())[:160]


def shared_robots(folder: str = SHARED_MODELS) -> tuple[list, dict[str, str]]:
    """The robots of ``folder`` that load, on their own task (a file without one: the motors,
    x = q_a), and why the others are left out."""
    from ..errors import ProjctlError
    from ..model.files import load_robot

    mechs: list = []
    skipped: dict[str, str] = {}
    if not os.path.isdir(folder):
        return mechs, {"(all)": f"no folder {folder}"}
    for name in sorted(os.listdir(folder)):
        path = os.path.join(folder, name)
        if not os.path.isdir(path):
            continue
        try:
            mech = load_robot(path)
            traj, _, q0, _ = default_motion(mech)
            TrackingController(mech, traj, 480, 45).torque(0.0, q0, np.zeros(mech.N))
            mechs.append(mech)
        except (ProjctlError, ValueError) as exc:
            skipped[name] = _reason(exc)
    return mechs, skipped


def scale_benchmarks(repeats: int, quick: bool) -> tuple[list[dict], dict[str, str]]:
    mechs = [mechanisms.load(n) for n in mechanisms.names()]
    for mech in mechs:
        # The minimum-norm step (15) is what is compared with its Pinocchio calls, in Python and
        # in C++ (whose controller has no limits): a built-in's own limits are set aside here.
        mech.torque_limit = None
    mechs += [k_leg(k) for k in ((2, 4, 8) if quick else (2, 3, 4, 6, 8, 12, 16))]
    shared, skipped = shared_robots()
    mechs += shared
    rows: list[dict] = []
    with _timed_not_judged():
        for mech in mechs:
            if mech.contacts:  # its step holds its feet in their cones: timed standing (legged_benchmarks)
                skipped[mech.name] = "stands on its feet: timed in the legged rows, on its sway"
                continue
            _scale_row(mech, repeats, rows, skipped, shared)
    return rows, skipped


@contextlib.contextmanager
def _timed_not_judged():
    """projctl's log at ERROR only while the steps are timed: each timed controller would say
    again that a shared leg's home is near singular (the check says it once, at load), and
    the step is timed, not judged, here."""
    log = logging.getLogger("projctl")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def _scale_row(mech, repeats: int, rows: list[dict], skipped: dict[str, str], shared: list) -> None:
    """One row of :func:`scale_benchmarks` (or the reason in ``skipped``)."""
    from ..errors import ProjctlError

    try:
        traj, res = _trajectory(mech, 50)
    except Exception as exc:  # a shared robot that loads but does not run: say so, go on
        skipped[mech.name] = f"{type(exc).__name__}: " + _reason(exc)
        return
    ctrl = TrackingController(mech, traj, 480, 45)
    ctrl.reset(res.q[0, mech.active], res.q[0, mech.passive])
    readings = [(t, q[mech.active].copy(), qdot[mech.active].copy()) for t, q, qdot in zip(res.t, res.q, res.qdot)]
    step = _update_step(ctrl, res, readings)

    bare = bare_pinocchio(mech)
    step_t = measure(step, repeats)
    bare_t = measure(partial(bare, res.q[0], res.qdot[0]), repeats)
    floor = partial(bindings_floor(mech), res.q[0], res.qdot[0])
    it = {"k": 0}

    def torque_step():
        k = it["k"] % len(res.t)
        it["k"] += 1
        return ctrl.torque(res.t[k], res.q[k], res.qdot[k])

    over_floor = paired(step, floor, repeats)
    torque_over_floor = paired(torque_step, floor, repeats)
    ratio = paired_cpp(step, mech, res.q[0], res.qdot[0], repeats, calls=500)
    try:
        cpp, cpp_ratio = cpp_update_us(ctrl, res, repeats)
    except ProjctlError as exc:  # a controller the C++ API cannot take: say why, go on
        skipped[mech.name] = _reason(exc)
        return
    rows.append({"mechanism": mech.name, "N": mech.N, "n": mech.n, "r": mech.r,
                 "update_us": step_t["median_us"], "update_iqr_us": step_t["iqr_us"],
                 "bare_pinocchio_us": bare_t["median_us"], "bare_cpp_us": ratio["b_median_us"],
                 "update_over_bare_cpp": ratio["ratio_median"], "cpp_update_us": cpp,
                 "cpp_update_over_bare_cpp": cpp_ratio, "shared": mech in shared,
                 "floor_us": over_floor["b_median_us"], "update_over_floor": over_floor["ratio_median"],
                 "torque_us": torque_over_floor["a_median_us"], "torque_over_floor": torque_over_floor["ratio_median"]})


@contextlib.contextmanager
def _description_file(ctrl, duration: float):
    """The path of ``ctrl``'s description for the C++ API (what a C++ control loop loads), in a
    temporary folder removed on exit."""
    import tempfile

    from ..control.description import description_text
    from ..simulation.storage import write_text_atomic

    with tempfile.TemporaryDirectory() as tmp:
        yield str(write_text_atomic(os.path.join(tmp, "controller.txt"), description_text(ctrl, duration=duration)))


def cpp_update_us(ctrl: TrackingController, res, repeats: int, calls: int = 2000) -> tuple[float, float]:
    """The C++ API's ``update`` (``projctl::RealtimeController``, as a C++ control loop calls it)
    on the controller's description along the logged path ``res`` (its encoder readings at
    their times, cycled, the controller reset untimed where the path starts over), timed call
    by call in a C++ loop, ``calls`` a round, in rounds alternating with the Pinocchio calls of
    a step at the path's first state timed in a C++ loop: the median over the rounds of each
    round's median call [us], and the median of the per-round ratios (paired, so that the
    machine's drift stays out of the ratio). The median call leaves out the first call after
    each reset, whose kernels start cold."""
    from .. import _core

    mech = ctrl.mechanism
    core = mech.evaluator.core
    qa, va = np.ascontiguousarray(res.q[:, mech.active]), np.ascontiguousarray(res.qdot[:, mech.active])
    t, qhat_p = np.ascontiguousarray(res.t), res.q[0, mech.passive].copy()
    ns = np.empty(calls)
    with _description_file(ctrl, float(res.t[-1]) + 1.0) as path:
        times, ratios = [], []
        for _ in range(repeats):
            _core.testing.realtime_latencies(path, qa, va, t, qhat_p, ns)
            step = float(np.median(ns)) * 1e-9
            bare = core.bare_seconds(res.q[0], res.qdot[0], calls)
            times.append(step * 1e6)
            ratios.append(step / bare)
        return float(np.median(times)), float(np.median(ratios))


#: The shared robots that stand on their feet, with the frames they stand on (their files
#: have no ``contacts:``; docs/legged.md names the same feet).
SHARED_LEGGED = {"digit_like_2legs_6D": "foot,foot_left", "disney_robot": "right_foot,left_foot"}


def legged_robots(folder: str = SHARED_MODELS) -> tuple[list, dict[str, str]]:
    """The robots standing on a floating base: the built-in biped, the two-leg test robot
    (:mod:`projctl.testing.robots`) and, where ``folder`` has them, the shared robots of
    :data:`SHARED_LEGGED` on their feet; why any is left out."""
    import tempfile

    from ..errors import ProjctlError
    from ..model.files import load_robot
    from ..model.legged import flat_feet
    from ..testing.robots import two_leg_robot

    mechs = [mechanisms.load("biped")]
    skipped: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        mechs.append(load_robot(two_leg_robot(os.path.join(tmp, "two-leg")), name="two-leg"))
    for name, feet in SHARED_LEGGED.items():
        path = os.path.join(folder, name)
        if not os.path.isdir(path):
            skipped[name] = f"no folder {path}"
            continue
        try:
            mechs.append(load_robot(path, floating=True, contacts=flat_feet(feet)))
        except (ProjctlError, ValueError) as exc:
            skipped[name] = _reason(exc)
    return mechs, skipped


#: The length of the standing sway the legged rows are timed along [s]: one period of its
#: sideways motion (:func:`projctl.apps.motions.sway`).
STANDING_SECONDS = 2.0


def legged_benchmarks(repeats: int, folder: str = SHARED_MODELS) -> tuple[list[dict], dict[str, str]]:
    """Each legged robot standing in double support on its sway (docs/legged.md), timed along
    the encoder readings of a closed-loop run of :data:`STANDING_SECONDS` on the internal plant
    (its feet held as closures): the Python ``update`` against the floor
    (:func:`bindings_floor`), paired, and the median of each [us]; the C++ API's ``update`` on
    its description along the same readings against the same Pinocchio calls in C++
    (:func:`cpp_update_us`); and the shares of the statuses along the path.

    The readings come from a run, not from a state held at home: with the encoders held while
    the pelvis command moves on, the tracking error grows until the feet can no longer give
    the demanded motion, and a third to a half of the steps after the first half second take
    the "contact-unmet" fallback, a second QP that a standing robot does not solve."""
    from collections import Counter

    from ..errors import ProjctlError
    from .motions import sway

    rows: list[dict] = []
    mechs, skipped = legged_robots(folder)
    with _timed_not_judged():
        for mech in mechs:
            _, _, q0, qd0 = default_motion(mech)
            ctrl = TrackingController(mech, sway(mech), 480, 45)
            try:
                res = simulate(mech, ctrl, STANDING_SECONDS, 1000.0, q0, qd0, measure="full")
            except ProjctlError as exc:  # a robot that does not stand on the internal plant: say why, go on
                skipped[mech.name] = _reason(exc)
                continue
            readings = [(t, q[mech.active].copy(), qdot[mech.active].copy()) for t, q, qdot in zip(res.t, res.q, res.qdot)]
            step = _update_step(ctrl, res, readings)
            # one pass untimed (the kernels' warm starts made), its statuses kept
            statuses = Counter(str(step().status) for _ in readings)
            floor = partial(bindings_floor(mech), res.q[0], res.qdot[0])
            pair = paired(step, floor, 3 * repeats)
            try:
                cpp, cpp_ratio = cpp_update_us(ctrl, res, repeats)
            except ProjctlError as exc:  # a controller the C++ API cannot take: say why, go on
                skipped[mech.name] = _reason(exc)
                continue
            rows.append({"mechanism": mech.name, "N": mech.N, "n": mech.n, "r": mech.r,
                         "contacts": len(mech.contacts), "update_us": pair["a_median_us"],
                         "floor_us": pair["b_median_us"], "update_over_floor": pair["ratio_median"],
                         "update_over_floor_iqr": pair["ratio_iqr"], "cpp_update_us": cpp,
                         "cpp_update_over_bare_cpp": cpp_ratio,
                         "statuses": {k: v / len(readings) for k, v in sorted(statuses.items())}})
    return rows, skipped


def memory_benchmark(duration: float = 60.0) -> dict:
    """Traced memory sampled once per simulated second of a long run (the log is preallocated)."""
    from .experiments.paper import desired_path

    mech = mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    samples = []

    class Probe(InternalPlant):
        def advance(self, tau_a, dt):
            self.count = getattr(self, "count", 0) + 1
            if self.count % 1000 == 0:
                samples.append(tracemalloc.get_traced_memory()[0])
            super().advance(tau_a, dt)

    ctrl = TrackingController(mech, desired_path(), 480, 45)
    tracemalloc.start()
    simulate(mech, ctrl, duration, 1000.0, q0, qd0, plant=Probe(mech))
    tracemalloc.stop()
    s = np.array(samples[2:], dtype=float)  # after warm-up
    slope = float(np.polyfit(np.arange(s.size) * 1000.0, s, 1)[0]) if s.size > 2 else float("nan")
    return {"duration_s": duration, "traced_start_kB": float(s[0] / 1e3), "traced_end_kB": float(s[-1] / 1e3),
            "growth_bytes_per_step": slope}


_RSS_PROBE = """
import json
from projctl import mechanisms
from projctl.control import TrackingController
from projctl.simulation import simulate
from projctl.apps.experiments.paper import desired_path

def rss_kB():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))

mech = mechanisms.load("aghili-slider")
q0, qd0 = mech.initial_state()
simulate(mech, TrackingController(mech, desired_path()), 1.0, q0=q0, qdot0=qd0)
out = []
for duration in (DURATION / 6, DURATION, DURATION):
    before = rss_kB()
    r = simulate(mech, TrackingController(mech, desired_path()), duration, q0=q0, qdot0=qd0)
    after = rss_kB()
    log_kB = sum(getattr(r, name).nbytes for name in ("t", "q", "qdot", "tau_a", "x", "x_d", "phi")) / 1e3
    del r
    out.append({"duration_s": duration, "loop": "compiled", "rss_before_kB": before, "rss_after_kB": after,
                "rss_after_free_kB": rss_kB(), "log_kB": log_kB})
print(json.dumps(out))
"""


def compiled_memory_benchmark(duration: float = 60.0) -> list[dict]:
    """The compiled loop's memory (C++ allocations, which tracemalloc does not see): the
    resident size of a child process before and after runs of two lengths, the log freed;
    flat memory means the same resident size after a short and a long run."""
    import subprocess
    import sys

    if not os.path.exists("/proc/self/status"):
        return [{"error": "no /proc/self/status on this system: resident size not measured"}]
    done = subprocess.run([sys.executable, "-c", _RSS_PROBE.replace("DURATION", repr(duration))],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return [{"error": done.stderr[-500:]}]
    return json.loads(done.stdout.strip().splitlines()[-1])


def latency_benchmark(calls: int = 100_000) -> dict:
    """Per-call latency of ``update`` over ``calls`` consecutive calls on the paper's path (the
    readings of a logged run, cycled, the estimator reset at each cycle's start), with the
    garbage collector on and, in a second pass, off: median and tail percentiles [us]."""
    import gc

    from .experiments.paper import desired_path

    mech = mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    ctrl = TrackingController(mech, desired_path(), 480, 45)
    res = simulate(mech, ctrl, 3.0, 1000.0, q0, qd0, measure="full")
    readings = [(float(t), q[mech.active].copy(), qd[mech.active].copy()) for t, q, qd in zip(res.t, res.q, res.qdot)]
    out: dict = {"calls": calls}
    for label, collect in (("gc_on", True), ("gc_off", False)):
        ctrl = TrackingController(mech, desired_path(), 480, 45)
        times = np.empty(calls)
        clock = time.perf_counter_ns
        was_enabled = gc.isenabled()
        if not collect:
            gc.disable()
        try:
            k = 0
            for i in range(calls):
                if k == len(readings):
                    k = 0
                if k == 0:
                    ctrl.reset(res.q[0, mech.active], res.q[0, mech.passive])
                t, qa, va = readings[k]
                start = clock()
                ctrl.update(t, qa, va)
                times[i] = clock() - start
                k += 1
        finally:
            if was_enabled:
                gc.enable()
        out[label] = _percentiles(times / 1e3)
    # The machine's own tail, timed the same way: a call doing fixed arithmetic in C++ for about
    # the update's median. Its p99.9 / median is the floor of any call's on this machine.
    from .. import _core

    def from_python_us(iterations: int) -> float:
        # (the median of a few calls: one call an interrupt lengthens would stop the search
        # short, and the fixed work would last a fraction of the update's median)
        took = np.empty(21)
        for j in range(took.size):
            start = clock()
            _core.testing.busy(iterations)
            took[j] = clock() - start
        return float(np.median(took)) / 1e3

    iterations = _iterations_lasting(out["gc_on"]["median_us"], from_python_us, 1000)
    times = np.empty(calls)
    for i in range(calls):
        start = clock()
        _core.testing.busy(iterations)
        times[i] = clock() - start
    out["fixed_work"] = _percentiles(times / 1e3)
    # The C++ API's update (what a C++ control loop calls) on the same path, timed call by call
    # in C++, and the same fixed arithmetic timed there for as long as its median.
    with _description_file(TrackingController(mech, desired_path(), 480, 45), 3.0) as path:
        ns = np.empty(calls)
        _core.testing.realtime_latencies(path, np.ascontiguousarray(res.q[:, mech.active]),
                                 np.ascontiguousarray(res.qdot[:, mech.active]), np.ascontiguousarray(res.t),
                                 res.q[0, mech.passive].copy(), ns)
    out["cpp"] = _percentiles(ns / 1e3)
    probe = np.empty(200)

    def in_cpp_us(iterations: int) -> float:
        _core.testing.busy_latencies(iterations, probe)
        return float(np.median(probe)) / 1e3

    _core.testing.busy_latencies(_iterations_lasting(out["cpp"]["median_us"], in_cpp_us, 10), ns)
    out["fixed_work_cpp"] = _percentiles(ns / 1e3)
    return out


def _iterations_lasting(target_us: float, call_us: Callable[[int], float], iterations: int) -> int:
    """The iterations of the core's fixed arithmetic (``_core.testing.busy``) whose call, timed by
    ``call_us`` [us], lasts at least ``target_us``: from ``iterations`` up, 30 % a try."""
    while call_us(iterations) < target_us:
        iterations = int(iterations * 1.3) + 1
    return iterations


def _percentiles(us: np.ndarray) -> dict:
    p50, p99, p999, p9999 = np.percentile(us, [50, 99, 99.9, 99.99])
    return {"median_us": float(p50), "p99_us": float(p99), "p99.9_us": float(p999), "p99.99_us": float(p9999),
            "max_us": float(us.max()), "p99.9_over_median": float(p999 / p50)}


def machine() -> dict:
    return {"python": platform.python_version(), "machine": platform.machine(), "processor": platform.processor(),
            "cpus": os.cpu_count(), "numpy": np.__version__, "pinocchio": pin.__version__}


def run(quick: bool = False, progress: bool = False) -> dict:
    """Every benchmark; ``progress``: a bar over the stages (updated between them, outside
    every timed region)."""
    repeats = 3 if quick else 7
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=9, desc="bench", unit="stage", leave=False)

    def stage(name: str) -> None:
        if bar is not None:
            bar.set_postfix_str(name)
            bar.update()

    results: dict = {"machine": machine()}
    results["control"] = control_step_benchmarks(repeats)
    stage("control step")
    redundancy = redundancy_benchmarks(repeats)
    results["control"]["paired"].update(redundancy.pop("paired"))
    results["control"].update(redundancy)
    stage("redundancy")
    results["experiment"] = experiment_benchmark(1 if quick else 3)
    stage("experiment")
    results["scale"], results["scale_skipped"] = scale_benchmarks(repeats, quick)
    stage("mechanisms")
    results["legged"], results["legged_skipped"] = legged_benchmarks(repeats)
    stage("legged")
    results["latency"] = latency_benchmark(20_000 if quick else 100_000)
    stage("latency")
    results["memory"] = memory_benchmark(10.0 if quick else 60.0)
    stage("memory")
    results["memory_compiled_loop"] = compiled_memory_benchmark(10.0 if quick else 60.0)
    stage("compiled loop memory")
    results["study"] = study_benchmark(quick)
    stage("study")
    if bar is not None:
        bar.close()
    paired_ratios = results["control"].pop("paired")
    results["paired"] = paired_ratios
    results["ratios"] = {key: v["ratio_median"] for key, v in paired_ratios.items()}
    results["ratios"]["real_time_factor"] = results["experiment"]["real_time_factor"]
    return results


def format_report(r: dict) -> str:
    lines = [f"machine: {r['machine']}", "", f"{'control step (aghili-slider)':<36} {'median [us]':>12} {'IQR [us]':>9}"]
    for k, v in r["control"].items():
        lines.append(f"{k:<36} {v['median_us']:>12.1f} {v['iqr_us']:>9.1f}")
    e = r["experiment"]
    lines += ["", f"paper experiment, 3 s at 1 kHz, RK4 plant: {e['wall_s']:.3f} s wall, "
                  f"{e['real_time_factor']:.1f}x real time; a Python callable {e['callable_real_time_factor']:.1f}x "
                  f"(scalar-only; written with numpy {e['numpy_callable_real_time_factor']:.1f}x), "
                  f"waypoints {e['waypoints_real_time_factor']:.1f}x"]
    lines += ["", f"{'mechanism':<19} {'N':>3} {'n':>3} {'r':>3} {'update [us]':>11} {'torque [us]':>11} "
                  f"{'floor [us]':>10} {'update/floor':>12} {'torque/floor':>12} {'bare pin [us]':>13} "
                  f"{'C++ pin [us]':>12} {'update/C++':>10} {'C++ update [us]':>15} {'ratio':>6}"]
    for row in r["scale"]:
        lines.append(f"{row['mechanism']:<19} {row['N']:>3} {row['n']:>3} {row['r']:>3} {row['update_us']:>11.1f} "
                     f"{row['torque_us']:>11.1f} {row['floor_us']:>10.2f} {row['update_over_floor']:>12.2f} "
                     f"{row['torque_over_floor']:>12.2f} {row['bare_pinocchio_us']:>13.1f} {row['bare_cpp_us']:>12.2f} "
                     f"{row['update_over_bare_cpp']:>10.2f} {row['cpp_update_us']:>15.2f} "
                     f"{row['cpp_update_over_bare_cpp']:>6.2f}")
    lines.append("  (floor: one computeAllTerms + updateFramePlacements through Pinocchio's Python bindings; "
                 "update/floor, torque/floor paired)")
    for name, why in r.get("scale_skipped", {}).items():
        lines.append(f"  (not timed: {name}: {why})")
    if r.get("legged") is not None:
        lines += ["", f"{'standing on its feet (sway)':<28} {'N':>3} {'n':>3} {'r':>3} {'feet':>4} {'update [us]':>11} "
                      f"{'floor [us]':>10} {'update/floor':>12} {'IQR':>5} {'C++ update [us]':>15} {'C++/bare C++':>12} "
                      f"{'ok [%]':>6}"]
        for row in r["legged"]:
            lines.append(f"{row['mechanism']:<28} {row['N']:>3} {row['n']:>3} {row['r']:>3} {row['contacts']:>4} "
                         f"{row['update_us']:>11.1f} {row['floor_us']:>10.2f} {row['update_over_floor']:>12.2f} "
                         f"{row['update_over_floor_iqr']:>5.2f} {row.get('cpp_update_us', float('nan')):>15.1f} "
                         f"{row.get('cpp_update_over_bare_cpp', float('nan')):>12.2f} "
                         f"{100 * row.get('statuses', {}).get('ok', float('nan')):>6.1f}")
        lines.append(f"  (along {STANDING_SECONDS:g} s of a closed-loop sway on the internal plant; ok: the share of "
                     "its steps whose status is ok, the others' statuses in the JSON)")
        for name, why in r.get("legged_skipped", {}).items():
            lines.append(f"  (not timed: {name}: {why})")
    lat = r.get("latency")
    if lat:
        lines += ["", f"latency of update over {lat['calls']} consecutive calls [us]:   median     p99   p99.9  p99.99"
                      "     max  p99.9/median"]
        names = {"gc_on": "from Python, garbage collector on", "gc_off": "from Python, garbage collector off",
                 "fixed_work": "fixed work, timed from Python", "cpp": "from C++ (RealtimeController)",
                 "fixed_work_cpp": "fixed work, timed in C++"}
        for label in [k for k in names if k in lat]:
            v = lat[label]
            name = names[label]
            lines.append(f"  {name:<40} {v['median_us']:7.1f} {v['p99_us']:7.1f} "
                         f"{v['p99.9_us']:7.1f} {v['p99.99_us']:7.1f} {v['max_us']:7.0f}  {v['p99.9_over_median']:12.2f}")
    m = r["memory"]
    lines += ["", f"memory over {m['duration_s']:.0f} s: traced {m['traced_start_kB']:.0f} kB -> {m['traced_end_kB']:.0f} kB, "
                  f"growth {m['growth_bytes_per_step']:.3f} bytes/step"]
    for row in r.get("memory_compiled_loop", []):
        if "error" in row:
            lines.append(f"compiled loop memory: {row['error']}")
        else:
            lines.append(f"compiled loop over {row['duration_s']:.0f} s: resident {row['rss_before_kB']} kB -> "
                         f"{row['rss_after_kB']} kB (log {row['log_kB']:.0f} kB), {row['rss_after_free_kB']} kB once "
                         "the log is freed")
    st = r.get("study", {})
    if "error" in st:
        lines += ["", f"study: {st['error']}"]
    elif st:
        lines += ["", f"study of {st['trials']} paper experiments: {st['trials_per_second_per_core']:.1f} trials/s per "
                      f"core, overhead {100 * st['overhead_per_trial']:.1f} % a trial against bare simulate "
                      f"({st['bare_simulate_s'] * 1e3:.1f} ms), speed-up 1 -> 2 workers "
                      f"{st['speedup_1_to_2_workers']:.2f}x"]
    lines += ["", "ratios from paired batches (median of the per-round ratios, IQR):"]
    for key, v in r["paired"].items():
        lines.append(f"  {key:<28} {v['ratio_median']:6.2f}  ({v['ratio_iqr']:.2f})")
    lines.append(f"  {'real_time_factor':<28} {r['ratios']['real_time_factor']:6.1f}")
    return "\n".join(lines)


def main(json_path: str | None = None, quick: bool = False, progress: bool = False) -> int:
    r = run(quick, progress)
    print(format_report(r))
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(r, fh, indent=2)
    return 0
