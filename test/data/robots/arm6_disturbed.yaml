# The arm6 test scenario under the shipped scenarios' disturbance d_i = 0.5 sin(t + i) N*m,
# for 3 s: the arm fftsm tune is shown on (docs/tuning.md). The paper's gains do not settle it.
name: arm6_on_spacecraft_disturbed
description: the 6-DOF test arm on a 500 kg spacecraft, sinusoidal reference, 0.1 rad start error, d_i = 0.5 sin(t + i) N*m
duration: 3.0
dt: 0.001
robot:
  urdf: arm6.urdf
  base:
    mass: 500.0                     # kg
    inertia: [80.0, 90.0, 70.0]     # kg m^2, principal, about the base CoM
    mount: {xyz: [0.8, 0.0, 0.4], rpy: [0.0, 0.0, 0.0]}
controller:
  gains: {}
  trajectory:
    type: sinusoid
    center: [0.1, 0.6, -0.9, 0.2, 0.5, 0.1]
    amplitude: 0.2
    omega: 0.5
plant:
  initial_state:
    q: [0.0, 0.5, -1.0, 0.1, 0.4, 0.0]
  uncertainty: {mass_scale: 1.1, inertia_scale: 1.1, base_mass_scale: 1.05}
  disturbance: {type: sinusoid, amplitude: 0.5, omega: 1.0, phase_step: 1.0}  # N*m
