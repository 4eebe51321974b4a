"""The ``projctl`` command line: mechanisms, check, simulate, reproduce, study, excite, identify, bench."""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError, ProjctlError


def _allocation_options(parser, preload: bool) -> None:
    """--allocation, --torque-limit and --weights, the same for simulate and export (export
    has no preload: its patterns are planned on a run)."""
    methods = ["min-norm", "bounded", "min-max", "weighted"] + (["preload"] if preload else [])
    parser.add_argument("--allocation", choices=methods, default="min-norm",
                        help="how the motors share the torque: eq. (15), (16) within the limits, the least peak "
                             "ratio, by weights" + (", or keeping each motor's torque on one side of zero (a preload "
                                                    "against backlash)" if preload else "")
                             + " (default %(default)s)")
    parser.add_argument("--torque-limit", type=float, default=None,
                        help="[N m], all motors (default: the robot file's limits, else none)")
    parser.add_argument("--weights", type=_weights, default=None,
                        help="--allocation weighted: one weight per motor, comma-separated (default all 1)")


def _singular_margin_option(parser) -> None:
    parser.add_argument("--singular-margin", type=float, default=None,
                        help="the margin below which a step is near-singular (default: the robot file's controller: "
                             "singular_margin, else 0.01; docs/reliability.md)")


def _legged_options(parser) -> None:
    """--floating and --contacts, the same for every command that loads a robot to stand."""
    parser.add_argument("--floating", action="store_true",
                        help="stand the robot on a floating base, on its robot file's contacts: (docs/legged.md)")
    parser.add_argument("--contacts", default=None,
                        help="--floating: the feet of a robot file that names none, frames comma-separated (flat "
                             "feet with a square 0.15 x 0.15 m sole); a home that is no standing pose is stood "
                             "first (docs/legged.md)")


def _load(name: str, floating: bool = False, contacts: str | None = None, progress: bool = False):
    """A built-in or a robot folder; ``floating``: on a floating base, standing on its
    contacts (a robot file's ``contacts:``, or the frames named in ``contacts``, flat feet
    of :data:`projctl.model.legged.DEFAULT_SOLE`; a built-in that stands already does)."""
    from .. import mechanisms
    from ..model.files import load_robot

    if name in mechanisms.names():
        if contacts is not None:
            raise InputError(f"--contacts names the feet of a robot folder; the built-in {name!r} takes none (the "
                             "legged built-in 'biped' stands on its own feet)")
        mech = mechanisms.load(name)
        if floating and not mech.contacts:
            raise InputError(f"--floating: the built-in {name!r} has no feet on the ground; the legged built-in is "
                             "'biped'")
        return mech
    path = Path(name)
    if path.exists():
        if contacts is not None:
            from ..model.legged import flat_feet

            if not floating:
                raise InputError("--contacts names the feet of a floating base: add --floating")
            return load_robot(path, floating=True, contacts=flat_feet(contacts), progress=progress)
        return load_robot(path, floating=True, progress=progress) if floating else load_robot(path)
    raise InputError(f"unknown mechanism {name!r}: use one of {mechanisms.names()} or a folder with robot.urdf "
                       "and robot.yaml")


def cmd_mechanisms(args) -> int:
    from .. import mechanisms

    print(f"{'name':<15} {'N':>3} {'n':>3} {'r':>3} {'d':>3} {'n-d':>4}  description")
    for name in mechanisms.names():
        mech = mechanisms.load(name)
        p = mech.projection(mech.home)
        print(f"{name:<15} {mech.N:>3} {mech.n:>3} {mech.r:>3} {p.d:>3} {p.redundancy:>4}  {mech.description}")
    return 0


VERDICT_WIDTH = 200
"""The longest verdict line: its details go on the lines below, one clause each."""


def _verdict(head: str, details: str | list[str] = ()) -> None:
    """Print a verdict: one line of at most VERDICT_WIDTH characters, then its details, one
    clause (a '; '-separated part) per indented line."""
    parts = [p.strip() for p in details.split("; ")] if isinstance(details, str) else list(details)
    if len(head) > VERDICT_WIDTH:  # (a head is short by construction; never cut a word silently)
        parts.insert(0, head)
        head = head[: VERDICT_WIDTH - 26].rsplit(" ", 1)[0] + " ... (details below)"
    print(head)
    for part in filter(None, parts):
        print(f"  {part}")


