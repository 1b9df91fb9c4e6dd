"""A bag that describes itself (docs/recording.md "What a bag says of its run"): the facts of
the run in ``metadata.yaml``'s ``custom_data``, as ``ros2 bag record --custom-data`` writes
them (string keys and values), and how the descriptions of several bags differ.

The recorder (:class:`fftsm_tools.recording.recorder.Recorder`) gathers the nodes' parameters; this
module, ROS-free, adds the scenario's digest and seeds, the package versions and the git
commit, writes the entries (:func:`describe`) and reads them back (:func:`read_description`).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fftsm_msgs_py.contract import CONTROLLER_NODE, SIM_NODE
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.scenario_files import scenario_path

#: Every key of ours begins with this.
PREFIX = 'fftsm.'
SCENARIO = PREFIX + 'scenario'
SCENARIO_SHA256 = PREFIX + 'scenario_sha256'
MODE = PREFIX + 'mode'
SEED = PREFIX + 'seed'
VERSIONS = PREFIX + 'versions'
GIT_COMMIT = PREFIX + 'git_commit'
PARAMETERS = PREFIX + 'parameters.'  #: + node name: the node's parameters (JSON) at the start
#: The distributions whose versions a bag records.
PACKAGES = ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools', 'numpy', 'pin',
            'numba', 'rosbags')
#: What a bag says when it could not learn a fact.
UNKNOWN = 'unknown'


def package_versions() -> dict[str, str]:
    """The installed version of each of :data:`PACKAGES` (``unknown`` if not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = UNKNOWN
    return out


def git_commit(where: Path | None = None) -> str:
    """The commit of the checkout holding this code (``<sha>``, ``<sha>+uncommitted changes``
    when files differ from it), or ``not a git checkout``."""
    here = where or Path(__file__).resolve().parent
    try:
        sha = subprocess.run(['git', '-C', str(here), 'rev-parse', 'HEAD'], capture_output=True,
                             text=True, timeout=5.0, check=True).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(here), 'status', '--porcelain',
                                '--untracked-files=no'], capture_output=True, text=True,
                               timeout=5.0, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return 'not a git checkout'
    return f'{sha}+uncommitted changes' if dirty else sha


def scenario_digest(name_or_path: str) -> str:
    """The SHA-256 of the scenario file's bytes (``unknown (why)`` if it cannot be read)."""
    try:
        return hashlib.sha256(scenario_path(name_or_path).read_bytes()).hexdigest()
    except (InterfaceError, OSError) as err:
        return f'{UNKNOWN} ({err})'


def scenario_seeds(name_or_path: str) -> str:
    """Every ``seed`` of the scenario, ``path.to.seed=value`` comma-separated, or ``none``
    when it draws nothing at random."""
    from fftsm_msgs_py.scenario_files import read_scenario

    try:
        _, doc = read_scenario(name_or_path)
    except InterfaceError as err:
        return f'{UNKNOWN} ({err})'
    found: list[str] = []

    def walk(node: Any, where: str) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                path = f'{where}.{key}' if where else str(key)
                if key == 'seed' and not isinstance(value, dict | list):
                    found.append(f'{path}={value}')
                else:
                    walk(value, path)
        elif isinstance(node, list):
            for i, value in enumerate(node):
                walk(value, f'{where}[{i}]')

    walk(doc, '')
    return ', '.join(found) or 'none (the scenario draws nothing at random)'


def code_facts() -> dict[str, str]:
    """The package versions and the git commit of the code that writes the bag."""
    return {VERSIONS: json.dumps(package_versions(), sort_keys=True), GIT_COMMIT: git_commit()}


def scenario_name(parameters: Mapping[str, Mapping[str, Any] | str]) -> str | None:
    """The scenario the nodes run: the simulator's ``scenario`` parameter, else the
    controller's (None while neither is known)."""
    for node in (SIM_NODE, CONTROLLER_NODE):
        p = parameters.get(node)
        if not isinstance(p, str) and p is not None and p.get('scenario'):
            return str(p['scenario'])
    return None


def scenario_facts(name: str | None) -> dict[str, str]:
    """The scenario's name, the digest of its file and its seeds (taken when the run starts:
    the file could change afterwards)."""
    if name is None:
        return {SCENARIO: UNKNOWN, SCENARIO_SHA256: UNKNOWN, SEED: UNKNOWN}
    return {SCENARIO: name, SCENARIO_SHA256: scenario_digest(name), SEED: scenario_seeds(name)}


