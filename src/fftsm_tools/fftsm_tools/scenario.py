"""Scenario files (``config/scenarios/*.yaml``): the one description of a run.

A scenario names the duration and step, the controller section (gains over
``config/controller.yaml``, trajectory) and the plant section (initial state, uncertainty,
disturbance). The headless runner, the launcher and the nodes all read it from here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fftsm_controller.core import ControllerConfig, parse_controller_config
from fftsm_controller.law.gains import Gains, load_gains_yaml
from fftsm_msgs_py.divergence import DivergenceBounds, parse_bounds
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.scenario_files import config_dir, list_scenarios, read_scenario
from fftsm_msgs_py.values import ValueChecks
from fftsm_sim.errors import SimError
from fftsm_sim.plant_config import PlantConfig, parse_plant_config
from fftsm_sim.robot import Robot, parse_robot

_TOP_KEYS = ('name', 'description', 'duration', 'dt', 'robot', 'controller', 'plant',
             'divergence')


class ScenarioError(ValueError):
    """A scenario that cannot be found or is invalid; the message names file and key path."""


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration: float  #: s
    dt: float  #: s
    controller: ControllerConfig
    plant: PlantConfig
    source: Path | None
    document: Mapping[str, Any]
    robot: Robot  #: the robot description and the controlled joints (the shipped arm by default)
    #: where the run counts as diverged (the ``divergence`` section; docs/faults.md)
    divergence: DivergenceBounds = DivergenceBounds()

    @property
    def steps(self) -> int:
        """Number of control steps; the run has ``steps + 1`` samples, t = 0 .. duration."""
        return round(self.duration / self.dt)

    def with_duration(self, duration: float) -> Scenario:
        return parse_scenario({**self.document, 'duration': duration}, self.source)


_checks = ValueChecks(ScenarioError)  # (the value checks every parser shares)


def _positive(doc: Mapping[str, Any], key: str, where: str) -> float:
    return _checks.as_float(doc.get(key), f'{where}{key}', strictly_positive=True,
                            expect='a number > 0')


def parse_scenario(doc: Any, source: Path | None = None,
                   base_gains: Gains | None = None) -> Scenario:
    """Validate a scenario mapping; every error names the file and the key path."""
    where = f'{source}: ' if source is not None else ''
    if not isinstance(doc, Mapping):
        raise ScenarioError(f'{where}expected a mapping at the top level, got {doc!r}')
    unknown = sorted(set(doc) - set(_TOP_KEYS))
    if unknown:
        raise ScenarioError(f'{where}unknown key(s) {unknown}; expected {list(_TOP_KEYS)}')
    for key in ('name', 'duration', 'dt', 'controller', 'plant'):
        if key not in doc:
            raise ScenarioError(f'{where}{key}: required key missing')
    duration = _positive(doc, 'duration', where)
    dt = _positive(doc, 'dt', where)
    if abs(round(duration / dt) * dt - duration) > 1e-9 * duration:
        raise ScenarioError(f'{where}duration={duration!r} is not a whole number of dt={dt!r}')
    if base_gains is None:
        base_gains = load_gains_yaml(config_dir() / 'controller.yaml')
    try:
        robot = parse_robot(doc.get('robot'), None if source is None else source.parent)
    except SimError as err:
        raise ScenarioError(f'{where}{err}') from err
    n = robot.n
    try:
        controller = parse_controller_config(doc['controller'], base_gains, n=n)
        plant = parse_plant_config(doc['plant'], n=n)
    except ValueError as err:
        hint = '' if 'robot' not in doc else \
            f' (the robot has n = {n} joints: {", ".join(robot.joints)}, from robot.urdf)'
        raise ScenarioError(f'{where}{err}{hint}') from err
    try:
        divergence = parse_bounds(doc.get('divergence'))
    except InterfaceError as err:
        raise ScenarioError(f'{where}{err}') from err
    return Scenario(str(doc['name']), str(doc.get('description', '')), duration, dt,
                    controller, plant, source, dict(doc), robot, divergence)


def load_scenario(name_or_path: str | Path, duration: float | None = None) -> Scenario:
    """Load and validate a scenario by name or path; with ``duration`` (s), run that long
    instead of the scenario's duration (the ``--duration`` of the commands)."""
    try:
        path, doc = read_scenario(name_or_path)
    except InterfaceError as err:
        raise ScenarioError(str(err)) from err
    scenario = parse_scenario(doc, path)
    if duration is None:
        return scenario
    if isinstance(duration, bool) or not math.isfinite(duration) or duration <= 0:
        raise ScenarioError(f'--duration must be a number of seconds > 0, got {duration!r}')
    try:
        return scenario.with_duration(duration)
    except ScenarioError as err:  # e.g. not a whole number of steps: the option's fault
        raise ScenarioError(f'--duration {duration!r}: {err}') from err


__all__ = ['Scenario', 'ScenarioError', 'config_dir', 'list_scenarios', 'load_scenario',
           'parse_scenario']