def cmd_check(args) -> int:
    from ..model.diagnostics import (diagnose, diagnose_path, diagnose_workspace, format_table,
                                     require_assembled_home, sample_reachable, sample_verdict, undetermined_passive,
                                     verdict)

    from ..errors import AssemblyError

    try:
        mech = _load(args.name, args.floating, args.contacts, progress=not args.quiet)
    except AssemblyError as exc:  # the verdict of a robot file whose loops do not close
        _verdict("verdict: cannot be assembled: the loops do not close at the file's pose (details below)", str(exc))
        return 1
    require_assembled_home(mech, "check")
    unreachable = 0
    if args.log:
        rows = diagnose_path(mech, _read_log_q(args.log), every=args.every)
    elif args.walk:
        rows = diagnose_workspace(mech, samples=args.samples, step=args.step, seed=args.seed)
    else:
        qs, unreachable = sample_reachable(mech, args.samples, args.seed, progress=not args.quiet)
        rows = [diagnose(mech, q) for q in qs]
    print(f"{mech.name}: N = {mech.N}, n = {mech.n} motors {mech.active_names}, m = {mech.m}, r = {mech.r}")
    home = mech.projection(mech.home)
    kind = ("fully actuated" if home.d == mech.n else f"redundant by n - d = {mech.n - home.d}" if home.d < mech.n
            else f"underactuated by d - n = {home.d - mech.n}")
    print(f"at home: d = {home.d} degrees of freedom, n = {mech.n} motors: {kind}")
    if mech.chart is not None and mech.chart.changed:
        from collections import Counter

        rewritten = Counter(rw.kind.removeprefix("JointModel") for rw in mech.chart.changed)
        balls = len(mech.chart.balls)
        print("joints written as one-axis joints: " + ", ".join(f"{v} {k}" for k, v in rewritten.items())
              + (f" ({balls} ball joints as three angles, singular at a middle angle of 90 degrees)" if balls else ""))
    if mech.locked_idle:
        print(f"idle motions: {len(mech.locked_idle)}, handled by locking {mech.locked_idle} at home "
              "(robot.yaml 'idle: keep' keeps them)")
    joint, shift = mech.home_shift
    if shift > 1e-6:
        print(f"home: closing the loops moved it from the file's pose by up to {shift:.3g} (joint {joint!r})"
              + (f"; {mech.assembly_note}" if mech.assembly_note else ""))
    if len(rows) <= 20:
        print(format_table(rows))
        if unreachable:  # the verdict rests on few configurations: say how few, of how many drawn
            total = len(rows) + unreachable
            print(f"{total} motor positions drawn: {len(rows)} reached, {unreachable} out of reach "
                  f"({100 * unreachable / total:.1f} %); the verdict rests on the {len(rows)} reached")
    else:
        kinds = [sample_verdict(mech, r) for r in rows]
        total = len(rows) + unreachable
        shares = {k: kinds.count(k) for k in ("controllable", "near singular", "underactuated")}
        print(f"{total} motor positions drawn: " + ", ".join(f"{k} {100 * v / total:.1f} %" for k, v in shares.items())
              + f", out of reach {100 * unreachable / total:.1f} %")
        for key, label in (("assumption1_margin", "Assumption 1"), ("actuation_margin", "actuation")):
            worst = min(rows, key=lambda r: getattr(r, key))
            where = np.round(mech.task_value(worst.q), 4).tolist() if mech.tasks else []
            print(f"  smallest {label} margin {getattr(worst, key):.3g} at task point {where}")
    if mech.chart is not None and mech.chart.balls:
        from ..model.joints import chart_margin

        low = min(chart_margin(mech.chart, mech.coordinate_names, r.q) for r in rows)
        print(f"ball joints: smallest cos of a middle angle over the configurations {low:.3g} (0 at the chart's "
              "singularity)")
    if args.plot:
        _plot_margins(mech, rows, args.plot)
        print(f"margins over the sampled workspace drawn in {args.plot}")
    if args.log:
        from ..model.assembly import MANIFOLD_TOLERANCE

        off = [i for i, r in enumerate(rows) if not r.phi_norm <= MANIFOLD_TOLERANCE]
        if off:
            worst = max(rows[i].phi_norm for i in off)
            _verdict(f"verdict: the log is off the constraint manifold at {len(off)} of {len(rows)} rows checked",
                     [f"largest |phi| {worst:.3g} [rad or m] > {MANIFOLD_TOLERANCE:g} (first at row "
                      f"{off[0] * args.every}): it is not a log of this assembly of {mech.name!r}, so no margin here "
                      "applies to it"])
            return 1
    kind, detail = verdict(mech, rows)
    line = f"verdict: {kind} ({detail})"
    if len(line) <= VERDICT_WIDTH:
        print(line)
    else:
        _verdict(f"verdict: {kind}", detail)
    failed = [i for i, r in enumerate(rows) if not r.assumption1]
    if failed:
        d = rows[failed[0]]
        why = "underactuated (d > n)" if d.d > mech.n else "A_p loses column rank"
        _verdict(f"Assumption 1 FAILS at {len(failed)} of {len(rows)} configurations: {why}",
                 [f"undetermined passive joints: {undetermined_passive(mech, mech.projection(rows[failed[0]].q))}"])
        return 1
    print(f"Assumption 1 holds at all {len(rows)} configurations "
          f"(smallest margin {min(r.assumption1_margin for r in rows):.4g})")
    if mech.contacts:
        return _check_standing(mech)
    return 0


def _check_standing(mech) -> int:
    """A legged mechanism standing still at its home: whether some torque holds it there with
    every contact in its cone and sole (the controller's own allocation, at rest)."""
    from ..control import TrackingController
    from ..control.trajectory import Constant

    ctrl = TrackingController(mech, Constant(mech.task_value(mech.home)), 100.0, 20.0)
    out = ctrl.torque(0.0, mech.home, np.zeros(mech.N))
    w = np.asarray(out.contact_wrench).reshape(-1, 6)
    normal = float(w[:, 2].min())
    used = max(float(np.hypot(f[0], f[1]) / (c.mu * f[2])) if f[2] > 0 else np.inf
               for f, c in zip(w, mech.contacts))
    if out.status == "contact-unmet":
        _verdict("standing at home FAILS: no torque holds the robot still with every foot in its cone and sole "
                 "(contact-unmet)", [f"the closest plan: least normal force {normal:.3g} N, friction used up to "
                                     f"{100 * used:.0f} % of mu; the centre of mass may lie outside the soles "
                                     "(docs/legged.md)"])
        return 1
    print(f"standing at home: every foot in its cone and sole (least normal force {normal:.3g} N, friction used up "
          f"to {100 * used:.0f} % of mu, largest motor effort {np.abs(out.tau_a).max():.3g} "
          f"[{', '.join(sorted(set(mech.motor_units)))}])")
    return 0


