# The arm7_gripper test scenario under the shipped scenarios' disturbance d_i = 0.5 sin(t + i) N*m,
# for 3 s: the arm fftsm tune is shown on (docs/tuning.md). The paper's gains do not settle it.
name: arm7_gripper_on_spacecraft_disturbed
description: the 7-DOF test arm, fingers locked, on a 500 kg spacecraft, 0.1 rad start error, d_i = 0.5 sin(t + i) N*m
duration: 3.0
dt: 0.001
robot:
  urdf: arm7_gripper.urdf
  locked: {finger_left_joint: 0.02, finger_right_joint: 0.02}   # m
  base:
    mass: 500.0
    inertia: [[80.0, 2.0, 0.0], [2.0, 90.0, 0.0], [0.0, 0.0, 70.0]]
    mount: {xyz: [0.0, 0.0, 0.9], rpy: [0.0, 0.0, 0.3]}
controller:
  gains: {}
  trajectory:
    type: sinusoid
    center: [0.1, 0.7, 0.1, -1.0, 0.1, 0.5, 0.1]
    amplitude: 0.2
    omega: 0.5
plant:
  initial_state:
    q: [0.0, 0.6, 0.0, -1.1, 0.0, 0.4, 0.0]
  uncertainty: {mass_scale: 1.1, inertia_scale: 1.1, base_mass_scale: 1.05}
  disturbance: {type: sinusoid, amplitude: 0.5, omega: 1.0, phase_step: 1.0}  # N*m
