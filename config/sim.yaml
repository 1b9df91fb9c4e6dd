# Parameters of the simulator node. Generated from the schema in
# fftsm_sim/params.py: python -m fftsm_sim.params --write .
sim_node:
  ros__parameters:
    mode: 'lockstep'
    scenario: 'paper_case1'
    urdf_path: ''
    dt: 0.0
    duration: -1.0
    exit_at_end: true
    command_timeout: 0.01
    lockstep_timeout: 0.05
    lockstep_retries: 3
    lockstep_patience: 2.0
    min_subscribers: 1
    start_delay: 0.5
    recorder_window: 8
    min_recorders: 0
    odom_every: 10
    cpu_affinity: ''
    thread_priority: 0