def _plot_margins(mech, rows, path, task: str | None = None):
    """A picture of the Assumption 1 margin over the sampled workspace: the task's first two
    components for a planar mechanism (a map over the task plane), a 3-D scatter of its first
    three for a spatial one; colour: log10 of the margin. Written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..simulation.storage import write_atomic

    xs = np.array([mech.task_value(r.q, task) for r in rows])
    margin = np.log10(np.maximum([r.assumption1_margin for r in rows], 1e-16))
    k = xs.shape[1] if xs.ndim == 2 else 0
    units = mech.task_units(task)
    label = [f"task x{i} [{units[i]}]" for i in range(min(k, 3))] + ["(none)"] * (3 - min(k, 3))
    fig = plt.figure(figsize=(6.4, 5.0))
    if k >= 3 and np.ptp(xs[:, 2]) > 1e-9 * max(1.0, float(np.ptp(xs))):
        ax = fig.add_subplot(projection="3d")
        sc = ax.scatter(xs[:, 0], xs[:, 1], xs[:, 2], c=margin, cmap="viridis", s=12)
        ax.set_zlabel(label[2], labelpad=10)
        bar = {"pad": 0.14, "shrink": 0.8}  # (clear of the z axis's label)
    else:
        ax = fig.add_subplot()
        sc = ax.scatter(xs[:, 0], xs[:, 1] if k > 1 else np.zeros(len(xs)), c=margin, cmap="viridis", s=14)
        ax.set_aspect("equal", adjustable="datalim")
        bar = {}
    ax.set_xlabel(label[0])
    ax.set_ylabel(label[1])
    fig.colorbar(sc, ax=ax, label="log10 Assumption 1 margin, sigma_min(A_p) [1]", **bar)
    ax.set_title(f"{mech.name}: where is the workspace close to a singularity? ({len(rows)} samples)", fontsize=9)
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)
    return path


def _read_log_q(path: str) -> np.ndarray:
    """The configurations of a simulation log (log.npz), or an InputError saying what is wrong."""
    from ..errors import InputError

    try:
        with np.load(path, allow_pickle=False) as log:
            if "q" not in log.files:
                raise InputError(f"--log {path} has no 'q' array (it holds {log.files}); pass a log.npz written "
                                 "by projctl simulate")
            q = np.array(log["q"])
    except FileNotFoundError as exc:
        raise InputError(f"--log {path}: no such file") from exc
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"--log {path} is not a readable .npz log ({type(exc).__name__}: {exc})") from exc
    if q.ndim != 2 or q.shape[0] < 1 or q.dtype.kind not in "fiu" or not np.all(np.isfinite(q)):
        raise InputError(f"--log {path}: its 'q' must be one row of finite numbers per sample, got an array of "
                         f"shape {q.shape} ({q.dtype})")
    return q


def _read_trajectory(path: str):
    """--trajectory: a CSV of samples, or a YAML file with waypoints and durations."""
    from ..control.trajectory import trajectory_from_spec
    from ..errors import InputError

    p = Path(path)
    if p.suffix.lower() in (".yaml", ".yml"):
        import yaml

        from ..core import yamlfile

        try:
            spec = yamlfile.parse(p.read_text())
        except yaml.YAMLError as exc:
            raise InputError(f"--trajectory {path}: {yamlfile.message(exc)}") from exc
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"--trajectory {path}: not a readable text file ({exc})") from exc
        try:
            return trajectory_from_spec(spec, p.parent)
        except InputError as exc:
            raise InputError(f"--trajectory {path}: {exc}") from exc
    return trajectory_from_spec(str(p))


def _gain(own: dict, value: float | None, default: float, key: str) -> float:
    """An option's gain; absent (None): the robot file's ``controller:`` value ``own[key]``,
    else ``default``. (An explicit 0 stays 0, and is refused as a gain.)"""
    return own.get(key, default) if value is None else value


def _tracking_controller(mech, trajectory, args, own: dict, allocation: str | None = None, preload=None):
    """The tracking controller of ``simulate`` and ``export``: the options' law, gains,
    allocation, limits, weights and singular margin, else the robot file's ``controller:``
    (``own``: kp, kd, singular_margin, estimator_rate), else projctl's defaults."""
    from ..control import PassiveJointEstimator, TrackingController

    est = (PassiveJointEstimator(mech, rate=own["estimator_rate"], dt=1.0 / args.rate)
           if "estimator_rate" in own else None)
    made = TrackingController(mech, trajectory, _gain(own, args.kp, 480.0, "kp"), _gain(own, args.kd, 45.0, "kd"),
                              law=args.law, allocation=allocation or args.allocation, torque_limit=args.torque_limit,
                              rate=args.rate, weights=args.weights, estimator=est, preload=preload)
    margin = args.singular_margin if args.singular_margin is not None else own.get("singular_margin")
    if margin is not None:
        made.singular_margin = margin
    return made


def cmd_simulate(args) -> int:
    from .. import mechanisms
    from ..control import SetpointController, TrackingController
    from ..simulation import simulate
    from ..simulation.storage import prepare_folder, write_text_atomic
    from .motions import default_motion

    mech = _load(args.name, args.floating, args.contacts, progress=not args.quiet)
    traj, setpoint, q0, qd0 = default_motion(mech)
    if args.motion != "default" and not mech.contacts:
        raise InputError(f"--motion {args.motion}: {mech.name!r} does not stand on the ground; give it contacts "
                         "(docs/legged.md) or use --floating")
    if args.motion != "default" and (args.trajectory or args.law == "setpoint"):
        raise InputError(f"--motion {args.motion} is its own trajectory: drop --trajectory and --law setpoint")
    if args.motion == "sway":
        from .motions import sway

        traj = sway(mech)
    if args.trajectory:
        traj = _read_trajectory(args.trajectory)
        setpoint = np.asarray(traj(1e9)[0])
    ctrl: SetpointController | TrackingController
    # An explicit --kp 0 means a zero gain, which is refused (gains must be positive), not
    # "the default": only an absent option takes the default, the robot file's `controller:`
    # gains where it has them (tracking laws), else projctl's.
    own = mech.controller_gains if args.law != "setpoint" else {}
    if args.allocation != "preload" and (args.preload_floor is not None or args.preload_signs != "auto"):
        raise InputError("--preload-floor and --preload-signs belong to --allocation preload")
    if args.allocation == "preload" and (args.preload_floor is None or args.law == "setpoint"
                                         or args.motion == "weight-shift"):
        raise InputError("--allocation preload needs --preload-floor [N m] and a tracking law (not setpoint, not a "
                         "weight shift)")
    out = prepare_folder(args.out or f"results/simulate-{mech.name}", ["log.npz", "log.csv", "metrics.json",
                                                                       "replay.html", "tracking.png", "torques.png",
                                                                       "margins.png"])
    try:  # (the folder is held for the run: released at its end, whatever happens)
        if args.law == "setpoint":
            ctrl = SetpointController(mech, setpoint, Kp=_gain(own, args.kp, 150.0, "kp"),
                                      Kd=_gain(own, args.kd, 60.0, "kd"),
                                      allocation=args.allocation, torque_limit=args.torque_limit, rate=args.rate,
                                      weights=args.weights)
            qd0 = np.zeros(mech.N)
        else:
            def tracking(m, trajectory, allocation=args.allocation, preload=None):
                return _tracking_controller(m, trajectory, args, own, allocation, preload)

            preload = None
            if args.allocation == "preload":
                preload = _preload(args, mech, lambda: tracking(mech, traj, "min-norm"), q0, qd0)
            ctrl = tracking(mech, traj, preload=preload) if args.motion != "weight-shift" else None
        legged: dict = {}
        if args.motion == "weight-shift":
            from ..simulation.gait import simulate_gait
            from .motions import weight_shift

            phases = weight_shift(mech, duration=args.duration / 3)
            made: list = []

            def phase_controller(m, trajectory):
                made.append(tracking(m, trajectory))
                return made[-1]

            gait = simulate_gait(mech, phases, phase_controller, args.rate, plant=args.plant)
            res, ctrl, legged = gait.combined(), made[-1], gait.metrics()
        else:
            res = simulate(mech, ctrl, args.duration, args.rate, q0, qd0, plant=args.plant, progress=not args.quiet)
            if mech.contacts:
                from ..simulation.gait import contact_summary

                legged = contact_summary(res, mech)
        res.save_npz(out / "log.npz")
        res.save_csv(out / "log.csv")
        source = args.name if args.name in mechanisms.names() else str(Path(args.name).resolve())
        metrics = {**res.metrics(), "mechanism": mech.name, "source": source, "law": args.law,
                   "statuses": {str(k): int(v) for k, v in zip(*np.unique(res.status, return_counts=True))},
                   "kp": float(np.mean(np.diag(ctrl.Kp))), "kd": float(np.mean(np.diag(ctrl.Kd))),
                   "allocation": args.allocation, "effort_limit": args.torque_limit, "rate_Hz": args.rate,
                   "plant": args.plant, "motion": args.motion, "floating": bool(args.floating),
                   "contacts": args.contacts, **legged}
        write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
        from ..simulation.storage import write_atomic
        from .replay import run_figures, view

        for name, png in run_figures(res.arrays(), ctrl.torque_limit, ctrl.singular_margin, res.task_units,
                                     res.motor_units):
            write_atomic(out / f"{name}.png", functools.partial(Path.write_bytes, data=png))
        if args.html:
            view(out)
        error = _errors_in_words(res.errors_by_unit(res.task_units), args.law == "setpoint")
        print(f"{mech.name}, law {args.law}, allocation {args.allocation}, plant {args.plant}: {error}, "
              f"|phi| max {metrics['constraint_violation_max']:.1e}, peak motor efforts "
              f"{_efforts_in_words(metrics['effort_peak'], mech.motor_units)}, {metrics['wall_time_s']:.2f} s wall")
        if set(metrics["statuses"]) != {"ok"} and "statuses" not in legged:
            print(f"steps by status: {metrics['statuses']} (docs/reliability.md says what each means)")
        if legged:
            excess = legged["planned_wrench_excess_max_N"]
            print(f"feet: largest slip {legged['foot_slip_max_m'] * 1e3:.3f} mm, lift {legged['foot_lift_max_m'] * 1e3:.3f} "
                  f"mm, rotation {legged['foot_rotation_max_rad'] * 1e3:.3f} mrad; planned wrenches "
                  + ("in their cones and soles at every step" if excess <= 1e-6 else
                     f"outside their conditions by up to {excess:.3g} N")
                  + (f"; statuses {legged['statuses']}" if "statuses" in legged else ""))
        print(f"log, metrics.json, figures (tracking, torques, margins){' and replay.html' if args.html else ''} "
              f"written to {out}/")
        return 0
    finally:
        out.release()


