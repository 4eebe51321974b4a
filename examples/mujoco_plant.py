"""Drive MuJoCo (an independent physics engine) with the projected controller; compare with the
internal constrained plant.

Run: python examples/mujoco_plant.py      (MuJoCo comes with projctl's install)
"""

import numpy as np

import projctl

mech = projctl.mechanisms.load("aghili-slider")
q0, qdot0 = mech.initial_state()  # the paper's initial state
path = projctl.Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
runs = {}
for plant in ("internal", "mujoco"):
    ctrl = projctl.TrackingController(mech, path, 480, 45)
    runs[plant] = projctl.simulate(mech, ctrl, 1.0, q0=q0, qdot0=qdot0, plant=plant)
    print(f"{plant:>8}: max tracking error {runs[plant].tracking_error.max() * 1e3:.4f} mm")
print(f"largest difference in x_A between the plants: {np.abs(runs['mujoco'].x - runs['internal'].x).max():.2e} m")
