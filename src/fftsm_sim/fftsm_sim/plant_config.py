"""The plant section of a scenario: initial state, uncertainty, disturbance, integrator.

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
from fftsm_sim.disturbance import Disturbance, Zero, parse_disturbance
from fftsm_sim.errors import SimError
from fftsm_sim.plant import DEFAULT_INTEGRATOR, INTEGRATORS
from fftsm_sim.uncertainty import Uncertainty, parse_uncertainty

_Section = Mapping[str, object] | None
_PLANT_KEYS = ('initial_state', 'uncertainty', 'disturbance', 'integrator', 'substeps')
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


def parse_plant_config(mapping: Mapping[str, object], path: str = 'plant',
                       n: int = N_JOINTS) -> PlantConfig:
    """Parse a scenario's ``plant`` section for ``n`` joints; errors name the key path.

    Form::

        initial_state: {q: [n rad], qdot: [n rad/s], base_twist: null or [6]}
        uncertainty: {mass_scale: 1.1, inertia_scale: 1.1}   # see parse_uncertainty
        disturbance: {type: sinusoid, amplitude: 0.5}        # see parse_disturbance
        integrator: rk4                                      # or semi_implicit_euler
        substeps: 1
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
    return PlantConfig(
        q0=q0, qdot0=qdot0, base_twist0=base_twist0,
        # Both parsers check that their section is a mapping (or None) themselves.
        uncertainty=parse_uncertainty(cast(_Section, section.get('uncertainty')),
                                      f'{path}.uncertainty', n),
        disturbance=parse_disturbance(cast(_Section, section.get('disturbance')),
                                      f'{path}.disturbance', n),
        integrator=str(integrator),
        substeps=as_int(section.get('substeps', 1), f'{path}.substeps', minimum=1),
    )
