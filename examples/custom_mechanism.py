"""Describe your own mechanism in a few lines: a five-bar from the planar builder, controlled in
its motor coordinates (x = q_a, possible because n = d), then checked and simulated.

Run: python examples/custom_mechanism.py
"""

import numpy as np

import projctl
from projctl.model.diagnostics import diagnose_workspace, format_table
from projctl.mechanisms.planar import Link, PlanarBuilder, two_link_ik

b = PlanarBuilder(gravity=(0.0, -9.81, 0.0))
b.chain([Link(0.25, 0.4), Link(0.3, 0.3)], ["m1", "p1"], base=(-0.1, 0.0))
b.chain([Link(0.25, 0.4), Link(0.3, 0.3)], ["m2", "p2"], base=(0.1, 0.0))
guess = np.array([*two_link_ik((-0.1, 0.0), (0.0, 0.35), 0.25, 0.3, -1),
                  *two_link_ik((0.1, 0.0), (0.0, 0.35), 0.25, 0.3, 1)])
mech = b.build(
    active=["m1", "m2"],
    closures=[projctl.Closure("p1_tip", "p2_tip", translation=(0, 1))],
    tasks={"motors": projctl.JointTask((0, 2)), "tip": projctl.FrameTask("p1_tip", translation=(0, 1))},
    home=guess,
    name="my five-bar",
)
mech.home = mech.project(guess).q
diagnoses = diagnose_workspace(mech, samples=4)
print(format_table(diagnoses))

q_a0 = mech.home[mech.active]
move = projctl.MinimumJerk(q_a0, q_a0 + [0.2, -0.2], duration=0.5)
ctrl = projctl.TrackingController(mech, move, Kp=400, Kd=40, task="motors")
res = projctl.simulate(mech, ctrl, duration=0.8)
print(f"final motor error {res.tracking_error[-1]:.2e} rad; tip at {mech.task_value(res.q[-1], 'tip').round(4)} m")
