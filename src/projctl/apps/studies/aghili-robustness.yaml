# projctl study aghili-robustness: does the consistent law's advantage over the printed law (18)
# survive the real plant? The paper's experiment (3 s of its path at 1 kHz), each imperfection
# alone and all combined, at magnitudes plausible for a small geared lab mechanism:
#   model error   +-10 % on every body's mass and inertia, +-5 mm on every centre of mass;
#   friction      viscous up to 0.05 N m s/rad and Coulomb up to 0.05 N m on every joint
#                 (1-2 % of the 3 N m torques of the path);
#   encoders      12 bits a turn (1.5 mrad), velocities differentiated through a 200 Hz filter;
#   drives        one control period of delay, +-5 % torque constants, 0.01 N m torque noise;
#   geometry      +-0.5 % on every link length of the controller's model (CAD tolerances);
#   offsets       +-2 mrad zero offsets of the plant's motor encoders (uncalibrated);
#   limit         everything at once, under the reconstruction's 3.2 N m torque limit.
# 60 draws a scenario: every median comes with a 90 % bootstrap interval, and the laws are
# compared by their paired ratio per draw.
name: aghili-robustness
mechanism: aghili-slider
motion: paper
duration: 3.0
rate: 1000.0
seed: 2026
draws: 60
controllers:
  - {name: printed, law: paper}
  - {name: consistent, law: consistent}
  - {name: consistent-bounded, law: consistent, allocation: bounded}
  - {name: unprojected, law: consistent, form: unprojected}
scenarios:
  - {name: ideal, velocity: measured}
  - name: model-error
    velocity: measured
    vary: {mass_error: 0.10, com_error: 0.005}
  - name: friction
    velocity: measured
    vary: {viscous: {uniform: [0.0, 0.05]}, coulomb: {uniform: [0.0, 0.05]}}
  - name: encoders
    vary: {encoder_bits: 12, velocity_filter_hz: 200}
  - name: delay
    velocity: measured
    vary: {delay: 1}
  - name: drives
    velocity: measured
    vary: {torque_constant_error: 0.05, torque_noise: 0.01}
  - name: geometry
    velocity: measured
    vary: {geometry_error: 0.005}
  - name: offsets
    velocity: measured
    vary: {encoder_offset: 0.002}
  - name: combined
    vary: {mass_error: 0.10, com_error: 0.005, viscous: {uniform: [0.0, 0.05]}, coulomb: {uniform: [0.0, 0.05]},
           encoder_bits: 12, velocity_filter_hz: 200, delay: 1, torque_constant_error: 0.05, torque_noise: 0.01,
           geometry_error: 0.005, encoder_offset: 0.002}
  - name: combined-3.2Nm
    vary: {mass_error: 0.10, com_error: 0.005, viscous: {uniform: [0.0, 0.05]}, coulomb: {uniform: [0.0, 0.05]},
           encoder_bits: 12, velocity_filter_hz: 200, delay: 1, torque_constant_error: 0.05, torque_noise: 0.01,
           geometry_error: 0.005, encoder_offset: 0.002, torque_limit: 3.2}