def _preload(args, mech, minimum_norm, q0, qd0):
    """The preload of ``simulate --allocation preload``: the signs given, or the patterns
    planned on a minimum-norm pass of the same motion (``plan_preload``), said in one line."""
    from ..core.allocation import Preload
    from ..simulation import simulate
    from ..simulation.backlash import plan_preload

    floor = np.full(mech.n, float(args.preload_floor))
    if args.preload_signs != "auto":
        try:
            signs = np.array([float(s) for s in args.preload_signs.split(",")])
        except ValueError as exc:
            raise InputError(f"--preload-signs must be 'auto' or one +1 or -1 per motor, comma-separated; got "
                             f"{args.preload_signs!r}") from exc
        if signs.size != mech.n:
            raise InputError(f"--preload-signs must give one sign per motor ({mech.n}), got {signs.size}")
        return Preload(signs, floor)
    base = minimum_norm()
    if base.torque_limit is None:
        raise InputError("--allocation preload needs torque limits: give --torque-limit [N m] (or the robot file's "
                         "torque_limit)")
    plan = plan_preload(base, simulate(mech, base, args.duration, args.rate, q0, qd0), floor)
    crossings = int(np.sum(plan.crossings))
    print(f"preload planned on a minimum-norm pass: {len(plan.schedule.preloads)} sign pattern(s), {crossings} "
          f"planned zero crossing(s); " + ("backlash-free: every floor kept at every step" if
                                           plan.feasible_fraction >= 1.0 else
                                           f"NOT backlash-free: the floors cannot all be kept at "
                                           f"{100 * (1 - plan.feasible_fraction):.1f} % of the steps"))
    return plan.schedule


def _errors_in_words(by_unit: dict, final: bool) -> str:
    """The tracking error of positions [mm] and of angles [mrad] apart, in words."""
    words = {"m": ("mm", "positions"), "rad": ("mrad", "angles")}
    parts = []
    for unit, e in by_unit.items():
        shown, what = words[unit]
        parts.append(f"final error {e['final'] * 1e3:.4f} {shown}" if final else
                     f"rms error {e['rms'] * 1e3:.4f} {shown}, max {e['max'] * 1e3:.4f} {shown}")
        if len(by_unit) > 1:
            parts[-1] += f" ({what})"
    return "; ".join(parts)


def _efforts_in_words(peaks: list[float], units: tuple[str, ...]) -> str:
    """The motors' peak efforts with their units: one unit after the list where all share it."""
    values = np.round(peaks, 3).tolist()
    if len(set(units)) == 1:
        return f"{values} {units[0]}"
    return "[" + ", ".join(f"{v} {u}" for v, u in zip(values, units)) + "]"


def cmd_backlash(args) -> int:
    from .experiments.redundancy import backlash_study, summary, write_study

    mech = _load(args.name)
    traj = _read_trajectory(args.trajectory) if args.trajectory else None
    study = backlash_study(mech, args.band, duration=args.duration, torque_limit=args.torque_limit, trajectory=traj,
                           plant=args.plant, progress=not args.quiet)
    out = args.out or f"results/backlash-{mech.name}"
    write_study(study, out)
    print(summary(study))
    print(f"backlash.json and figures written to {out}/")
    return 0


def cmd_excite(args) -> int:
    from ..identification.excitation import design_excitation

    mech = _load(args.name)
    exc = design_excitation(mech, duration=args.duration, harmonics=args.harmonics, amplitude=args.amplitude,
                            base_frequency=args.base_frequency, seed=args.seed)
    out = Path(args.out or f"results/excite-{mech.name}.csv")
    out.parent.mkdir(parents=True, exist_ok=True)
    exc.write(out)
    print(f"{mech.name}: excitation of the motors {exc.names} over {exc.duration:g} s ({exc.harmonics} harmonics of "
          f"{exc.base_frequency:g} Hz)")
    print(f"  condition number of the stacked regressor {exc.condition:.3g}; max |tau_a| {exc.max_torque:.3g} N m, "
          f"max motor speed {exc.max_speed:.3g} rad/s, smallest margin (Assumption 1, the motors' rows of Z) "
          f"{exc.min_margin:.3g}")
    task = next(iter(mech.tasks.values()))
    print(f"trajectory written to {out} (t [s], then one column per motor [rad])")
    if tuple(getattr(task, "coordinates", ())) == exc.coordinates:
        print(f"run it on the robot (or projctl simulate {args.name} --trajectory {out}), log the encoders and the "
              "torques, then projctl identify")
    else:
        print(f"note: the default task of {mech.name} is not these joints: a robot file runs it with the joint task "
              f"'tasks: {{excitation: {{joints: {exc.names}}}}}' first")
    return 0


