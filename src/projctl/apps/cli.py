"""The ``projctl`` command line: mechanisms, check, simulate, reproduce, bench."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import ProjctlError


def _load(name: str):
    from .. import mechanisms
    from ..model.files import load_robot

    if name in mechanisms.names():
        return mechanisms.load(name)
    path = Path(name)
    if path.exists():
        return load_robot(path)
    raise ProjctlError(f"unknown mechanism {name!r}: use one of {mechanisms.names()} or a folder with robot.urdf "
                       "and robot.yaml")


def cmd_mechanisms(args) -> int:
    from .. import mechanisms

    print(f"{'name':<15} {'N':>3} {'n':>3} {'r':>3} {'d':>3} {'n-d':>4}  description")
    for name in mechanisms.names():
        mech = mechanisms.load(name)
        p = mech.projection(mech.home)
        print(f"{name:<15} {mech.N:>3} {mech.n:>3} {mech.r:>3} {p.d:>3} {p.redundancy:>4}  {mech.description}")
    return 0


def cmd_check(args) -> int:
    from ..model.diagnostics import diagnose_path, diagnose_workspace, format_table, undetermined_passive

    mech = _load(args.name)
    if args.log:
        with np.load(args.log) as log:
            rows = diagnose_path(mech, log["q"], every=args.every)
    else:
        rows = diagnose_workspace(mech, samples=args.samples, step=args.step, seed=args.seed)
    print(f"{mech.name}: N = {mech.N}, n = {mech.n} motors {mech.active_names}, m = {mech.m}, r = {mech.r}")
    note = getattr(mech, "assembly_note", "")
    if note:
        print(f"note: {note}")
    print(format_table(rows))
    failed = [i for i, r in enumerate(rows) if not r.assumption1]
    if failed:
        d = rows[failed[0]]
        why = "underactuated (d > n)" if d.d > mech.n else "A_p loses column rank"
        print(f"Assumption 1 FAILS at {len(failed)} of {len(rows)} configurations: {why}; "
              f"undetermined passive joints: {undetermined_passive(mech, mech.projection(rows[failed[0]].q))}")
        return 1
    print(f"Assumption 1 holds at all {len(rows)} configurations "
          f"(smallest margin {min(r.assumption1_margin for r in rows):.4g})")
    return 0


def cmd_simulate(args) -> int:
    from ..control import SetpointController, TrackingController
    from ..simulation import simulate
    from .motions import default_motion

    mech = _load(args.name)
    traj, setpoint, q0, qd0 = default_motion(mech)
    ctrl: SetpointController | TrackingController
    if args.law == "setpoint":
        ctrl = SetpointController(mech, setpoint, Kp=args.kp or 150.0, Kd=args.kd or 60.0,
                                  allocation=args.allocation, torque_limit=args.torque_limit, rate=args.rate)
        qd0 = np.zeros(mech.N)
    else:
        ctrl = TrackingController(mech, traj, args.kp or 480.0, args.kd or 45.0, law=args.law,
                                  allocation=args.allocation, torque_limit=args.torque_limit, rate=args.rate)
    res = simulate(mech, ctrl, args.duration, args.rate, q0, qd0, plant=args.plant, progress=not args.quiet)
    out = Path(args.out or f"results/simulate-{mech.name}")
    res.save_npz(out / "log.npz")
    res.save_csv(out / "log.csv")
    metrics = {**res.metrics(), "mechanism": mech.name, "law": args.law, "allocation": args.allocation,
               "torque_limit_Nm": args.torque_limit, "rate_Hz": args.rate, "plant": args.plant}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    error = (f"final error {metrics['tracking_error_final_m'] * 1e3:.4f} mm" if args.law == "setpoint" else
             f"rms error {metrics['tracking_error_rms_m'] * 1e3:.4f} mm, max {metrics['tracking_error_max_m'] * 1e3:.4f} mm")
    print(f"{mech.name}, law {args.law}, allocation {args.allocation}, plant {args.plant}: {error}, "
          f"|phi| max {metrics['constraint_violation_max']:.1e}, peak motor torque (force) "
          f"{np.round(metrics['torque_peak_Nm'], 3).tolist()} N m (N), {metrics['wall_time_s']:.2f} s wall")
    print(f"log and metrics.json written to {out}/")
    return 0


def cmd_reproduce(args) -> int:
    from .experiments import reproduce, summary_table

    metrics = reproduce(args.out, duration=args.duration, progress=not args.quiet,
                        animation=not args.no_animation, plant=args.plant)
    print(summary_table(metrics))
    print(f"figures, logs and metrics.json written to {args.out}/")
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench_main

    return bench_main(json_path=args.json, quick=args.quick)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="projctl", description="Projection-based control of parallel manipulators.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("mechanisms", help="list the built-in mechanisms")
    s.set_defaults(func=cmd_mechanisms)

    s = sub.add_parser("check", help="diagnostics over the workspace or along a log; exit 1 where Assumption 1 fails")
    s.add_argument("name", help="built-in name, or a folder with robot.urdf and robot.yaml")
    s.add_argument("--samples", type=int, default=12)
    s.add_argument("--step", type=float, default=0.15, help="random-walk step on the manifold [rad]")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--log", default=None, help="diagnose along a simulation log (log.npz) instead of the workspace")
    s.add_argument("--every", type=int, default=100, help="with --log: every N-th sample")
    s.set_defaults(func=cmd_check)

    s = sub.add_parser("simulate", help="run one closed-loop simulation")
    s.add_argument("name")
    s.add_argument("--law", choices=["paper", "consistent", "setpoint"], default="consistent")
    s.add_argument("--allocation", choices=["min-norm", "bounded", "min-max"], default="min-norm")
    s.add_argument("--torque-limit", type=float, default=None, help="[N m], all motors")
    s.add_argument("--duration", type=float, default=3.0, help="[s]")
    s.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    s.add_argument("--kp", type=float, default=None)
    s.add_argument("--kd", type=float, default=None)
    s.add_argument("--plant", choices=["internal", "mujoco"], default="internal")
    s.add_argument("--out", default=None, help="output folder (default results/simulate-NAME)")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("reproduce", help="reproduce the paper's experiment: figures and metrics")
    s.add_argument("--out", default="results/aghili-slider")
    s.add_argument("--duration", type=float, default=3.0, help="[s]")
    s.add_argument("--plant", choices=["internal", "mujoco"], default="internal")
    s.add_argument("--no-animation", action="store_true")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_reproduce)

    s = sub.add_parser("bench", help="benchmarks of the control step and the simulation")
    s.add_argument("--json", default=None, help="also write the results to this file")
    s.add_argument("--quick", action="store_true", help="fewer repetitions")
    s.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ProjctlError as exc:
        print(f"projctl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
