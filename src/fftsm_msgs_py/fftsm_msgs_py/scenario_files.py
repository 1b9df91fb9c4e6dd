"""Where the shared scenario files live, and how a node reads one (no validation here).

Scenario files (``config/scenarios/*.yaml``) are part of the contract between the nodes and the
tools: the simulator reads their ``plant`` section, the controller their ``controller`` section
and the tools the whole file. Each side validates its own section.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from fftsm_msgs_py.errors import InterfaceError


def config_dir() -> Path:
    """The workspace's ``config/``: ``$FFTSM_CONFIG_DIR``, the source checkout (editable pip
    install), or the ``fftsm_tools`` share directory of a colcon install."""
    env = os.environ.get('FFTSM_CONFIG_DIR')
    if env:
        return Path(env)
    source = Path(__file__).resolve().parents[3] / 'config'
    if (source / 'scenarios').is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory('fftsm_tools')) / 'config'
    except Exception as err:  # any failure means: not installed that way either
        raise InterfaceError('cannot find the fftsm config directory (config/scenarios); '
                             'set FFTSM_CONFIG_DIR') from err


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file from a name (``paper_case1``) or a path to a YAML file."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        if path.is_dir():
            raise InterfaceError(f'scenario {str(path)!r} is a directory, not a YAML file')
        if not path.is_file():
            raise InterfaceError(f'scenario file {str(path)!r} does not exist')
        return path
    candidate = config_dir() / 'scenarios' / f'{name_or_path}.yaml'
    if not candidate.is_file():
        raise InterfaceError(f'unknown scenario {str(name_or_path)!r}; known: '
                             f'{", ".join(list_scenarios())}')
    return candidate


def read_text(path: Path) -> str:
    """The text of a YAML input file (a scenario, a study spec); InterfaceError in one line if
    it cannot be read or is not UTF-8."""
    try:
        return path.read_text(encoding='utf-8')
    except UnicodeDecodeError as err:
        raise InterfaceError(f'{path}: cannot read: not UTF-8 text (byte {err.start}: '
                             f'{err.object[err.start:err.start + 1]!r})') from err
    except OSError as err:
        raise InterfaceError(f'{path}: cannot read: {err}') from err


def read_scenario(name_or_path: str | Path) -> tuple[Path, object]:
    """The path and the parsed YAML document of a scenario (unvalidated)."""
    path = scenario_path(name_or_path)
    text = read_text(path)
    try:
        return path, yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise InterfaceError(f'{path}: cannot read: {err}') from err