def cmd_identify(args) -> int:
    from .identify import run_identify

    mech = _load(args.name)
    out = args.out or f"results/identify-{mech.name}"
    ident, rep = run_identify(mech, args.data, args.poses, out, frame=args.frame, pose_noise=args.pose_noise,
                              encoder_noise=args.encoder_noise, validate=args.validate, cutoff_hz=args.cutoff)
    kin = rep.get("kinematic")
    if kin:
        print(f"calibration: {kin['identified']} of {kin['candidates']} geometric parameters and offsets identified; "
              f"measurement rms {kin['measurement_rms_before_m'] * 1e3:.4g} mm -> "
              f"{kin['measurement_rms_after_m'] * 1e3:.4g} mm")
        offs = ident.kinematic.offsets
        print("  encoder offsets [deg]: " + ", ".join(f"{m} {math.degrees(o):+.4f}"
                                                       for m, o in zip(mech.active_names, offs)))
    else:
        print("calibration: no poses given (--poses), the geometry and offsets keep their nominal values")
    dyn = rep["dynamic"]
    print(f"dynamics: {len(dyn['base_expressions'])} base parameters, condition number "
          f"{dyn['condition_number']:.3g}, torque rms per motor " + ", ".join(f"{x:.3g}" for x in dyn["torque_rms_N_m"])
          + " N m")
    print("  friction: " + "; ".join(f"{m} b = {b:.4g} N m s/rad, c = {c:.4g} N m" for m, b, c in
                                     zip(mech.active_names, ident.dynamic.friction.viscous,
                                         ident.dynamic.friction.coulomb)))
    if "torque_constants_N_m_per_A" in dyn:
        print("  torque constants [N m/A] (the first motor's nominal): " + ", ".join(
            f"{m} {k:.5g}" for m, k in zip(mech.active_names, dyn["torque_constants_N_m_per_A"])))
    val = rep.get("validation")
    if val:
        print("validation: torque prediction rms [N m], nominal -> identified: " + ", ".join(
            f"{m} {a:.3g} -> {b:.3g}" for m, a, b in zip(mech.active_names, val["nominal_rms_N_m"],
                                                      val["identified_rms_N_m"])))
    print(f"identified robot folder {out}/robot/, report.json, report.md and torques.png written to {out}/")
    return 0


def cmd_study(args) -> int:
    from .studies import load, run_study
    from .studies.report import write_report
    from .experiments.identification import IDENTIFICATION_STUDY

    if args.study == IDENTIFICATION_STUDY:
        from .experiments.identification import run_identification_study

        out = args.out or f"results/study-{IDENTIFICATION_STUDY}"
        summary = run_identification_study(out, draws=args.draws or 30, workers=args.workers,
                                           scheduler=args.scheduler, progress=not args.quiet)
        print(f"{IDENTIFICATION_STUDY}: {summary['ok']} of {summary['draws']} drawn plants; median max tracking error "
              f"[mm] with its {summary['level']:.0%} bootstrap interval")
        for key in ("nominal", "identified", "true"):
            v = summary[key]
            print(f"  {key:<11} {v['median'] * 1e3:.4g} [{v['low'] * 1e3:.4g}, {v['high'] * 1e3:.4g}]")
        for key in ("nominal", "identified"):
            v = summary[f"{key}_over_true"]
            print(f"  {key} / true (paired) {v['median']:.3g} [{v['low']:.3g}, {v['high']:.3g}]")
        if "warning" in summary:
            print(f"  warning: {summary['warning']}")
        print(f"trials.parquet, summary.json, errors.png and excitation.csv written to {out}/")
        return 0
    if args.study in ("report", "rerun"):
        return _study_again(args)
    if args.target is not None:
        raise InputError(f"projctl study {args.study}: unexpected argument {args.target!r} (only 'report DIR' and "
                         "'rerun DIR --trial K' take a folder)")
    spec = load(args.study)
    out = args.out or f"results/study-{spec.name}"
    run_study(spec, out, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet,
              retry_failed=args.retry_failed, fresh=args.fresh)
    return _print_study(spec, write_report(spec, out, csv=args.csv), out, args.csv)


