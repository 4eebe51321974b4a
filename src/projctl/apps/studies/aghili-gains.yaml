# projctl study aghili-gains: which gains keep the tracking error under 1 mm under every
# imperfection of aghili-robustness's "combined" scenario at once? The consistent law, a grid of
# Kp x Kd, four draws of the conditions at each point.
name: aghili-gains
mechanism: aghili-slider
motion: paper
duration: 3.0
seed: 2028
draws: 4
controllers:
  - {name: consistent, law: consistent}
scenarios:
  - name: combined
    vary: {mass_error: 0.10, com_error: 0.005, viscous: {uniform: [0.0, 0.05]}, coulomb: {uniform: [0.0, 0.05]},
           encoder_bits: 12, velocity_filter_hz: 200, delay: 1, torque_constant_error: 0.05, torque_noise: 0.01}
sweep:
  kp: [60, 120, 240, 480, 960, 1920]
  kd: [10, 20, 45, 90]
