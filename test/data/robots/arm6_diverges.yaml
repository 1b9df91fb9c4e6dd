# arm6.yaml under a disturbance that its paper gains cannot hold: d_i = 10 sin(t) N*m on every
# joint. The sampled loop diverges at t = 0.141 s (its torque leaves 100 times the 500 N*m
# effort limit): the divergence tests of every command (docs/faults.md).
name: arm6_diverges
description: the 6-DOF test arm under d_i = 10 sin(t) N*m, which the paper gains cannot hold
duration: 0.3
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
  disturbance: {type: sinusoid, amplitude: 10.0, omega: 1.0, phase_step: 0.0}  # N*m
