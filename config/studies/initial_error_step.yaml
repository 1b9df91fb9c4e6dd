# Follow-up of initial_error_decades: do the large initial errors fail because of the 1 ms
# fixed step? The same 4 directions (same seed, same factor name), magnitudes 1-10 rad, the
# control/plant step at 1 ms and 0.1 ms. docs/sweeps.md has the findings.
study: initial_error_step
base: paper_case1
duration: 3.0     # s
seed: 0
vary:
  initial_error:
    magnitude: {logspace: [0, 1, 5]}     # rad: 1, 1.78, 3.16, 5.62, 10
    direction: random
    samples: 4
    about: reference
  dt: [0.001, 0.0001]                    # s, the fixed step (torque held over each step)
metrics: [settling_time_s.position, settling_time_s.velocity, peak_torque_Nm,
          saturation_count]