def describe(parameters: Mapping[str, Mapping[str, Any] | str], facts: Mapping[str, str],
             extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The ``custom_data`` entries of a bag: ``facts`` (:func:`code_facts`,
    :func:`scenario_facts`), the mode (the simulator's parameter) and ``parameters`` (node ->
    its parameters at the start, or why they are not known) as JSON; ``extra``: the user's
    own entries (``--custom-data``)."""
    sim = parameters.get(SIM_NODE)
    out = {**scenario_facts(None), SCENARIO: scenario_name(parameters) or UNKNOWN, **facts,
           MODE: str(sim.get('mode', UNKNOWN)) if not isinstance(sim, str) and sim is not None
           else UNKNOWN}
    for node, p in sorted(parameters.items()):
        out[PARAMETERS + node] = p if isinstance(p, str) else json.dumps(
            dict(sorted(p.items())), sort_keys=True, default=str)
    out.update(extra or {})
    return out


@dataclass(frozen=True)
class BagDescription:
    """What a bag's ``custom_data`` says of its run (empty for a bag that says nothing)."""

    facts: dict[str, str] = field(default_factory=dict)  #: key (without PREFIX) -> value
    #: node -> its parameters at the start (name -> value), for the nodes the bag knows.
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    unknown_parameters: dict[str, str] = field(default_factory=dict)  #: node -> why not
    versions: dict[str, str] = field(default_factory=dict)
    other: dict[str, str] = field(default_factory=dict)  #: entries not of fftsm's

    @property
    def scenario(self) -> str | None:
        """The scenario's name, if the bag knows it."""
        name = self.facts.get('scenario')
        return None if name in (None, UNKNOWN) else name

    @property
    def empty(self) -> bool:
        return not (self.facts or self.parameters or self.unknown_parameters or self.other)

    def as_dict(self) -> dict[str, Any]:
        return {'facts': self.facts, 'parameters': self.parameters,
                'unknown_parameters': self.unknown_parameters, 'versions': self.versions,
                'other': self.other}


def read_description(custom: Mapping[str, str] | None) -> BagDescription:
    """A bag's ``custom_data`` read back (values that do not parse are kept as text)."""
    d = BagDescription()
    for key, value in (custom or {}).items():
        key, value = str(key), str(value)
        if key.startswith(PARAMETERS):
            try:
                params = json.loads(value)
            except ValueError:
                params = None
            if isinstance(params, dict):
                d.parameters[key[len(PARAMETERS):]] = params
            else:
                d.unknown_parameters[key[len(PARAMETERS):]] = value
        elif key == VERSIONS:
            try:
                versions = json.loads(value)
            except ValueError:
                versions = None
            if isinstance(versions, dict):
                d.versions.update({str(k): str(v) for k, v in versions.items()})
            else:
                d.facts['versions'] = value
        elif key.startswith(PREFIX):
            d.facts[key[len(PREFIX):]] = value
        else:
            d.other[key] = value
    return d


_ABSENT = object()


def _text(value: Any) -> str:
    """A value in a sentence: text as it is, anything else as JSON."""
    if value is _ABSENT:
        return 'absent'
    return value if isinstance(value, str) else json.dumps(value)


def differences(descriptions: Mapping[str, BagDescription]) -> list[str]:
    """How the bags' descriptions differ, one sentence per fact, version or parameter
    (``controller_node.k_a: a 0.8, b 1.2``); empty when they agree or fewer than two bags
    describe themselves."""
    described = {name: d for name, d in descriptions.items() if not d.empty}
    if len(described) < 2:
        return []
    out: list[str] = []

    def compare(label: str, values: Sequence[Any]) -> None:
        if any(v != values[0] for v in values[1:]):
            out.append(f'{label}: ' + ', '.join(
                f'{name} {_text(v)}' for name, v in zip(described, values, strict=True)))

    bags = list(described.values())
    for key in sorted({k for d in bags for k in d.facts}):
        compare(key, [d.facts.get(key, _ABSENT) for d in bags])
    for key in sorted({k for d in bags for k in d.versions}):
        compare(f'version of {key}', [d.versions.get(key, _ABSENT) for d in bags])
    nodes = sorted({n for d in bags for n in (*d.parameters, *d.unknown_parameters)})
    for node in nodes:
        if any(node not in d.parameters for d in bags):
            compare(f'{node} parameters', [
                'known' if node in d.parameters else d.unknown_parameters.get(node, 'absent')
                for d in bags])
            continue
        for name in sorted({p for d in bags for p in d.parameters[node]}):
            compare(f'{node}.{name}', [d.parameters[node].get(name, _ABSENT) for d in bags])
    return out
