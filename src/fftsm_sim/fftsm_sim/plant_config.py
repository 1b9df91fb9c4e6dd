"""The plant section of a scenario: initial state, uncertainty, disturbance (with pushes),
integrator, and the actuators and sensors between the law and the joints.

The simulator node and the headless runner read the same section, so both start the same plant.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.contract import N_JOINTS
from fftsm_sim._parsing import as_int, as_mapping, as_vector, check_keys
from fftsm_sim.actuation import (
    ActuatorConfig,
    Push,
    SensorConfig,
    parse_actuator,
    parse_pushes,
    parse_sensor,
)
from fftsm_sim.disturbance import Disturbance, Zero, parse_disturbance
from fftsm_sim.errors import SimError
from fftsm_sim.integrators import DEFAULT_INTEGRATOR, INTEGRATORS
from fftsm_sim.uncertainty import Uncertainty, parse_uncertainty

_Section = Mapping[str, object] | None
_PLANT_KEYS = ('initial_state', 'uncertainty', 'disturbance', 'integrator', 'substeps',
               'actuator', 'sensor')
_STATE_KEYS = ('q', 'qdot', 'base_twist')


@dataclass(frozen=True)
class PlantConfig:
    """Everything the simulator needs besides the robot description and the step."""

    q0: NDArray[np.float64]  #: initial joint positions (rad)
    qdot0: NDArray[np.float64]  #: initial joint velocities (rad/s)
    base_twist0: NDArray[np.float64] | None = None  #: None: zero total momentum
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    disturbance: Disturbance = field(default_factory=Zero)
    integrator: str = DEFAULT_INTEGRATOR
    substeps: int = 1
    actuator: ActuatorConfig = field(default_factory=ActuatorConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    pushes: tuple[Push, ...] = ()  #: impulses on links or the base (the disturbance's pushes)

    @property
    def ideal_io(self) -> bool:
        """Whether the joints get the command and the controller sees the state exactly, with
        no push (the plant then steps as it did before actuators and sensors existed)."""
        return not (self.actuator.shapes_command or self.sensor.active or self.pushes)


def parse_plant_config(mapping: Mapping[str, object], path: str = 'plant',
                       n: int = N_JOINTS) -> PlantConfig:
    """Parse a scenario's ``plant`` section for ``n`` joints; errors name the key path.

    Form::

        initial_state: {q: [n rad], qdot: [n rad/s], base_twist: null or [6]}
        uncertainty: {mass_scale: 1.1, inertia_scale: 1.1}   # see parse_uncertainty
        disturbance: {type: sinusoid, amplitude: 0.5,        # see parse_disturbance
                      pushes: [{time: 2.5, link: base, impulse: [3 or 6]}]}  # parse_pushes
        integrator: rk4                                      # or semi_implicit_euler
        substeps: 1
        actuator: {torque_limit: 50 | [n] | urdf, lag_s: T, delay_steps: K,
                   armature: VALUE | [n], friction: {viscous: B, coulomb: F}}
        sensor: {position_noise: SIGMA, velocity_noise: SIGMA, quantization: Q, seed: S}
    """
    section = as_mapping(mapping, path)
    check_keys(section, _PLANT_KEYS, path)
    if 'initial_state' not in section:
        raise SimError(f'{path}.initial_state: required key missing')
    state = as_mapping(section['initial_state'], f'{path}.initial_state')
    check_keys(state, _STATE_KEYS, f'{path}.initial_state')
    if 'q' not in state:
        raise SimError(f'{path}.initial_state.q: required key missing ({n} angles, rad)')
    q0 = as_vector(state['q'], f'{path}.initial_state.q', n)
    qdot0 = as_vector(state.get('qdot', [0.0] * n), f'{path}.initial_state.qdot', n)
    twist = state.get('base_twist')
    base_twist0 = None if twist is None else as_vector(twist, f'{path}.initial_state.base_twist',
                                                       6)
    integrator = section.get('integrator', DEFAULT_INTEGRATOR)
    if integrator not in INTEGRATORS:
        raise SimError(f'{path}.integrator: expected one of {list(INTEGRATORS)}, '
                       f'got {integrator!r}')
    disturbance = cast(_Section, section.get('disturbance'))
    pushes: tuple[Push, ...] = ()
    if disturbance is not None and 'pushes' in as_mapping(disturbance, f'{path}.disturbance'):
        pushes = parse_pushes(disturbance['pushes'], f'{path}.disturbance.pushes')
        disturbance = {k: v for k, v in disturbance.items() if k != 'pushes'} or None
    return PlantConfig(
        q0=q0, qdot0=qdot0, base_twist0=base_twist0,
        # The parsers check that their section is a mapping (or None) themselves.
        uncertainty=parse_uncertainty(cast(_Section, section.get('uncertainty')),
                                      f'{path}.uncertainty', n),
        disturbance=parse_disturbance(disturbance, f'{path}.disturbance', n),
        integrator=str(integrator),
        substeps=as_int(section.get('substeps', 1), f'{path}.substeps', minimum=1),
        actuator=parse_actuator(cast(_Section, section.get('actuator')), f'{path}.actuator', n),
        sensor=parse_sensor(cast(_Section, section.get('sensor')), f'{path}.sensor'),
        pushes=pushes,
    )
