"""Error types of fftsm_controller (outside the ROS-free, Pinocchio-free law core)."""

from __future__ import annotations


class FftsmControllerError(ValueError):
    """Invalid input to the controller package. Messages name the offending value."""


class ModelError(FftsmControllerError):
    """The nominal model cannot be built from the robot description, or got a bad state."""
