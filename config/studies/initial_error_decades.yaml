# Does the settling time stay bounded as the initial position error grows by four decades?
# (the fixed-time claim of Theorem 1; docs/sweeps.md has the spec format and the findings)
study: initial_error_decades
description: >-
  paper_case1 with the initial joint positions q0 = q_d(0) + m*u: m log-spaced from 1e-3 to
  1e1 rad (4 per decade), u one of 4 seeded random unit directions in joint space (the same
  4 at every m), so ||e1(0)|| = m exactly. Everything else is the paper scenario: 10 %
  heavier plant, d_i = 0.5 sin(t + i) N*m, 1 ms fixed step, qdot(0) = 0.
base: paper_case1
duration: 5.0     # s, as the paper scenario: settled means "stays in the band to the end"
seed: 0
vary:
  initial_error:
    magnitude: {logspace: [-3, 1, 17]}   # rad, 2-norm of the offset
    direction: random
    samples: 4
    about: reference                     # q0 = q_d(0) + offset
metrics: [settling_time_s.position, settling_time_s.velocity, final_abs_error.position,
          final_abs_error.velocity, peak_torque_Nm, chattering_index, base_attitude_drift_rad,
          saturation_count]
