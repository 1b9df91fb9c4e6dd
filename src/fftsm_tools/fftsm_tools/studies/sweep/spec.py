"""A study spec: parsed, validated and expanded into runs (docs/sweeps.md).

:func:`load_study` and :func:`parse_study` turn a spec's factors (grids, decades, seeded
draws over key paths of the scenario document, and the initial position error:
:mod:`~fftsm_tools.studies.sweep.factors`) into a :class:`Study`; every run's scenario is validated
before anything runs (:class:`~fftsm_tools.studies.sweep.runs.RunBuilder`), and a bad spec raises
:class:`~fftsm_tools.studies.sweep.errors.SweepError` naming the key path and the offending value.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.scenario_files import read_text
from fftsm_tools.analysis.metrics import flatten_metrics
from fftsm_tools.studies.sweep.errors import SweepError
from fftsm_tools.studies.sweep.factors import (
    INITIAL_ERROR,
    Factor,
    Level,
    initial_error_factor,
    key_path_factor,
)
from fftsm_tools.studies.sweep.keypaths import parse_key_path, set_path, show_path
from fftsm_tools.studies.sweep.runs import Run, RunBuilder
from fftsm_tools.studies.sweep.values import count, number, plain

if TYPE_CHECKING:
    from fftsm_controller.law.gains import Gains

SPEC_KEYS = ('study', 'description', 'base', 'duration', 'seed', 'samples', 'set', 'vary',
             'combine', 'metrics')
_COMBINE = ('product', 'zip')
_N_JOINTS = 7  # (only to name the metrics: their names do not depend on it)
#: The most runs a study may expand into.
MAX_RUNS = 100_000

DERIVED_COLUMNS = ('e1_0_norm_rad', 'theorem1_sliding_bound_s', 'theorem1_reaching_bound_s')


class _SpecLoader(yaml.SafeLoader):
    """YAML 1.1 reads ``1e-3`` (no dot) as a string; a study spec reads it as the number."""


_SpecLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float', re.compile(r'^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$'),
    list('-+0123456789'))  # type: ignore[no-untyped-call]


@dataclass(frozen=True)
class Study:
    """A validated, expanded study spec."""

    name: str
    description: str
    base: str
    base_path: Path
    duration: float | None
    seed: int
    combine: str
    metrics: tuple[str, ...]
    fixed: Mapping[str, Any]
    vary: Mapping[str, Any]
    factors: tuple[Factor, ...]
    runs: tuple[Run, ...]
    base_gains: Gains
    source: Path | None = None

    @property
    def input_columns(self) -> tuple[str, ...]:
        return tuple(column for factor in self.factors for column in factor.columns)

    @property
    def columns(self) -> tuple[str, ...]:
        """The header of ``results.csv``."""
        return ('run', 'id', *self.input_columns, *DERIVED_COLUMNS, *self.metrics, 'status',
                'error_time_s', 'error')

    def resolved(self) -> dict[str, Any]:
        """The spec with its defaults filled in and every factor's values made explicit."""
        return {
            'study': self.name, 'description': self.description, 'base': self.base,
            'base_file': str(self.base_path), 'duration': self.duration, 'seed': self.seed,
            'combine': self.combine, 'metrics': list(self.metrics), 'set': dict(self.fixed),
            'vary': plain(self.vary, 'vary'),
            'resolved': {'runs': len(self.runs),
                         'factors': {f.name: f.resolved for f in self.factors}},
        }



def metric_names() -> tuple[str, ...]:
    """Every flattened metric name of :func:`fftsm_tools.analysis.metrics.compute_metrics`."""
    from fftsm_tools.analysis.metrics import compute_metrics

    t = np.array([0.0, 1.0])
    zeros = np.zeros((2, _N_JOINTS))
    quat = np.array([[0.0, 0.0, 0.0, 1.0]] * 2)
    sample = compute_metrics(t, zeros, zeros, zeros, base_quat_xyzw=quat,
                             effort_limit=np.ones(_N_JOINTS), missed_steps=0)
    return tuple(flatten_metrics(sample))



