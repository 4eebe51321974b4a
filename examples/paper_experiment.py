"""Track the paper's path with both laws and compare (a small version of `projctl reproduce`).

Run: python examples/paper_experiment.py
"""

import numpy as np

import projctl

mech = projctl.mechanisms.load("aghili-slider")
q0, qdot0 = mech.initial_state()  # the paper's initial state
path = projctl.Sinusoid(center=[-0.075, 0.12], amplitude=[0.225, 0.0], omega=np.pi, phase=np.pi / 9)

results = {}
for law in ("paper", "consistent"):
    ctrl = projctl.TrackingController(mech, path, Kp=480, Kd=45, law=law, allocation="bounded", torque_limit=3.2)
    res = projctl.simulate(mech, ctrl, duration=1.0, q0=q0, qdot0=qdot0)
    m = results[law] = res.metrics()
    print(f"law {law:>10}: max tracking error {m['tracking_error_max_m'] * 1e3:.3f} mm, "
          f"peak torques {np.round(m['effort_peak'], 2)} N m, |phi| max {m['constraint_violation_max']:.1e}")
