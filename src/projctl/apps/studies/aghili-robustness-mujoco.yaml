# projctl study aghili-robustness-mujoco: the same question against MuJoCo as the plant, with
# MuJoCo's own joint friction (damping, frictionloss) and armature (rotor inertia reflected
# through a gear: up to 1e-4 kg m^2 here), which the controller's model does not have.
name: aghili-robustness-mujoco
mechanism: aghili-slider
motion: paper
duration: 3.0
rate: 1000.0
plant: mujoco
seed: 2027
draws: 20
controllers:
  - {name: printed, law: paper}
  - {name: consistent, law: consistent}
scenarios:
  - {name: ideal, velocity: measured}
  - name: friction-armature
    velocity: measured
    vary: {viscous: {uniform: [0.0, 0.05]}, coulomb: {uniform: [0.0, 0.05]}, armature: {uniform: [0.0, 1.0e-4]}}
