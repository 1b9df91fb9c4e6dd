"""The simulator node's parameters at work, ROS-free: what the scenario and ``urdf_path`` give,
the stepping protocol's timing, and the review of a proposed change (docs/sim_parameters.md).

:mod:`fftsm_sim.params` is the schema; this module is what the node does with its values
(``values``: name -> value, as the node read them):

- :func:`read_setup`: the run the values describe: the scenario file, its robot (or the URDF of
  ``urdf_path``, every movable joint controlled; not both), the plant section, ``dt`` and
  ``duration`` (the scenario's where the parameter leaves them to it);
- :func:`make_protocol` and :func:`apply_timing`: the stepping protocol's four timing settings
  from the values, at start and after each accepted change;
- :func:`review`: why a proposed change is refused (the first value the schema's rules refuse,
  those of ``fftsm run --set`` too), None to accept it whole.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.scenario_files import read_scenario
from fftsm_sim.errors import SimError
from fftsm_sim.params import SIM_PARAMS, check_sim_value
from fftsm_sim.plant_config import PlantConfig, parse_plant_config
from fftsm_sim.robot import Robot, compose, parse_robot, resolve_urdf
from fftsm_sim.stepping import StepProtocol


class SimSetup(NamedTuple):
    """The run that the node's parameters describe."""

    path: Path  #: the scenario file
    robot: Robot  #: the robot description and its controlled joints
    config: PlantConfig  #: the scenario's plant section
    dt: float  #: the step (s)
    duration: float  #: the run's length (s of simulation time; 0: until stopped)


def read_setup(values: Mapping[str, Any]) -> SimSetup:
    """The run of the parameter ``values`` (``scenario``, ``urdf_path``, ``dt`` in s, 0: the
    scenario's, ``duration`` in s, < 0: the scenario's); SimError naming the scenario when its
    file, its robot or its plant section is refused, or when both it and ``urdf_path`` name a
    robot."""
    try:
        path, document = read_scenario(values['scenario'])
        doc: Any = document  # (unvalidated YAML: what is not a scenario is refused below)
        if values['urdf_path'] and doc.get('robot') is not None:
            raise SimError('the scenario names its robot (robot.urdf): leave urdf_path '
                           f"empty, got {values['urdf_path']!r}")
        robot = parse_robot(doc.get('robot'), path.parent)
        if values['urdf_path']:  # the URDF as it is, every movable joint controlled
            file = resolve_urdf(values['urdf_path'], None, 'urdf_path')
            urdf, joints = compose(file.read_text(encoding='utf-8'), {}, None, None,
                                   f'urdf_path ({file.name})')
            robot = Robot(urdf, joints, str(file))
        config = parse_plant_config(doc['plant'], n=robot.n)
        dt = float(values['dt'] or doc['dt'])
        duration = float(doc['duration'] if values['duration'] < 0 else values['duration'])
    except (InterfaceError, SimError, KeyError, TypeError) as err:
        raise SimError(f"scenario {values['scenario']!r}: {err}") from err
    return SimSetup(path, robot, config, dt, duration)


def make_protocol(n: int, lockstep: bool, values: Mapping[str, Any]) -> StepProtocol:
    """The stepping protocol of ``n`` joints, lockstep or real time, with the timing of
    ``values`` (``command_timeout`` in s of the node clock, the lockstep settings in wall s)."""
    return StepProtocol(n, lockstep, round(values['command_timeout'] * 1e9),
                        values['lockstep_timeout'], values['lockstep_retries'],
                        values['lockstep_patience'])


def apply_timing(protocol: StepProtocol, values: Mapping[str, Any]) -> None:
    """Set the protocol's four timing settings from ``values`` (s; after a change was
    accepted): the next check or step uses them."""
    protocol.command_timeout_ns = round(values['command_timeout'] * 1e9)
    protocol.lockstep_timeout = values['lockstep_timeout']
    protocol.lockstep_retries = values['lockstep_retries']
    protocol.lockstep_patience = values['lockstep_patience']


def review(params: Iterable[tuple[str, Any]]) -> str | None:
    """Why the change to the ``(name, value)`` pairs is refused (the reason of the first value
    the simulator's schema refuses), None when every value is admissible. Names that are not
    the simulator's (``use_sim_time`` and the other rcl parameters) are rcl's to check."""
    for name, value in params:
        reason = check_sim_value(name, value) if name in SIM_PARAMS else None
        if reason:
            return reason
    return None
