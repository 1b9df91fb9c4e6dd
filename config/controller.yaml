# Parameters of the NFSMS controller node (the paper's section 4 values).
# Generated from the one parameter schema: fftsm_controller/params.py (see docs/parameters.md).
controller_node:
  ros__parameters:
    k_a: 0.8