# -- the spec ----------------------------------------------------------------------------------

def _conflicts(paths: Sequence[tuple[str, tuple[str | int, ...]]]) -> None:
    """Refuse two sources setting the same value (one path equal to or inside another)."""
    for (name_a, a), (name_b, b) in itertools.combinations(paths, 2):
        if a[:len(b)] == b or b[:len(a)] == a:
            detail = '' if a == b else f' ({show_path(a)!r} vs {show_path(b)!r})'
            raise SweepError(f'{name_a} and {name_b} both set {show_path(min(a, b, key=len))}'
                             f'{detail}; keep one of them')


def load_study(path: str | Path) -> Study:
    """Read and validate a study spec file (the base scenario path is relative to it)."""
    path = Path(path)
    try:  # (the words of a scenario file that cannot be read or is not UTF-8)
        text = read_text(path)
    except InterfaceError as err:
        raise SweepError(str(err)) from err
    try:
        doc = yaml.load(text, Loader=_SpecLoader)
    except yaml.YAMLError as err:
        raise SweepError(f'{path}: cannot read the study spec: {err}') from err
    return parse_study(doc, path)


def _base_document(base: Any, source: Path | None) -> tuple[Path, dict[str, Any]]:
    from fftsm_msgs_py.scenario_files import read_scenario

    if not isinstance(base, str) or not base:
        raise SweepError(f'base: expected a scenario name (config/scenarios) or a YAML path, '
                         f'got {base!r}')
    candidate: str | Path = base
    if source is not None and (base.endswith(('.yaml', '.yml')) or '/' in base):
        candidate = source.parent / base
    try:
        base_path, doc = read_scenario(candidate)
    except InterfaceError as err:
        raise SweepError(f'base: {err}') from err
    if not isinstance(doc, dict):
        raise SweepError(f'base: {base_path} is not a scenario mapping')
    return base_path.resolve(), doc


def parse_study(doc: Any, source: Path | None = None) -> Study:
    """Validate a study spec mapping and expand it into runs.

    Every run's scenario is built with :func:`~fftsm_tools.scenario.parse_scenario` here,
    before anything runs.

    Raises:
        SweepError: unknown or missing keys, bad values, empty grids, wrong arity, unknown or
            conflicting key paths, a run whose scenario is invalid, duplicate runs.
    """
    from fftsm_controller.law.gains import load_gains_yaml
    from fftsm_msgs_py.scenario_files import config_dir

    where = f'{source}: ' if source is not None else ''
    try:
        return _parse_study(doc, source, load_gains_yaml(config_dir() / 'controller.yaml'))
    except SweepError as err:
        raise SweepError(f'{where}{err}') from err


