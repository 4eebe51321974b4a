"""Drive MuJoCo (an independent physics engine) with the projected controller; compare with the
internal constrained plant.

Run: python examples/mujoco_plant.py      (needs: pip install 'projctl[mujoco]')
"""

import numpy as np

import projctl
from projctl.mechanisms import aghili_slider

mech = projctl.mechanisms.load("aghili-slider")
q0, qdot0 = mech.project(mech.home, np.array(aghili_slider.QDOT0))
path = projctl.Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
runs = {}
for plant in ("internal", "mujoco"):
    ctrl = projctl.TrackingController(mech, path, 480, 45)
    runs[plant] = projctl.simulate(mech, ctrl, 1.0, q0=q0, qdot0=qdot0, plant=plant)
    print(f"{plant:>8}: max tracking error {runs[plant].tracking_error.max() * 1e3:.4f} mm")
print(f"largest difference in x_A between the plants: {np.abs(runs['mujoco'].x - runs['internal'].x).max():.2e} m")
