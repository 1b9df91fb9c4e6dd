"""The ROS-free, Pinocchio-free numpy core of the NFSMS controller (CONTROL_LAW.md sections 1-4).

Importing this package must not import rclpy or pinocchio (checked by the test suite).
"""