def _parse_study(doc: Any, source: Path | None, base_gains: Gains) -> Study:
    if not isinstance(doc, Mapping):
        raise SweepError(f'expected a mapping at the top level, got {doc!r}')
    unknown = sorted(set(doc) - set(SPEC_KEYS))
    if unknown:
        raise SweepError(f'unknown key(s) {unknown}; expected {list(SPEC_KEYS)}')
    for key in ('study', 'base', 'vary'):
        if key not in doc:
            raise SweepError(f'{key}: required key missing')
    name = doc['study']
    if not isinstance(name, str) or not name.strip():
        raise SweepError(f'study: expected a non-empty name, got {name!r}')
    description = doc.get('description') or ''
    if not isinstance(description, str):
        raise SweepError(f'description: expected text, got {description!r}')
    base_path, base_doc = _base_document(doc['base'], source)
    try:  # the base scenario's robot: its joint count sizes the initial-error directions
        from fftsm_sim.errors import SimError
        from fftsm_sim.robot import parse_robot

        n = parse_robot(base_doc.get('robot'), None if base_path is None else base_path.parent).n
    except SimError as err:
        raise SweepError(f'base: {err}') from err
    duration = None
    if doc.get('duration') is not None:
        duration = number(doc['duration'], 'duration')
        if duration <= 0.0:
            raise SweepError(f'duration: expected a number > 0 s, got {doc["duration"]!r}')
    seed = doc.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f'seed: expected an integer >= 0, got {seed!r}')
    default_samples = None if doc.get('samples') is None else count(doc['samples'], 'samples')
    combine = doc.get('combine', 'product')
    if combine not in _COMBINE:
        raise SweepError(f'combine: expected one of {list(_COMBINE)}, got {combine!r}')
    metrics = _parse_metrics(doc.get('metrics'))
    fixed_spec = doc.get('set') or {}
    if not isinstance(fixed_spec, Mapping):
        raise SweepError(f'set: expected a mapping of key path -> value, got {fixed_spec!r}')
    fixed = {str(k): plain(v, f'set.{k}') for k, v in fixed_spec.items()}
    vary = doc['vary']
    if not isinstance(vary, Mapping) or not vary:
        raise SweepError(f'vary: expected a non-empty mapping of factors, got {vary!r}')

    factors: list[Factor] = []
    about = 'q0'
    paths: list[tuple[str, tuple[str | int, ...]]] = []
    if duration is not None:
        paths.append(('duration', ('duration',)))
    paths += [(f'set.{k}', parse_key_path(k, f'set.{k}')) for k in fixed]
    for key, spec in vary.items():
        key = str(key)
        if key == INITIAL_ERROR:
            factor, about = initial_error_factor(spec, f'vary.{key}', seed, default_samples,
                                                  n)
        else:
            factor = key_path_factor(key, spec, seed, default_samples)
        factors.append(factor)
        paths.append((f'vary.{key}', factor.levels[0].overrides[0][0]))
    _conflicts(paths)

    if combine == 'zip':
        counts = {f.name: len(f.levels) for f in factors}
        if len(set(counts.values())) > 1:
            raise SweepError(f'combine: zip needs factors with equal numbers of values, got '
                             f'{counts}')
        combos: Iterable[tuple[Level, ...]] = zip(*(f.levels for f in factors), strict=True)
        total = len(factors[0].levels)
    else:
        combos = itertools.product(*(f.levels for f in factors))
        total = math.prod(len(f.levels) for f in factors)
    if total > MAX_RUNS:
        raise SweepError(f'vary: {total} runs exceed the limit of {MAX_RUNS}; use zip or fewer '
                         'values')

    base = copy.deepcopy(base_doc)
    if duration is not None:
        base['duration'] = duration
    for key, value in fixed.items():
        set_path(base, parse_key_path(key, f'set.{key}'), value, f'set.{key}')
    builder = RunBuilder(base, base_gains, about, factors, base_path)
    builder.check('set', ())
    runs = [builder.build(i, combo) for i, combo in enumerate(combos)]
    seen: dict[str, int] = {}
    for run in runs:
        if run.run_id in seen:
            raise SweepError(f'vary: runs {seen[run.run_id]} and {run.index} have identical '
                             f'inputs ({dict(runs[seen[run.run_id]].inputs)} and '
                             f'{dict(run.inputs)}); remove the duplicate value')
        seen[run.run_id] = run.index
    return Study(name, description, str(doc['base']), base_path, duration, seed, str(combine),
                 metrics, fixed, dict(vary), tuple(factors), tuple(runs), base_gains, source)


def _parse_metrics(spec: Any) -> tuple[str, ...]:
    known = metric_names()
    if spec is None:
        return known
    if not isinstance(spec, list) or not spec:
        raise SweepError(f'metrics: expected a non-empty list of metric names, got {spec!r}')
    for i, name in enumerate(spec):
        if name not in known:
            raise SweepError(f'metrics[{i}]: unknown metric {name!r}; known: {", ".join(known)}')
    if len(set(spec)) != len(spec):
        raise SweepError(f'metrics: duplicate names in {spec!r}')
    return tuple(str(name) for name in spec)
