# A brisk side-to-side swing of the three-leg mechanism's end effector (task: the joined
# tips, x and y [m]), for `projctl backlash three-leg --trajectory examples/three_leg_swing.yaml`.
waypoints:
  - [0.00, 0.20]
  - [0.06, 0.23]
  - [-0.06, 0.17]
  - [0.06, 0.17]
  - [-0.06, 0.23]
  - [0.00, 0.20]
durations: [0.35, 0.35, 0.35, 0.35, 0.35]
