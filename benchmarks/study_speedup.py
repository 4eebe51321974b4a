"""The studies' scaling: a 200-trial study on a local cluster of 1 worker, then of 2.

The paper's experiment (3 s at 1 kHz, two controllers, 100 draws of the ideal scenario: the
compiled loop, the shortest trial, the hardest case for the machinery's overhead), run by
`run_study` on a cluster started beforehand (its start is not timed), in alternating rounds.

Run: python benchmarks/study_speedup.py [--rounds 3]   (needs the studies extra; an idle machine)
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time


def main() -> None:
    from distributed import Client, LocalCluster

    from projctl.apps.studies import parse, run_study

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    spec = parse({"name": "speed", "mechanism": "aghili-slider", "motion": "paper", "duration": 3.0, "seed": 5,
                  "draws": 100, "controllers": [{"name": "printed", "law": "paper"}, {"name": "consistent"}],
                  "scenarios": [{"name": "ideal", "velocity": "measured"}]})
    times: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(args.rounds):
        for workers in (1, 2):
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
                    Client(cl) as client:
                client.submit(sum, [1]).result()  # the workers are up
                with tempfile.TemporaryDirectory() as folder:
                    start = time.perf_counter()
                    run_study(spec, folder, client=client, progress=False, report=False)
                    times[workers].append(time.perf_counter() - start)
    ratios = [a / b for a, b in zip(times[1], times[2])]
    print(json.dumps({"trials": len(spec.trials()), "wall_s": times, "speed_ups": ratios}, indent=2))


if __name__ == "__main__":
    main()
