"""Tuning against the grid, on the same robust objective.

The grid is `projctl study aghili-gains`' (6 Kp x 4 Kd = 24 points, 96 runs at 4 plants a
point). Here every grid point is scored as `projctl tune` scores its points: the median over
the same 4 drawn plants of the max tracking error, and the peak torque. The tuner then gets a
third of the grid's runs (8 points x 4 plants). Its best robust error is compared with the
grid's best.

Run: python benchmarks/tune_vs_grid.py [--out DIR]   (needs the studies extra)
Writes DIR/tune_vs_grid.json (default benchmarks/).
"""

from __future__ import annotations

import argparse
import itertools
import json
import tempfile
import time
from pathlib import Path


def main() -> None:
    from distributed import Client, LocalCluster

    from projctl.apps.studies import load
    from projctl.apps.studies.trial import run_batch
    from projctl.apps.studies.tuning import TuneSettings, objectives, point_spec, tune

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).parent))
    args = parser.parse_args()
    spec = load("aghili-gains")
    settings = TuneSettings(trials=8, plants=4, seed=0)
    grid = [{"kp": float(kp), "kd": float(kd), "estimator_rate": 200.0}
            for kp, kd in itertools.product(spec.sweep["kp"], spec.sweep["kd"])]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        start = time.perf_counter()
        specs = [point_spec(spec, settings, g) for g in grid]
        futures = client.map(run_batch, specs, [s.trials() for s in specs], pure=False)
        scored = [(g, *objectives(f.result())) for g, f in zip(grid, futures)]
        grid_s = time.perf_counter() - start
        start = time.perf_counter()
        with tempfile.TemporaryDirectory() as folder:
            result = tune(spec, folder, settings, client=client, progress=False)
        tune_s = time.perf_counter() - start
    complete = [s for s in scored if s[3] == "complete"]
    best_grid = min(complete, key=lambda s: s[1])
    best_tune = min((p for p in result.points if p.state == "complete"), key=lambda p: p.error)
    record = {
        "objective": "median over 4 plants of the max tracking error [m] (aghili-gains conditions)",
        "grid": {"points": len(grid), "runs": len(grid) * settings.plants, "wall_s": grid_s,
                 "best": {**best_grid[0], "error_m": best_grid[1], "torque_Nm": best_grid[2]}},
        "tune": {"points": len(result.points), "runs": len(result.points) * settings.plants, "wall_s": tune_s,
                 "best": {"kp": best_tune.kp, "kd": best_tune.kd, "estimator_rate": best_tune.estimator_rate,
                          "error_m": best_tune.error, "torque_Nm": best_tune.torque},
                 "chosen": {"kp": result.chosen.kp, "kd": result.chosen.kd, "error_m": result.chosen.error,
                            "torque_Nm": result.chosen.torque}},
    }
    record["tune_best_over_grid_best"] = best_tune.error / best_grid[1]
    path = Path(args.out) / "tune_vs_grid.json"
    path.write_text(json.dumps(record, indent=2))
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
