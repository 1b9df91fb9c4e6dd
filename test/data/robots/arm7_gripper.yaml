# The 7-DOF test arm with a two-finger gripper (arm7_gripper.urdf), fingers locked half open,
# on a 500 kg spacecraft, the paper's gains, a 0.1 rad initial error (docs/robots.md).
name: arm7_gripper_on_spacecraft
description: the 7-DOF test arm, fingers locked, on a 500 kg spacecraft, 0.1 rad start error
duration: 2.0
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
  # No disturbance: the paper gains do not reject even 0.01 N*m on links this light (docs/robots.md).
  disturbance: {type: none}
