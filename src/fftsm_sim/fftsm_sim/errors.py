"""The one error type of fftsm_sim."""

from __future__ import annotations


class SimError(ValueError):
    """Invalid input to the simulator: robot description, state, torque, step or configuration.

    Messages name the offending value (and, for configuration, its key path).
    """
