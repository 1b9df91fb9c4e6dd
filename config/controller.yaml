# Parameters of the NFSMS controller node: the paper's section 4 gains and the
# node's own parameters. Generated from the one schema (params.py, law/gains.py
# of fftsm_controller): python -m fftsm_controller.params --write .
controller_node:
  ros__parameters:
    k_a: 0.8
    k_b: 0.6
    s_m: 0.5
    s_n: 0.5
    s_r: 1.0
    delta: 0.001
    alpha1: 1.2857142857142858
    beta1: 0.8823529411764706
    alpha2: 1.2857142857142858
    beta2: 0.8823529411764706
    gamma1: 0.8
    gamma2: 0.6
    gamma3: 0.4
    ss_m: 0.5
    ss_n: 1.2
    ss_r: 2.0
    eta: [0.8, 0.3, 2.0]
    eps_n: 0.1
    upsilon: [0.01, 0.01, 0.01]
    k_joint: [1.0]
    gamma_joint: [1.0]
    joints: []
    urdf_path: ''
    scenario: ''
    law: 'nfsms'
    c_hat0: [0.0, 0.0, 0.0]
    cpu_affinity: ''
    thread_priority: 0
    max_dt: 0.01
    state_timeout: 0.5
    introspection_every: 1
    publish_introspection: true
    recorder_window: 8
    autostart: true
    # Without a scenario the reference is the sinusoid of the trajectory_* parameters
    # (docs/parameters.md); their defaults are the docs/design.md reference.
