# The paper scenario, case 3 of section 4 (docs/design.md "The paper scenario").
# The paper gives no trajectory, disturbance or uncertainty: these are the project's.
name: paper_case3
description: >-
  Paper section 4, initial state case 3; q_d = q_c + 0.2 sin(0.5 t); plant links 10 % heavier
  than the nominal model; d_i = 0.5 sin(t + i) N*m.
duration: 5.0     # s
dt: 0.001         # s, fixed step: the torque from the state at t_k is held over [t_k, t_k+1)
controller:
  gains: {}       # the paper's section 4 values (config/controller.yaml)
  trajectory:
    type: sinusoid
    # q_c = [0, pi/3, 0, pi/4, pi/4, 0, pi/6] + 0.1 (rad)
    center: [0.1, 1.1471975511965977, 0.1, 0.8853981633974483, 0.8853981633974483, 0.1, 0.6235987755982988]
    amplitude: 0.2  # rad
    omega: 0.5      # rad/s
plant:
  initial_state:
    q: [0.0, 1.0471975511965976, 0.0, 0.7853981633974483, 0.7853981633974483, 0.0, 0.5235987755982988]  # rad: [0, pi/3, 0, pi/4, pi/4, 0, pi/6]
    qdot: [0.1, 0.2, -0.1, 0.05, 0.0, 0.05, -0.1]  # rad/s
    base_twist: null  # zero total momentum
  uncertainty:
    mass_scale: 1.1     # every link 10 % heavier than in the controller's model
    inertia_scale: 1.1
  disturbance: {type: sinusoid, amplitude: 0.5, omega: 1.0, phase_step: 1.0}  # N*m
  integrator: rk4  # fourth order on the manifold: see docs/plant.md for the measured choice
  substeps: 1
