"""The simulator's one stepping path, shared by the simulator node and the headless runner.

Time is kept as an integer step count: ``t_k = k * dt`` with ``dt`` an integer number of
nanoseconds, so every process that stamps or reads the state agrees on ``t_k`` exactly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_sim.errors import SimError
from fftsm_sim.plant import FreeFloatingPlant
from fftsm_sim.plant_config import PlantConfig


class SimCore:
    """The true plant, its disturbance and the step clock (s, N*m)."""

    def __init__(self, urdf: str, config: PlantConfig, dt: float,
                 joint_names: Sequence[str] = JOINT_NAMES) -> None:
        dt_ns = round(dt * 1e9)
        if not dt > 0.0 or dt_ns <= 0 or abs(dt_ns * 1e-9 - dt) > 1e-15:
            raise SimError(f'dt must be a positive whole number of nanoseconds, got {dt!r} s')
        self.config = config
        self.dt = dt
        self.dt_ns = dt_ns
        self.plant = FreeFloatingPlant(urdf, config.uncertainty, integrator=config.integrator,
                                       substeps=config.substeps, joint_names=joint_names)
        if config.q0.shape != (len(self.plant.joint_names),):
            raise SimError(f'the plant section gives {config.q0.size} joint angles for the '
                           f'{len(self.plant.joint_names)} joints {list(joint_names)!r}')
        self.step_index = 0
        config.disturbance(0.0)  # its kernel compiled now, not at the first step
        self.last_disturbance: NDArray[np.float64] = np.zeros(len(self.plant.joint_names))
        self.reset()

    @property
    def time_ns(self) -> int:
        """Simulation time of the current state (ns)."""
        return self.step_index * self.dt_ns

    @property
    def time(self) -> float:
        """Simulation time of the current state (s)."""
        return self.time_ns / 1e9

    def reset(self) -> None:
        """Back to the configured initial state at t = 0."""
        c = self.config
        self.plant.reset(c.q0, c.qdot0, c.base_twist0)
        self.step_index = 0

    def step(self, tau: NDArray[np.float64]) -> None:
        """Apply ``tau`` (N*m) plus the disturbance at ``t_k`` over ``[t_k, t_k + dt)``."""
        self.last_disturbance = self.config.disturbance(self.time)
        self.plant.step(tau, self.last_disturbance, self.dt)
        self.step_index += 1
