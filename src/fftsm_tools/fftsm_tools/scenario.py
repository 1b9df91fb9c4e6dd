"""Scenario files (``config/scenarios/*.yaml``): the one description of a run.

A scenario names the duration and step, the controller section (gains over
``config/controller.yaml``, trajectory) and the plant section (initial state, uncertainty,
disturbance). The headless runner, the launcher and the nodes all read it from here.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from fftsm_controller.core import ControllerConfig, parse_controller_config
from fftsm_controller.law.gains import Gains, load_gains_yaml
from fftsm_sim.plant_config import PlantConfig, parse_plant_config

_TOP_KEYS = ('name', 'description', 'duration', 'dt', 'controller', 'plant')


class ScenarioError(ValueError):
    """A scenario that cannot be found or is invalid; the message names file and key path."""


def config_dir() -> Path:
    """The workspace's ``config/``: ``$FFTSM_CONFIG_DIR``, the source checkout, or the
    ``fftsm_tools`` share directory of a colcon install."""
    env = os.environ.get('FFTSM_CONFIG_DIR')
    if env:
        return Path(env)
    source = Path(__file__).resolve().parents[3] / 'config'
    if (source / 'scenarios').is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory('fftsm_tools')) / 'config'
    except Exception as err:  # any failure means: not installed that way
        raise ScenarioError('cannot find the fftsm config directory; set FFTSM_CONFIG_DIR') \
            from err


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file from a name (``paper_case1``) or a path to a YAML file."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        if not path.is_file():
            raise ScenarioError(f'scenario file {str(path)!r} does not exist')
        return path
    candidate = config_dir() / 'scenarios' / f'{name_or_path}.yaml'
    if not candidate.is_file():
        raise ScenarioError(f'unknown scenario {str(name_or_path)!r}; known: '
                            f'{", ".join(list_scenarios())}')
    return candidate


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

    @property
    def steps(self) -> int:
        """Number of control steps; the run has ``steps + 1`` samples, t = 0 .. duration."""
        return round(self.duration / self.dt)

    def with_duration(self, duration: float) -> Scenario:
        return parse_scenario({**self.document, 'duration': duration}, self.source)


def _positive(doc: Mapping[str, Any], key: str, where: str) -> float:
    value = doc.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or value <= 0:
        raise ScenarioError(f'{where}{key}: expected a number > 0, got {value!r}')
    return float(value)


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
        controller = parse_controller_config(doc['controller'], base_gains)
        plant = parse_plant_config(doc['plant'])
    except ValueError as err:
        raise ScenarioError(f'{where}{err}') from err
    return Scenario(str(doc['name']), str(doc.get('description', '')), duration, dt,
                    controller, plant, source, dict(doc))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario by name or path."""
    path = scenario_path(name_or_path)
    try:
        doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        raise ScenarioError(f'{path}: cannot read: {err}') from err
    return parse_scenario(doc, path)
