"""Identification on a simulated robot: what `projctl excite` and `projctl identify` do.

A five-bar is drawn as a real robot built from its CAD model would be (masses +-20 %, link
lengths +-0.5 %, encoder offsets +-0.5 deg, motor friction); the excitation designed on the
nominal model is run on it through 12-bit encoders; a tracker measures the task point at 60
poses. The log and the poses are written in the documented file formats
(docs/identification.md), then identified, and the three models track the same path.

    python examples/identification.py [OUT]     # default results/example-identification
"""

import sys
from pathlib import Path

import projctl
from projctl.apps.experiments.identification import (PlantErrors, draw_plant, excitation_log, pose_measurements,
                                                     tracking_error)
from projctl.apps.identify import run_identify
from projctl.identification.data import write_log, write_poses
from projctl.identification.excitation import design_excitation

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/example-identification")
out.mkdir(parents=True, exist_ok=True)
nominal = projctl.mechanisms.load("five-bar")
errors = PlantErrors()
excitation = design_excitation(nominal, candidates=6, refine=60)
excitation.write(out / "excitation.csv")
plant = draw_plant(nominal, errors, seed=1)
write_log(out / "log.csv", excitation_log(plant, nominal, excitation, errors), nominal)
write_poses(out / "poses.npz", pose_measurements(plant, errors), nominal)
ident, report = run_identify(nominal, str(out / "log.csv"), str(out / "poses.npz"), out)
errors_mm = {name: tracking_error(model, plant, errors) * 1e3
             for name, model in (("nominal", nominal), ("identified", ident.mechanism), ("true", plant.mechanism))}
for name, value in errors_mm.items():
    print(f"{name:>10}: max tracking error {value:.3f} mm")
print(f"files in {out}/: log.csv, poses.npz, excitation.csv, robot/, report.md, report.json, torques.png")
