"""Load the closed-chain robots of the example-parallel-robots collection (URDF + YAML) and say
what each one is: degrees of freedom, dependent rows, actuation. A robot that cannot be
loaded is reported with the reason, and the walk goes on.

Run: python examples/real_models.py [FOLDER]   (default: ../shared/models)
"""

import sys
from pathlib import Path

from projctl import ProjctlError
from projctl.model.diagnostics import undetermined_passive
from projctl.model.files import load_robot

root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[2] / "shared" / "models"
if not root.is_dir():
    sys.exit(f"no models folder at {root}; pass one as the first argument")
loaded, refused = {}, {}
for folder in sorted(p for p in root.iterdir() if (p / "robot.yaml").exists()):
    try:
        mech = load_robot(folder)
        proj = mech.projection(mech.home)
    except ProjctlError as exc:  # a robot projctl cannot take yet: say why, go on with the others
        refused[folder.name] = str(exc)
        print(f"{folder.name:<20} not loaded: {exc}")
        continue
    loaded[folder.name] = proj
    kind = "underactuated" if proj.d > mech.n else ("redundant" if proj.d < mech.n else "fully actuated")
    print(f"{folder.name:<20} N={mech.N:>2} motors={mech.n} r={proj.r:>2} rank={proj.rank:>2} d={proj.d}: {kind}"
          + ("" if proj.assumption1 else f"; passive joints not determined: {undetermined_passive(mech, proj)[:3]}..."))
print(f"{len(loaded)} loaded, {len(refused)} not loaded")
