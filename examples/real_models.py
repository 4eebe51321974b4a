"""Load the closed-chain robots of the example-parallel-robots collection (URDF + YAML) and say
what each one is, as `projctl check` would: its size before and after the conversions and the
locking of idle spins, its loops and motors, the verdict over its sampled workspace, the
Assumption 1 margin at home and over the samples, and the time of one control step
(`update`, the tracking law on the default task x = q_a). A robot that cannot be loaded is
reported with the reason, and the walk goes on. The table is docs/real-models.md's.

Run: python examples/real_models.py [FOLDER] [SAMPLES]   (default: ../shared/models, 200)
"""

import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

import projctl
from projctl import ProjctlError
from projctl.model.diagnostics import diagnose, sample_reachable, verdict
from projctl.model.files import load_robot

root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[2] / "shared" / "models"
samples = int(sys.argv[2]) if len(sys.argv) > 2 else 200
if not root.is_dir():
    sys.exit(f"no models folder at {root}; pass one as the first argument")
loaded, refused = {}, {}
print("| robot | nq/nv (file → projctl) | loops | motors | verdict | margin at home / smallest sampled | "
      "`update` [µs] |")
print("|---|---|---|---|---|---|---|")
for folder in sorted(p for p in root.iterdir() if (p / "robot.yaml").exists()):
    text = yaml.safe_load((folder / "robot.yaml").read_text()) or {}
    kinds = [str(t).lower() for t in text.get("type") or []] if isinstance(text, dict) else []
    loops = f"{len(kinds)} ({', '.join(f'{kinds.count(k)} {k}' for k in ('3d', '6d') if k in kinds)})"
    try:
        raw = pin.buildModelFromUrdf(str(folder / "robot.urdf"))
        size = f"{raw.nq}/{raw.nv}"
    except Exception:  # the loader below names the problem
        size = "?"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mech = load_robot(folder)
    except ProjctlError as exc:  # a robot projctl cannot take: say why, go on with the others
        refused[folder.name] = str(exc)
        kind = "cannot be assembled" if isinstance(exc, projctl.AssemblyError) else "not loaded"
        print(f"| {folder.name} | {size} | {loops} | {len(text.get('name_mot') or [])} | {kind} | — | — |")
        continue
    qs, _ = sample_reachable(mech, samples)
    rows = [diagnose(mech, q) for q in qs]
    kind, _ = verdict(mech, rows)
    loaded[folder.name] = kind
    home_margin = mech.projection(mech.home).assumption1_margin
    low = min(r.assumption1_margin for r in rows)
    ctrl = projctl.TrackingController(mech, projctl.Constant(mech.task_value(mech.home)))
    q_a, qdot_a = mech.home[mech.active].copy(), np.zeros(mech.n)
    times = []
    for k in range(300):
        start = time.perf_counter()
        ctrl.update(k * 1e-3, q_a, qdot_a)
        times.append(time.perf_counter() - start)
    step = 1e6 * float(np.median(times[50:]))
    after = f"{mech.N}" + (f", {len(mech.locked_idle)} idle locked" if mech.locked_idle else "")
    print(f"| {folder.name} | {size} → {after} | {loops} | {mech.n} | {kind} | {home_margin:.2g} / {low:.2g} | "
          f"{step:.0f} |")
print(f"\n{len(loaded)} loaded, {len(refused)} not loaded")
