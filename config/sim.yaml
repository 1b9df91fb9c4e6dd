sim_node:
  ros__parameters:
    mode: lockstep
