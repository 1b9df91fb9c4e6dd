"""The simulator's one stepping path, shared by the simulator node and the headless runner.

A step applies what the actuators make of the law's command, plus the disturbance and any
push, and the controller is given what the sensors make of the state
(:mod:`fftsm_sim.actuation`); with neither configured both are exact.

Time is kept as an integer step count: ``t_k = k * dt`` with ``dt`` an integer number of
nanoseconds, so every process that stamps or reads the state agrees on ``t_k`` exactly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_sim.actuation import Actuator, Pushes, Sensor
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
                                       substeps=config.substeps, joint_names=joint_names,
                                       armature=config.actuator.armature)
        n = len(self.plant.joint_names)
        if config.q0.shape != (n,):
            raise SimError(f'the plant section gives {config.q0.size} joint angles for the '
                           f'{n} joints {list(joint_names)!r}')
        #: the torque the joints get from the command (None: the command itself), what the
        #: controller sees of the state (None: the state itself), the pushes (None: none)
        self.actuator, self.sensor, self.pushes = io_devices(config, self.plant.model,
                                                             self.plant.joint_names, dt)
        self.step_index = 0
        config.disturbance(0.0)  # its kernel compiled now, not at the first step
        self.last_disturbance: NDArray[np.float64] = np.zeros(n)
        #: the joint torques of the last step (N*m): after the actuators, before the disturbance
        self.last_applied: NDArray[np.float64] = np.zeros(n)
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
        if self.actuator is not None:
            self.actuator.reset()
        self.last_applied = np.zeros(len(self.plant.joint_names))
        self.step_index = 0

    def measured(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """What the controller sees of the current state: ``(q rad, qdot rad/s)`` through the
        sensors (the state itself without them; new arrays)."""
        plant = self.plant
        if self.sensor is None:
            return plant.q, plant.qdot
        return self.sensor.measure(self.step_index, plant.q, plant.qdot)

    def step(self, tau: NDArray[np.float64]) -> None:
        """Apply what the actuators make of the command ``tau`` (N*m), plus the disturbance at
        ``t_k`` and any push, over ``[t_k, t_k + dt)``."""
        self.last_disturbance = self.config.disturbance(self.time)
        applied = tau if self.actuator is None else self.actuator.apply(tau, self.plant.qdot)
        external = None if self.pushes is None else \
            self.pushes.force(self.step_index, self.plant.state_views()[0])
        self.plant.step(applied, self.last_disturbance, self.dt, external)
        self.last_applied = applied
        self.step_index += 1


def io_devices(config: PlantConfig, model: pin.Model, joint_names: Sequence[str], dt: float
               ) -> tuple[Actuator | None, Sensor | None, Pushes | None]:
    """The actuator, sensor and pushes a plant section configures on the plant ``model``,
    each None when the section leaves it ideal (:mod:`fftsm_sim.actuation`); ``dt`` the step,
    s (the actuator's lag and delay, and a push spread over one step, depend on it)."""
    n = len(joint_names)
    idx_v = [model.joints[model.getJointId(j)].idx_v for j in joint_names]
    actuator = None if not config.actuator.shapes_command else \
        Actuator(config.actuator, n, dt, np.asarray(model.effortLimit)[idx_v])
    sensor = Sensor(config.sensor, n) if config.sensor.active else None
    pushes = None if not config.pushes else \
        Pushes(config.pushes, model, dt, body_name(model, 1),
               body_name(model, model.getJointId(joint_names[-1])))
    return actuator, sensor, pushes


def body_name(model: pin.Model, joint_id: int) -> str:
    """The name of the (first) body joint ``joint_id`` moves: joint 1, the free-flyer root,
    carries the base."""
    for frame in model.frames:
        if frame.parentJoint == joint_id and frame.type == pin.FrameType.BODY:
            return str(frame.name)
    raise SimError(f'the model has no body on its joint {model.names[joint_id]!r}')