def cmd_tune(args) -> int:
    from .studies.spec import BUILTIN, load
    from .studies.tuning import TuneSettings, mechanism_spec, tune

    source = args.name
    is_study = source in BUILTIN or (Path(source).suffix in (".yaml", ".yml") and Path(source).name != "robot.yaml")
    spec = load(source) if is_study else mechanism_spec(source, duration=args.duration, seed=args.seed)
    settings = TuneSettings(trials=args.trials, plants=args.plants, seed=args.seed)
    out = args.out or f"results/tune-{spec.name}"
    result = tune(spec, out, settings, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
    c, r = result.chosen, result.reference
    print(f"{spec.name}: {len(result.points)} points, {len(result.front)} on the Pareto front (robust error: the "
          f"median over {settings.plants} plants of the max tracking error)")
    print(f"  chosen     kp {c.kp:.4g}, kd {c.kd:.4g}, estimator rate {c.estimator_rate:.4g} [1/s]: "
          f"{c.error * 1e3:.4g} mm, peak {c.torque:.4g} N m")
    if r.state == "complete":
        print(f"  reference  kp {r.kp:.4g}, kd {r.kd:.4g}, estimator rate {r.estimator_rate:.4g} [1/s]: "
              f"{r.error * 1e3:.4g} mm, peak {r.torque:.4g} N m (the same plants)")
    print(f"gains.yaml, trials.csv, tune.json and pareto.png written to {out}/ (rerun to continue)")
    return 0


def _study_again(args) -> int:
    """``projctl study report DIR``: the summary and figures again from DIR's table;
    ``projctl study rerun DIR --trial K [--html]``: trial K again, with its log."""
    from .studies.report import write_report
    from .studies.spec import from_record

    if args.target is None:
        raise InputError(f"projctl study {args.study} needs the study's folder: projctl study {args.study} DIR"
                         + (" --trial K" if args.study == "rerun" else ""))
    spec = from_record(args.target)
    if args.study == "report":
        return _print_study(spec, write_report(spec, args.target, csv=args.csv), args.target, args.csv)
    from .studies.trial import rerun_trial

    if args.trial is None:
        raise InputError("projctl study rerun needs --trial K, the trial's number (the table's 'trial' column)")
    out = Path(args.out or Path(args.target) / f"rerun-{args.trial}")
    res, row = rerun_trial(spec, args.trial, out)
    print(f"trial {args.trial} of {spec.name} ({row['scenario']}, draw {row['draw']}, controller {row['controller']}):"
          f" {row['status']}, max tracking error {row.get('tracking_error_max_m', float('nan')) * 1e3:.4g} mm")
    if args.html:
        from .replay import view

        view(out)
    print(f"log, metrics.json{' and replay.html' if args.html else ''} written to {out}/")
    return 0


def _print_study(spec, summary: dict, out, csv: bool) -> int:
    """The study's summary in words: counts per status, medians with intervals, paired ratios."""
    width = max(len(c.name) for c in spec.controllers)
    counts: dict[str, int] = {}
    for entry in summary["scenarios"].values():
        for v in entry.values():
            for status, n in v["statuses"].items():
                counts[status] = counts.get(status, 0) + n
    print(f"{spec.name}: {summary['trials']} trials: " + ", ".join(f"{k} {n}" for k, n in sorted(counts.items())))
    if counts and set(counts) == {"failed"}:
        from .studies import read_table

        reasons = read_table(out).column("error").to_pylist()
        print(f"verdict: every trial failed; the first: {str(reasons[0])[:120]}")
        print(f"  the rows are in {out}/trials/ (column 'error'); fix the spec, then rerun with --retry-failed")
        return 1
    print(f"median max tracking error [mm] with its {summary['level']:.0%} bootstrap interval (diverged and failed "
          "trials left out)")
    for scenario, entry in summary["scenarios"].items():
        cells = []
        for name, v in entry.items():
            iv = v["error_interval_m"]
            cells.append(f"{name:>{width}} " + (f"{iv['median'] * 1e3:.4g} [{iv['low'] * 1e3:.4g}, {iv['high'] * 1e3:.4g}]"
                                                 if iv else "-"))
        print(f"  {scenario:<16} " + "   ".join(cells))
        for name, r in summary["ratios"].get(scenario, {}).items():
            if r["n"]:
                q = r["ratio"]
                print(f"  {'':<16} {name} / {r['reference']}, paired: {q['median']:.3g}x [{q['low']:.3g}, "
                      f"{q['high']:.3g}], smaller error in {r['wins']} of {r['n']} draws")
    for scenario, points in summary.get("grid", {}).items():
        for ctrl in spec.controllers:
            ranked = sorted((p for p in points if p[ctrl.name]["error_interval_m"]),
                            key=lambda p: p[ctrl.name]["error_interval_m"]["median"])
            cells = [", ".join(f"{k} {v:g}" for k, v in p["point"].items()) + ": "
                     + "{median:.4g} [{low:.4g}, {high:.4g}]".format(
                         **{k: v * 1e3 for k, v in p[ctrl.name]["error_interval_m"].items() if k in ("median", "low",
                                                                                                    "high")})
                     for p in ranked[:3]]
            print(f"  {scenario}, {ctrl.name}: the best grid points [mm]: " + "; ".join(cells)
                  + f" ({len(points)} points in summary.json)")
    for warning in summary["warnings"]:
        print(f"  warning: {warning}")
    print(f"table (trials/*.parquet{', trials.csv' if csv else ''}), summary.json and figures written to {out}/")
    return 0


def _weights(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    return values


def cmd_export(args) -> int:
    from ..control import TrackingController
    from ..control.description import description_text
    from ..simulation.storage import write_text_atomic
    from .motions import default_motion

    mech = _load(args.name, args.floating, args.contacts)
    if args.urdf:
        from ..identification.robotfile import write_robot

        folder = write_robot(mech, args.out, header=f"{mech.name}, written by projctl export --urdf")
        print(f"{mech.name}: robot files written to {folder / 'robot.urdf'} and {folder / 'robot.yaml'} "
              f"(load them with projctl.load_robot or `projctl simulate {folder}`)")
        return 0
    traj = default_motion(mech)[0]
    if args.trajectory:
        traj = _read_trajectory(args.trajectory)
    own = mech.controller_gains

    def make() -> TrackingController:
        return _tracking_controller(mech, traj, args, own)

    path = write_text_atomic(args.out, description_text(make(), duration=args.duration))
    print(f"{mech.name}: controller description written to {path} (run it with the C++ example: "
          f"`projctl cmake-dir` gives the CMake config)")
    if args.readings:
        from ..simulation import simulate

        q0, qd0 = mech.initial_state()
        run = simulate(mech, make(), args.readings_duration, args.rate, q0, qd0)
        qa, va = run.q[:, mech.active], run.qdot[:, mech.active]
        if mech.encoder_offset is not None:
            qa = qa + mech.encoder_offset  # what the encoders read
        names = mech.active_names
        header = ("# the encoders along the exported motion on the internal plant, one control step a line: "
                  "t [s], " + ", ".join(f"q_a {n} [rad or m]" for n in names) + ", "
                  + ", ".join(f"qdot_a {n} [rad/s or m/s]" for n in names) + "\n")
        lines = [",".join(f"{v:.17g}" for v in row) for row in np.column_stack([run.t, qa, va])]
        readings = write_text_atomic(args.readings, header + "\n".join(lines) + "\n")
        print(f"{mech.name}: {len(lines)} encoder readings ({args.readings_duration:g} s) written to {readings}, "
              "the C++ example's input (track DESCRIPTION READINGS)")
    return 0


def cmd_cmake_dir(args) -> int:
    from .._kernels.install import cmake_dir

    print(cmake_dir())
    return 0


def cmd_reproduce(args) -> int:
    from .experiments import reproduce, summary_table

    metrics = reproduce(args.out, duration=args.duration, progress=not args.quiet,
                        animation=not args.no_animation, plant=args.plant)
    print(summary_table(metrics))
    if args.html:
        from .replay import view

        view(args.out)
    print(f"figures, logs and metrics.json{', a replay page per run and index.html' if args.html else ''} "
          f"written to {args.out}/")
    return 0


def cmd_view(args) -> int:
    from .replay import view

    pages = view(args.run_dir, progress=not args.quiet)
    print(f"{len(pages)} page(s) written: {', '.join(str(p) for p in pages)}")
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench_main

    return bench_main(json_path=args.json, quick=args.quick, progress=not args.quiet)


def _count(text: str) -> int:
    """An integer >= 1 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def _positive(text: str) -> float:
    """A finite number > 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {text}")
    return value


NAME_HELP = "a built-in mechanism (projctl mechanisms) or a robot folder (robot.urdf + robot.yaml)"


def _plant_option(s: argparse.ArgumentParser) -> None:
    s.add_argument("--plant", choices=["internal", "mujoco"], default="internal",
                   help="the plant: projctl's constrained dynamics (RK4), or MuJoCo with the loops as equality "
                        "constraints (default %(default)s)")


def _cluster_options(s: argparse.ArgumentParser) -> None:
    """--scheduler and --workers, of the commands that run on Dask."""
    s.add_argument("--scheduler", default=None,
                   help="address of an existing Dask scheduler (default $PROJCTL_SCHEDULER, else a local cluster)")
    s.add_argument("--workers", type=_count, default=None, help="local cluster: worker processes (default: cores)")


def build_parser() -> argparse.ArgumentParser:
    from importlib.metadata import version

    p = argparse.ArgumentParser(prog="projctl", description="Projection-based control of parallel manipulators.")
    p.add_argument("--version", action="version", version=f"projctl {version('projctl')}")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error")
    # --debug after the command too (SUPPRESS: the subcommand does not reset it to False)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    common.add_argument("--quiet", action="store_true", help="no progress bar")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("mechanisms", parents=[common], help="list the built-in mechanisms")
    s.set_defaults(func=cmd_mechanisms)

    s = sub.add_parser("check", parents=[common], help="diagnostics over the workspace or along a log; exit 1 where Assumption 1 fails")
    s.add_argument("name", help="built-in name, or a folder with robot.urdf and robot.yaml")
    s.add_argument("--samples", type=_count, default=200,
                   help="motor positions drawn over the reachable workspace (within the joint limits) (default %(default)s)")
    s.add_argument("--walk", action="store_true", help="sample by a random walk from home instead")
    s.add_argument("--step", type=_positive, default=0.15, help="--walk: the step on the manifold [rad] (default %(default)s)")
    s.add_argument("--plot", default=None, help="draw the margins over the sampled workspace into this PNG")
    s.add_argument("--seed", type=int, default=0, help="the seed of the sampled motor positions (default %(default)s)")
    s.add_argument("--log", default=None, help="diagnose along a simulation log (log.npz) instead of the workspace")
    s.add_argument("--every", type=_count, default=100, help="with --log: every N-th sample (default %(default)s)")
    _legged_options(s)
    s.set_defaults(func=cmd_check)

    s = sub.add_parser("simulate", parents=[common], help="run one closed-loop simulation")
    s.add_argument("name", help=NAME_HELP)
    s.add_argument("--law", choices=["paper", "consistent", "setpoint"], default="consistent",
                   help="the control law: eq. (18) as printed, its constraint-consistent form, or the set-point regulator (23) (default %(default)s)")
    _allocation_options(s, preload=True)
    s.add_argument("--preload-floor", type=float, default=None,
                   help="--allocation preload: the least torque each motor keeps on its side [N m] (required there)")
    s.add_argument("--preload-signs", default="auto",
                   help="--allocation preload: one sign per motor, comma-separated (+1,-1,...), or 'auto': the "
                        "patterns planned on a minimum-norm pass of the same motion, changed as rarely as possible "
                        "(default %(default)s)")
    s.add_argument("--duration", type=float, default=3.0, help="[s] (default %(default)s)")
    s.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz] (default %(default)s)")
    s.add_argument("--kp", type=float, default=None, help="the proportional gain, K_P = kp 1 [1/s^2] (default: a tracking law takes the robot file's "
                        "controller: kp, "
                        "else 480; 150 for setpoint)")
    s.add_argument("--kd", type=float, default=None, help="the derivative gain, K_D = kd 1 [1/s] (default: a tracking law takes the robot file's "
                        "controller: kd, "
                        "else 45; 60 for setpoint)")
    _plant_option(s)
    s.add_argument("--trajectory", default=None,
                   help="the desired motion of the task: a CSV of samples (a 't' column, then the components) or a "
                        "YAML file with waypoints: and durations:")
    _legged_options(s)
    _singular_margin_option(s)
    s.add_argument("--motion", choices=["default", "sway", "weight-shift"], default="default",
                   help="a legged motion: the pelvis swaying 2 cm sideways and up and down, or the weight shifted onto "
                        "one foot, the other lifted 3 cm and set down, and back, each a third of --duration (default "
                        "%(default)s: the mechanism's own motion, the sway for a legged one)")
    s.add_argument("--out", default=None, help="output folder (default results/simulate-NAME)")
    s.add_argument("--html", action="store_true", help="also write replay.html, the run's 3-D replay (projctl view)")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("reproduce", parents=[common], help="reproduce the paper's experiment: figures and metrics")
    s.add_argument("--out", default="results/aghili-slider", help="output folder (default %(default)s)")
    s.add_argument("--duration", type=float, default=3.0, help="[s] (default %(default)s)")
    _plant_option(s)
    s.add_argument("--no-animation", action="store_true", help="skip the animated GIF of the mechanism")
    s.add_argument("--html", action="store_true", help="also write a 3-D replay page per run and index.html")
    s.set_defaults(func=cmd_reproduce)

    s = sub.add_parser("backlash", parents=[common],
                       help="backlash study of a redundant mechanism: minimum norm against preload on its default path")
    s.add_argument("name", help=NAME_HELP)
    s.add_argument("--band", type=_positive, default=0.1, help="backlash band half-width = preload floor [N m] (default %(default)s)")
    s.add_argument("--duration", type=_positive, default=None, help="[s] (default: the path's length)")
    s.add_argument("--torque-limit", type=_positive, default=None,
                   help="[N m], all motors (default: the mechanism's, else twice the minimum-norm peak)")
    s.add_argument("--trajectory", default=None,
                   help="the path: a CSV of samples or a YAML file with waypoints and durations (default: the "
                        "mechanism's default motion)")
    _plant_option(s)
    s.add_argument("--out", default=None, help="output folder (default results/backlash-NAME)")
    s.set_defaults(func=cmd_backlash)

    s = sub.add_parser("study", parents=[common],
                       help="run a study (many closed-loop runs under drawn conditions) on Dask")
    s.add_argument("study", help="a study YAML file, or a built-in: aghili-robustness, aghili-robustness-mujoco, "
                                 "aghili-gains, aghili-identification; or 'report' (the summary and figures again "
                                 "from a study folder's table) or 'rerun' (one trial again, with --trial K)")
    s.add_argument("target", nargs="?", default=None, help="with report or rerun: the study's folder")
    s.add_argument("--trial", type=int, default=None, help="rerun: the trial's number (the table's 'trial' column)")
    s.add_argument("--html", action="store_true", help="rerun: also write the trial's replay.html")
    s.add_argument("--draws", type=_count, default=None,
                   help="aghili-identification: the plants drawn (default 30)")
    s.add_argument("--out", default=None, help="output folder (default results/study-NAME); rerun to resume")
    s.add_argument("--retry-failed", action="store_true", help="run the trials that failed in an earlier run again")
    s.add_argument("--fresh", action="store_true",
                   help="start the table anew (needed when the spec changed since the folder's trials were run)")
    _cluster_options(s)
    s.add_argument("--csv", action="store_true", help="also write trials.csv")
    s.set_defaults(func=cmd_study)

    s = sub.add_parser("tune", parents=[common],
                       help="tune Kp, Kd and the estimator's rate: a multi-objective search (Optuna) on Dask")
    s.add_argument("name", help="a mechanism (built-in or robot folder), tuned under default conditions, or a study "
                                "(a built-in name or a YAML file): its first controller under its first scenario")
    s.add_argument("--trials", type=_count, default=24, help="points to evaluate in all (default %(default)s)")
    s.add_argument("--plants", type=_count, default=4, help="plants drawn for each point (default %(default)s)")
    s.add_argument("--duration", type=_positive, default=3.0,
                   help="a mechanism's run [s] (a study has its own) (default %(default)s)")
    s.add_argument("--seed", type=int, default=0, help="the sampler's and the plants' seed (default %(default)s)")
    s.add_argument("--out", default=None, help="output folder (default results/tune-NAME); rerun to continue")
    _cluster_options(s)
    s.set_defaults(func=cmd_tune)

    s = sub.add_parser("excite", parents=[common],
                       help="design an exciting trajectory of the motors for identification (a CSV trajectory)")
    s.add_argument("name", help="a built-in mechanism or a robot folder")
    s.add_argument("--duration", type=_positive, default=10.0, help="[s] (default 10)")
    s.add_argument("--harmonics", type=_count, default=5, help="Fourier harmonics (default 5)")
    s.add_argument("--base-frequency", type=_positive, default=0.2, help="[Hz] (default 0.2)")
    s.add_argument("--amplitude", type=_positive, default=0.5,
                   help="largest motor excursion from home tried [rad] (default 0.5)")
    s.add_argument("--seed", type=int, default=0, help="the search's seed (default 0)")
    s.add_argument("--out", default=None, help="the CSV to write (default results/excite-NAME.csv)")
    s.set_defaults(func=cmd_excite)

    s = sub.add_parser("identify", parents=[common],
                       help="calibrate and identify a robot from an experiment log (and pose measurements)")
    s.add_argument("name", help="the nominal model: a built-in mechanism or a robot folder")
    s.add_argument("--data", required=True, help="the experiment log: npz or CSV (t, q_<motor>, tau_<motor> or currents i_<motor>); a projctl simulate log.npz too")
    s.add_argument("--poses", default=None, help="pose measurements: npz or CSV (q_<motor>, x, y, z[, rx, ry, rz])")
    s.add_argument("--frame", default=None, help="the measured frame (default: the file's, else the first task's)")
    s.add_argument("--pose-noise", type=_positive, default=None, help="[m] the tracker's noise (default 5e-5)")
    s.add_argument("--encoder-noise", type=_positive, default=None, help="[rad] (default 1e-4)")
    s.add_argument("--validate", default=None, help="a second log, to validate the torque prediction on")
    s.add_argument("--cutoff", type=_positive, default=None,
                   help="[Hz] the zero-phase filter's cutoff (default: 8 x the motion's bandwidth)")
    s.add_argument("--out", default=None, help="output folder (default results/identify-NAME)")
    s.set_defaults(func=cmd_identify)

    s = sub.add_parser("view", parents=[common],
                       help="write a run folder's 3-D replay as one self-contained HTML page (opens offline)")
    s.add_argument("run_dir", help="a folder written by projctl simulate or reproduce")
    s.set_defaults(func=cmd_view)

    s = sub.add_parser("export", parents=[common],
                       help="write a tracking controller's description for a C++ control loop, or (--urdf) the "
                            "mechanism's robot files")
    s.add_argument("name", help=NAME_HELP)
    s.add_argument("out", help="the description file to write (with --urdf: the folder of robot.urdf and robot.yaml)")
    s.add_argument("--urdf", action="store_true",
                   help="write the mechanism as URDF + YAML robot files (for other tools, or to edit) instead")
    s.add_argument("--law", choices=["paper", "consistent"], default="consistent",
                   help="the control law: eq. (18) as printed, or its constraint-consistent form (default %(default)s)")
    s.add_argument("--rate", type=_positive, default=1000.0, help="control rate [Hz] (default %(default)s)")
    s.add_argument("--kp", type=_positive, default=None,
                   help="the proportional gain, K_P = kp 1 [1/s^2] (default: the robot file's controller: kp, else 480)")
    s.add_argument("--kd", type=_positive, default=None,
                   help="the derivative gain, K_D = kd 1 [1/s] (default: the robot file's controller: kd, else 45)")
    _allocation_options(s, preload=False)
    _singular_margin_option(s)
    s.add_argument("--trajectory", default=None, help="as for simulate (default: the mechanism's default motion)")
    s.add_argument("--duration", type=_positive, default=10.0,
                   help="[s] of samples for a trajectory without a compiled form (default %(default)s)")
    s.add_argument("--readings", default=None,
                   help="also write a CSV of the encoders along the motion (the internal plant under the exported "
                        "controller): the C++ example's input, 't, q_a..., qdot_a...' one line a step")
    s.add_argument("--readings-duration", type=_positive, default=1.0,
                   help="[s] of readings (default %(default)s)")
    _legged_options(s)
    s.set_defaults(func=cmd_export)

    s = sub.add_parser("cmake-dir", parents=[common],
                       help="print the folder of projctl's CMake config (for find_package(projctl) in C++)")
    s.set_defaults(func=cmd_cmake_dir)

    s = sub.add_parser("bench", parents=[common], help="benchmarks of the control step and the simulation")
    s.add_argument("--json", default=None, help="also write the results to this file")
    s.add_argument("--quick", action="store_true", help="fewer repetitions")
    s.set_defaults(func=cmd_bench)
    return p


# Exit codes: 0 success, 1 a run that failed (or a check that found Assumption 1 failing),
# 2 bad usage (an argument, a robot file or a log that cannot be used).
EXIT_FAILED, EXIT_USAGE = 1, 2


def main(argv: list[str] | None = None) -> int:
    """The command line; returns the exit code. Errors are one line on stderr (``--debug``
    adds the traceback)."""
    from ..errors import InputError, ModelError

    args = build_parser().parse_args(argv)
    # A warning is one line too (a robot file's unread key, a home pose that moved far).
    warnings.showwarning = lambda message, category, filename, lineno, file=None, line=None: print(
        f"projctl: warning: {' '.join(str(message).split())}", file=sys.stderr)
    error: BaseException
    try:
        return int(args.func(args) or 0)
    except (InputError, ModelError) as exc:
        error, code, text = exc, EXIT_USAGE, str(exc)
    except ProjctlError as exc:
        error, code, text = exc, EXIT_FAILED, str(exc)
    except OSError as exc:  # a full disk, a permission denied while writing the results
        error, code, text = exc, EXIT_FAILED, f"{exc.strerror or exc}{f': {exc.filename}' if exc.filename else ''}"
    except KeyboardInterrupt as exc:
        error, code, text = exc, EXIT_FAILED, "interrupted"
    except Exception as exc:  # a bug: say so in one line, the traceback with --debug
        error, code = exc, EXIT_FAILED
        text = f"internal error {type(exc).__name__}: {exc} (rerun with --debug for the traceback)"
    if getattr(args, "debug", False):
        import traceback

        traceback.print_exception(error)
    print(f"projctl: error: {' '.join(text.split())}", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
