"""The ROS-free, Pinocchio-free numpy core of the NFSMS controller (docs/control_law.md 1-4).

Importing this package must not import rclpy or pinocchio (checked by the test suite).
"""
