"""The ROS-free, Pinocchio-free core of the NFSMS controller: numpy, and numba kernels for the
per-element equations (docs/control_law.md 1-4, docs/performance.md).

Importing this package must not import rclpy or pinocchio (checked by the test suite).
"""
