# The 7-DOF test arm whose second finger mimics the first (arm7_mimic_gripper.urdf): the first
# finger locked half open fixes the second with it; otherwise arm7_gripper.yaml (docs/robots.md).
name: arm7_mimic_gripper_on_spacecraft
description: the 7-DOF test arm, mimic fingers locked by the first, on a 500 kg spacecraft
duration: 1.0
dt: 0.001
robot:
  urdf: arm7_mimic_gripper.urdf
  locked: {finger_left_joint: 0.02}   # m; finger_right_joint mimics it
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
