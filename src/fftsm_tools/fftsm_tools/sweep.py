r"""Studies at scale: Monte Carlo runs and gain sweeps over the headless closed loop.

A study spec (YAML, ``docs/sweeps.md``) names a base scenario and what varies: grids,
log-spaced decades and seeded random draws over key paths of the scenario document
(``plant.uncertainty.mass_scale``, ``controller.gains.k_a``, ``duration``, ...) and over the
initial position error (a magnitude times a direction, added to the base ``q0`` or to the
reference ``q_d(0)``). :func:`load_study` expands it into runs and validates every run's
scenario with :func:`fftsm_tools.scenario.parse_scenario` before anything runs; a bad spec
raises :class:`SweepError` naming the key path and the offending value.

:func:`run_study` runs the pending runs headless (in process, in local worker processes, or
on an existing Dask distributed cluster), keeps one ``DIR/runs/<id>.json`` per completed run
(``id``: a stable hash of the run's inputs, so a second invocation recomputes nothing) and
rebuilds ``DIR/results.csv``, ``DIR/summary.json``, ``DIR/spec.yaml`` and the plots from them.

Each run also carries the fixed-time bounds of Theorem 1 (eq. (6)) for its gains. On the
sliding surface ``s = 0`` each joint follows eq. (3) with

.. math::

    k_1 = k_a,\; k_2 = k_b,\; \alpha = 2\alpha_1,\; \beta = 2\beta_1 - 1,\;
    (s_1, s_2, s_3) = (s_m, s_n, s_r),

(the surface exponents of eqs. (8)-(9), ``1 + 2 alpha1`` and ``2 beta1 - 1``, ``4 beta1 - 3``,
are eq. (3)'s ``1 + alpha`` and ``beta``, ``2 beta - 1``), and the nominal reaching law
eq. (22) is eq. (3) in ``s`` with ``(gamma1, gamma2, 2 alpha2, 2 beta2 - 1, ss_m, ss_n,
ss_r)`` plus the extra ``-gamma3 s``. What these bound, and what not: ``docs/sweeps.md``.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import re
import statistics
import sys
import time
import warnings
import zlib
from collections.abc import Generator, Iterable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from fftsm_tools.errors import ToolsError
from fftsm_tools.metrics import flatten_metrics

if TYPE_CHECKING:
    from fftsm_controller.law.gains import Gains
    from fftsm_tools.scenario import Scenario

__all__ = [
    'INITIAL_ERROR', 'SPEC_KEYS', 'Factor', 'Level', 'Run', 'RunTask', 'Study', 'StudyOutcome',
    'SweepError', 'execute_run', 'flatten_metrics', 'load_study', 'metric_names', 'parse_study',
    'read_results', 'run_id', 'run_study', 'summarize', 'table_rows', 'theorem1_bounds',
    'write_results',
]

SPEC_KEYS = ('study', 'description', 'base', 'duration', 'seed', 'samples', 'set', 'vary',
             'combine', 'metrics')
#: The factor that varies the initial position error (not a key path).
INITIAL_ERROR = 'initial_error'
_INITIAL_ERROR_KEYS = ('magnitude', 'direction', 'samples', 'about')
_Q0_PATH: tuple[str | int, ...] = ('plant', 'initial_state', 'q')
_GRID_FORMS = ('grid', 'linspace', 'logspace')
_RANDOM_FORMS = ('uniform', 'loguniform', 'normal')
_COMBINE = ('product', 'zip')
_N_JOINTS = 7  # (only to name the metrics: their names do not depend on it)
#: Format of the run files and of the hashed inputs; bump it to invalidate every stored run.
RUN_FORMAT = 1
MAX_RUNS = 100_000

RESULTS_CSV = 'results.csv'
SPEC_YAML = 'spec.yaml'
SUMMARY_JSON = 'summary.json'
RUNS_DIR = 'runs'
#: Table columns derived from each run's inputs (after the factor columns).
DERIVED_COLUMNS = ('e1_0_norm_rad', 'theorem1_sliding_bound_s', 'theorem1_reaching_bound_s')
_ERROR_CELL_CHARS = 300

_SEGMENT = re.compile(r'([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$')


class SweepError(ToolsError):
    """A study spec that cannot run: the message names the key path and the offending value."""


class _SpecLoader(yaml.SafeLoader):
    """YAML 1.1 reads ``1e-3`` (no dot) as a string; a study spec reads it as the number."""


_SpecLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float', re.compile(r'^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$'),
    list('-+0123456789'))  # type: ignore[no-untyped-call]


# -- records -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Level:
    """One value of one factor: the key-path overrides it makes and the table cells it adds.

    ``offset`` is the initial position error (rad, 7 joints) of an ``initial_error`` level.
    """

    overrides: tuple[tuple[tuple[str | int, ...], Any], ...]
    columns: tuple[tuple[str, Any], ...]
    offset: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Factor:
    """One entry of ``vary``: its name, its levels and their explicit values for spec.yaml."""

    name: str
    levels: tuple[Level, ...]
    resolved: Any

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.levels[0].columns)


@dataclass(frozen=True)
class Run:
    """One run of a study: its inputs (table cells), its scenario document and derived data."""

    index: int
    run_id: str
    inputs: Mapping[str, Any]
    document: Mapping[str, Any]
    e1_0_norm: float  #: ||q0 - q_d(0)|| (rad)
    sliding_bound: float | None  #: Theorem 1 bound of the surface, s
    reaching_bound: float | None  #: Theorem 1 bound of the nominal reaching law, s


@dataclass(frozen=True)
class RunTask:
    """What a worker needs to compute one run (picklable; no file access beyond packages)."""

    run_id: str
    document: Mapping[str, Any]
    source: str | None
    base_gains: Gains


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
            'vary': _plain(self.vary, 'vary'),
            'resolved': {'runs': len(self.runs),
                         'factors': {f.name: f.resolved for f in self.factors}},
        }


@dataclass
class StudyOutcome:
    """What :func:`run_study` did: runs in the study, computed now, reused from ``runs/``."""

    out: Path
    runs: int
    executed: int
    reused: int
    ok: int
    failed: int
    wall_s: float
    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)


# -- small helpers -----------------------------------------------------------------------------

def _plain(value: Any, where: str) -> Any:
    """``value`` as JSON-native data (dict, list, str, int, float, bool, None)."""
    if value is None or isinstance(value, bool | str | int):
        return value
    if isinstance(value, float | np.floating):
        return float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return _plain(value.tolist(), where)
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f'{where}.{k}') for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v, f'{where}[{i}]') for i, v in enumerate(value)]
    raise SweepError(f'{where}: expected numbers, strings, lists or mappings, got {value!r}')


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SweepError(f'{where}: expected a finite number, got {value!r}')
    return float(value)


def _count(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SweepError(f'{where}: expected an integer >= 1, got {value!r}')
    return value


def _numbers(value: Any, arity: int, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != arity:
        raise SweepError(f'{where}: expected a list of {arity} numbers, got {value!r}')
    return [_number(v, f'{where}[{i}]') for i, v in enumerate(value)]


def parse_key_path(path: str, where: str) -> tuple[str | int, ...]:
    """``'plant.initial_state.q[2]'`` -> ``('plant', 'initial_state', 'q', 2)``."""
    segments: list[str | int] = []
    for part in path.split('.'):
        match = _SEGMENT.match(part)
        if match is None:
            raise SweepError(f'{where}: {path!r} is not a key path (names joined by dots, '
                             'optionally indexed like q[2])')
        segments.append(match.group(1))
        segments.extend(int(i) for i in re.findall(r'\[(\d+)\]', match.group(2)))
    return tuple(segments)


def _set_path(doc: dict[str, Any], path: tuple[str | int, ...], value: Any, where: str) -> None:
    """Set ``doc[path] = value`` in place, creating missing mappings along the way."""
    node: Any = doc
    for depth, key in enumerate(path):
        last = depth == len(path) - 1
        shown = _show_path(path[:depth + 1])
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise SweepError(f'{where}: {shown} does not exist (the base value is '
                                 f'{node!r})')
        elif not isinstance(node, dict):
            raise SweepError(f'{where}: cannot set {shown}: {_show_path(path[:depth])} is '
                             f'{node!r}, not a mapping')
        if last:
            node[key] = copy.deepcopy(value)
            return
        child = node[key] if isinstance(key, int) else node.get(key)
        if child is None and isinstance(key, str):
            child = {}
            node[key] = child
        node = child


def _show_path(path: Sequence[str | int]) -> str:
    text = ''
    for key in path:
        text += f'[{key}]' if isinstance(key, int) else (f'.{key}' if text else key)
    return text


def _rng(seed: int, name: str) -> np.random.Generator:
    """The generator of one factor: seeded by the study seed and the factor's name, so adding
    or reordering factors leaves the other factors' draws unchanged."""
    return np.random.default_rng([seed, zlib.crc32(name.encode('utf-8'))])


def metric_names() -> tuple[str, ...]:
    """Every flattened metric name of :func:`fftsm_tools.metrics.compute_metrics`."""
    from fftsm_tools.metrics import compute_metrics

    t = np.array([0.0, 1.0])
    zeros = np.zeros((2, _N_JOINTS))
    quat = np.array([[0.0, 0.0, 0.0, 1.0]] * 2)
    sample = compute_metrics(t, zeros, zeros, zeros, base_quat_xyzw=quat,
                             effort_limit=np.ones(_N_JOINTS), missed_steps=0)
    return tuple(flatten_metrics(sample))


def theorem1_bounds(gains: Gains) -> tuple[float | None, float | None]:
    """Theorem 1 bounds (eq. (6), s) of the sliding surface and of the nominal reaching law.

    Surface (eqs. (7)-(9)) on ``s = 0``: eq. (3) with ``(k_a, k_b, 2 alpha1, 2 beta1 - 1, s_m,
    s_n, s_r)``. Reaching law (eq. (22)) with an exact model: eq. (3) in ``s`` with
    ``(gamma1, gamma2, 2 alpha2, 2 beta2 - 1, ss_m, ss_n, ss_r)`` (its ``gamma3 s`` term only
    speeds it up). ``None`` where the gains break Theorem 1's conditions.
    """
    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.fixed_time import ProposedSystem

    def bound(k1: float, k2: float, alpha: float, beta: float, s: tuple[float, float, float]
              ) -> float | None:
        try:
            return ProposedSystem(k1, k2, 2.0 * alpha, 2.0 * beta - 1.0, *s).bound()
        except LawError:
            return None

    g = gains
    return (bound(g.k_a, g.k_b, g.alpha1, g.beta1, (g.s_m, g.s_n, g.s_r)),
            bound(g.gamma1, g.gamma2, g.alpha2, g.beta2, (g.ss_m, g.ss_n, g.ss_r)))


# -- the spec ----------------------------------------------------------------------------------

def _values(spec: Any, where: str, rng: np.random.Generator, default_samples: int | None
            ) -> list[Any]:
    """The values of one factor: a list, ``{grid: [..]}``, ``{linspace|logspace: [a, b, n]}``
    or a random form ``{uniform|loguniform|normal: [p1, p2], samples: n}``."""
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f'{where}: expected a non-empty list of values, got {spec!r}')
        spec = {'grid': spec}
    if not isinstance(spec, Mapping):
        raise SweepError(f'{where}: expected a list of values or a mapping with one of '
                         f'{list(_GRID_FORMS + _RANDOM_FORMS)}, got {spec!r} (a single value '
                         'for every run goes under set:)')
    forms = [key for key in spec if key in _GRID_FORMS + _RANDOM_FORMS]
    unknown = sorted(set(spec) - set(_GRID_FORMS + _RANDOM_FORMS) - {'samples'})
    if unknown:
        raise SweepError(f'{where}: unknown key(s) {unknown}; expected one of '
                         f'{list(_GRID_FORMS + _RANDOM_FORMS)} (and samples with a random form)')
    if len(forms) != 1:
        raise SweepError(f'{where}: expected exactly one of {list(_GRID_FORMS + _RANDOM_FORMS)},'
                         f' got {forms or dict(spec)!r}')
    form = forms[0]
    arg = spec[form]
    at = f'{where}.{form}'
    if form not in _RANDOM_FORMS and 'samples' in spec:
        raise SweepError(f'{where}.samples: only random forms {list(_RANDOM_FORMS)} take '
                         f'samples, got samples={spec["samples"]!r} with {form}')
    if form == 'grid':
        if not isinstance(arg, list) or not arg:
            raise SweepError(f'{at}: expected a non-empty list of values, got {arg!r}')
        return [_plain(v, f'{at}[{i}]') for i, v in enumerate(arg)]
    if form in ('linspace', 'logspace'):
        if not isinstance(arg, list) or len(arg) != 3:
            raise SweepError(f'{at}: expected [start, stop, num], got {arg!r}')
        start, stop = (_number(v, f'{at}[{i}]') for i, v in enumerate(arg[:2]))
        num = _count(arg[2], f'{at}[2]')
        if form == 'logspace' and max(start, stop) > 300:
            raise SweepError(f'{at}: exponents of 10 must be <= 300, got {arg!r}')
        grid = np.linspace(start, stop, num) if form == 'linspace' else \
            np.logspace(start, stop, num)
        return [float(v) for v in grid]
    if 'samples' in spec:
        samples = _count(spec['samples'], f'{where}.samples')
    elif default_samples is not None:
        samples = default_samples
    else:
        raise SweepError(f'{where}.samples: required for random draws ({form}); or give '
                         'samples: at the top level of the spec')
    p1, p2 = _numbers(arg, 2, at)
    if form == 'uniform':
        if not p1 < p2:
            raise SweepError(f'{at}: expected [low, high] with low < high, got {arg!r}')
        draws = rng.uniform(p1, p2, samples)
    elif form == 'loguniform':
        if not 0.0 < p1 < p2:
            raise SweepError(f'{at}: expected [low, high] with 0 < low < high, got {arg!r}')
        draws = np.exp(rng.uniform(math.log(p1), math.log(p2), samples))
    else:
        if not p2 > 0.0:
            raise SweepError(f'{at}: expected [mean, std] with std > 0, got {arg!r}')
        draws = rng.normal(p1, p2, samples)
    return [float(v) for v in draws]


def _initial_error_factor(spec: Any, where: str, seed: int, default_samples: int | None,
                          n: int = 7) -> tuple[Factor, str]:
    """Levels ``magnitude x direction``; returns the factor and its ``about`` anchor."""
    if not isinstance(spec, Mapping):
        raise SweepError(f'{where}: expected a mapping with keys {list(_INITIAL_ERROR_KEYS)}, '
                         f'got {spec!r}')
    unknown = sorted(set(spec) - set(_INITIAL_ERROR_KEYS))
    if unknown:
        raise SweepError(f'{where}: unknown key(s) {unknown}; expected '
                         f'{list(_INITIAL_ERROR_KEYS)}')
    if 'magnitude' not in spec:
        raise SweepError(f'{where}.magnitude: required (the norm of the offset, rad)')
    rng = _rng(seed, INITIAL_ERROR)
    magnitudes = _values(spec['magnitude'], f'{where}.magnitude', rng, default_samples)
    for i, m in enumerate(magnitudes):
        if _number(m, f'{where}.magnitude[{i}]') < 0.0:
            raise SweepError(f'{where}.magnitude[{i}]: expected a magnitude >= 0 rad, got {m!r}')
    about = spec.get('about', 'q0')
    if about not in ('q0', 'reference'):
        raise SweepError(f"{where}.about: expected 'q0' (added to the base q0) or 'reference' "
                         f'(added to q_d(0)), got {about!r}')
    direction = spec.get('direction', 'random')
    if direction != 'random' and 'samples' in spec:
        raise SweepError(f'{where}.samples: only direction: random takes samples, got '
                         f'samples={spec["samples"]!r} with direction={direction!r}')
    if direction == 'random':
        samples = _count(spec.get('samples', default_samples or 1), f'{where}.samples')
        u = rng.standard_normal((samples, n))
        labels = [f'random[{j}]' for j in range(samples)]
    elif direction == 'each_joint':
        u = np.eye(n)
        labels = [f'joint_{j + 1}' for j in range(n)]
    else:
        rows = direction if isinstance(direction, list) and direction and \
            all(isinstance(r, list) for r in direction) else [direction]
        u = np.array([_numbers(r, n, f'{where}.direction') for r in rows])
        labels = [f'given[{j}]' for j in range(len(rows))]
    norms = np.linalg.norm(u, axis=1)
    if not np.all(norms > 0.0):
        raise SweepError(f'{where}.direction: a direction must not be all zeros, got '
                         f'{direction!r}')
    u = u / norms[:, None]
    levels = tuple(
        Level(((_Q0_PATH, None),),
              ((f'{INITIAL_ERROR}.magnitude', float(m)), (f'{INITIAL_ERROR}.direction', label)),
              tuple(float(x) for x in float(m) * d))
        for m in magnitudes for d, label in zip(u, labels, strict=True))
    resolved = {'magnitude': magnitudes, 'direction': u.tolist(), 'labels': labels,
                'about': about}
    return Factor(INITIAL_ERROR, levels, resolved), str(about)


def _key_path_factor(name: str, spec: Any, seed: int, default_samples: int | None) -> Factor:
    where = f'vary.{name}'
    path = parse_key_path(name, where)
    values = _values(spec, where, _rng(seed, name), default_samples)
    levels = tuple(Level(((path, v),), ((name, v),)) for v in values)
    return Factor(name, levels, values)


def _conflicts(paths: Sequence[tuple[str, tuple[str | int, ...]]]) -> None:
    """Refuse two sources setting the same value (one path equal to or inside another)."""
    for (name_a, a), (name_b, b) in itertools.combinations(paths, 2):
        if a[:len(b)] == b or b[:len(a)] == a:
            detail = '' if a == b else f' ({_show_path(a)!r} vs {_show_path(b)!r})'
            raise SweepError(f'{name_a} and {name_b} both set {_show_path(min(a, b, key=len))}'
                             f'{detail}; keep one of them')


def load_study(path: str | Path) -> Study:
    """Read and validate a study spec file (the base scenario path is relative to it)."""
    path = Path(path)
    try:
        doc = yaml.load(path.read_text(encoding='utf-8'), Loader=_SpecLoader)
    except (OSError, yaml.YAMLError) as err:
        raise SweepError(f'{path}: cannot read the study spec: {err}') from err
    return parse_study(doc, path)


def _base_document(base: Any, source: Path | None) -> tuple[Path, dict[str, Any]]:
    from fftsm_msgs_py.errors import InterfaceError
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
        duration = _number(doc['duration'], 'duration')
        if duration <= 0.0:
            raise SweepError(f'duration: expected a number > 0 s, got {doc["duration"]!r}')
    seed = doc.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f'seed: expected an integer >= 0, got {seed!r}')
    default_samples = None if doc.get('samples') is None else _count(doc['samples'], 'samples')
    combine = doc.get('combine', 'product')
    if combine not in _COMBINE:
        raise SweepError(f'combine: expected one of {list(_COMBINE)}, got {combine!r}')
    metrics = _parse_metrics(doc.get('metrics'))
    fixed_spec = doc.get('set') or {}
    if not isinstance(fixed_spec, Mapping):
        raise SweepError(f'set: expected a mapping of key path -> value, got {fixed_spec!r}')
    fixed = {str(k): _plain(v, f'set.{k}') for k, v in fixed_spec.items()}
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
            factor, about = _initial_error_factor(spec, f'vary.{key}', seed, default_samples,
                                                  n)
        else:
            factor = _key_path_factor(key, spec, seed, default_samples)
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
        _set_path(base, parse_key_path(key, f'set.{key}'), value, f'set.{key}')
    builder = _RunBuilder(base, base_gains, about, factors, base_path)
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


class _RunBuilder:
    """Builds (and validates) the scenario document of each run from the base and the levels."""

    def __init__(self, base: dict[str, Any], base_gains: Gains, about: str,
                 factors: Sequence[Factor], source: Path | None) -> None:
        self.base = base
        self.source = source  # the base scenario's file: its robot.urdf is relative to it
        self.base_gains = base_gains
        self.about = about
        self.names = {id(level): f.name for f in factors for level in f.levels}

    def _parse(self, doc: Mapping[str, Any]) -> Scenario:
        from fftsm_tools.scenario import ScenarioError, parse_scenario

        try:
            return parse_scenario(doc, self.source, self.base_gains)
        except ScenarioError as err:
            raise _InvalidRunError(str(err)) from err

    def document(self, levels: Sequence[Level]) -> tuple[dict[str, Any], Scenario]:
        doc = copy.deepcopy(self.base)
        offset = None
        for level in levels:
            name = f'vary.{self.names[id(level)]}'
            if level.offset is not None:
                offset = level.offset
                continue
            for path, value in level.overrides:
                _set_path(doc, path, value, name)
        scenario = self._parse(doc)
        if offset is not None:
            anchor = scenario.plant.q0 if self.about == 'q0' else \
                scenario.controller.trajectory(scenario.robot.n).sample(0.0).q_d
            q0 = [float(x) for x in np.asarray(anchor) + np.asarray(offset)]
            _set_path(doc, _Q0_PATH, q0, f'vary.{INITIAL_ERROR}')
            scenario = self._parse(doc)
        return doc, scenario

    def check(self, name: str, levels: Sequence[Level]) -> Scenario:
        try:
            return self.document(levels)[1]
        except _InvalidRunError as err:
            shown = ', '.join(f'{k}={v!r}' for level in levels for k, v in level.columns)
            raise SweepError(f'{name}: {shown + ": " if shown else ""}not a valid scenario: '
                             f'{err}') from err

    def build(self, index: int, levels: Sequence[Level]) -> Run:
        try:
            doc, scenario = self.document(levels)
        except _InvalidRunError as err:
            for level in levels:  # blame the first value that is invalid on its own
                self.check(f'vary.{self.names[id(level)]}', (level,))
            inputs = {k: v for level in levels for k, v in level.columns}
            raise SweepError(f'vary: run {index} ({inputs}) is not a valid scenario: {err}'
                             ) from err
        q_d0 = scenario.controller.trajectory(scenario.robot.n).sample(0.0).q_d
        e1_0 = float(np.linalg.norm(scenario.plant.q0 - q_d0))
        sliding, reaching = theorem1_bounds(scenario.controller.gains)
        inputs = {k: v for level in levels for k, v in level.columns}
        return Run(index, run_id(doc, self.base_gains), inputs, doc, e1_0, sliding, reaching)


class _InvalidRunError(Exception):
    """A run document that parse_scenario refuses (internal: becomes a SweepError)."""


def run_id(document: Mapping[str, Any], base_gains: Gains) -> str:
    """A stable hash (16 hex digits) of everything a run computes from: the scenario document
    (its name and description excepted) and the base gains of ``config/controller.yaml``."""
    physics = {k: v for k, v in document.items() if k not in ('name', 'description')}
    payload = {'format': RUN_FORMAT, 'scenario': _plain(physics, 'scenario'),
               'base_gains': _plain(base_gains.as_dict(), 'base_gains')}
    try:
        text = json.dumps(payload, sort_keys=True, separators=(',', ':'), allow_nan=False)
    except ValueError as err:
        raise SweepError(f'vary: a run has a non-finite input: {err}') from err
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


# -- executing runs ----------------------------------------------------------------------------

def execute_run(task: RunTask) -> dict[str, Any]:
    """Compute one run headless (runs in a worker). Any failure of the run is returned as an
    ``error`` record, never raised: one bad run must not stop a study."""
    from fftsm_tools.headless import run_headless
    from fftsm_tools.scenario import parse_scenario

    start = time.perf_counter()
    metrics: dict[str, Any] = {}
    error = None
    error_time = None
    reached = [0]  # index of the latest state: the plant has made that many steps

    def on_step(k: int) -> None:
        reached[0] = k + 1

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        scenario = None
        try:
            source = None if task.source is None else Path(task.source)
            scenario = parse_scenario(task.document, source, task.base_gains)
            result = run_headless(scenario, on_step=on_step)
            metrics = {name: None if isinstance(value, float) and not math.isfinite(value)
                       else value for name, value in flatten_metrics(result.metrics).items()}
        except Exception as err:  # recorded with the run, by design
            error = f'{type(err).__name__}: {err}'
            error_time = None if scenario is None else round(reached[0] * scenario.dt, 9)
    notes = list(dict.fromkeys(f'{w.category.__name__}: {w.message}' for w in caught))
    return {'id': task.run_id, 'status': 'ok' if error is None else 'error', 'error': error,
            'error_time_s': error_time, 'metrics': metrics,
            'wall_s': time.perf_counter() - start, 'warnings': notes[:5]}


_Records = Generator[dict[str, Any], None, None]


def _lost(task: RunTask, err: BaseException) -> dict[str, Any]:
    """The record of a run whose worker failed (not stored: the next invocation retries it)."""
    return {'id': task.run_id, 'status': 'error', 'lost': True, 'metrics': {},
            'error': f'not computed: the worker failed ({type(err).__name__}: {err})'}


def _in_process(tasks: Sequence[RunTask]) -> _Records:
    for task in tasks:
        yield execute_run(task)


def _pool_context() -> multiprocessing.context.BaseContext:
    """forkserver where available (workers fork from a server that imported the heavy modules
    once), else spawn; never plain fork from a process that may hold threads."""
    if 'forkserver' in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context('forkserver')
        context.set_forkserver_preload(['fftsm_tools.sweep', 'fftsm_tools.headless',
                                        'fftsm_sim.core', 'fftsm_controller.nominal'])
        return context
    return multiprocessing.get_context('spawn')


def _in_pool(tasks: Sequence[RunTask], workers: int) -> _Records:
    with ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context()) as pool:
        futures: dict[Future[dict[str, Any]], RunTask] = {
            pool.submit(execute_run, task): task for task in tasks}
        try:
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as err:  # a dead worker, not a bad run
                    yield _lost(futures[future], err)
        finally:
            for future in futures:
                future.cancel()


def _on_dask(tasks: Sequence[RunTask], address: str) -> _Records:
    import distributed

    try:
        client = distributed.Client(  # type: ignore[no-untyped-call]
            address, timeout='10s', set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise SweepError(f'--dask {address!r}: cannot connect to the scheduler: {err}') from err
    try:
        futures = client.map(execute_run, list(tasks), key=[f'fftsm-run-{t.run_id}'
                                                               for t in tasks], pure=False)
        by_key = {future.key: task for future, task in zip(futures, tasks, strict=True)}
        try:
            done = distributed.as_completed(  # type: ignore[no-untyped-call]
                futures, loop=client.loop)
            for future in done:
                try:
                    yield future.result()
                except Exception as err:  # a lost worker, not a bad run
                    yield _lost(by_key[future.key], err)
        finally:
            client.cancel(futures)  # type: ignore[no-untyped-call]
    finally:
        client.close()  # type: ignore[no-untyped-call]


# -- the study ---------------------------------------------------------------------------------

def _write_json(path: Path, data: Any) -> None:
    """Write atomically: a reader sees the old file or the whole new one, never half."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + '\n', encoding='utf-8')
    os.replace(tmp, path)


def _read_record(path: Path, expected_id: str) -> dict[str, Any] | None:
    try:
        record = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get('id') != expected_id or \
            record.get('format') != RUN_FORMAT or record.get('status') not in ('ok', 'error'):
        return None
    return record


def _check_study_dir(out: Path, name: str) -> None:
    """``out`` is new, empty, or this study's own directory (a resume); else SweepError: a
    directory that holds another study, or files no study wrote, would mix with the results.
    """
    if out.exists() and not out.is_dir():
        raise SweepError(f'--out {str(out)!r} is a file, not a directory')
    if not out.is_dir() or not any(out.iterdir()):
        return
    try:
        existing = yaml.safe_load((out / SPEC_YAML).read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError, UnicodeDecodeError):
        existing = None
    owner = existing.get('study') if isinstance(existing, dict) else None
    if owner is None:
        raise SweepError(f'--out {str(out)!r} is not empty and holds no study ({SPEC_YAML} '
                         'is missing): choose a new or empty directory')
    if owner != name:
        raise SweepError(f'--out {str(out)!r} holds the study {owner!r}, not {name!r}: resume '
                         'it with its own spec, or choose another directory')


def run_study(study: Study, out: Path, *, workers: int = 1, dask_address: str | None = None,
              progress: bool = True, retry_errors: bool = False, plots: bool = True
              ) -> StudyOutcome:
    """Run the study's pending runs and write ``out/``: results.csv, runs/<id>.json,
    spec.yaml, summary.json and the plots.

    A run is pending unless ``out/runs/<id>.json`` holds its result (``retry_errors``: also
    recompute runs stored with status error). ``workers`` 1 runs in this process, N > 1 in N
    local worker processes; ``dask_address`` sends the runs to that Dask scheduler instead.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f'--workers: expected an integer >= 1, got {workers!r}')
    start = time.perf_counter()
    runs_dir = out / RUNS_DIR
    _check_study_dir(out, study.name)
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SweepError(f'--out {str(out)!r}: cannot create the study directory: {err}'
                         ) from err
    (out / SPEC_YAML).write_text(yaml.safe_dump(study.resolved(), sort_keys=False),
                                 encoding='utf-8')
    records: dict[str, dict[str, Any]] = {}
    for run in study.runs:
        record = _read_record(runs_dir / f'{run.run_id}.json', run.run_id)
        if record is not None and not (retry_errors and record['status'] == 'error'):
            records[run.run_id] = record
    by_id = {run.run_id: run for run in study.runs}
    source = str(study.base_path)  # (the base scenario's robot.urdf is relative to it)
    tasks = [RunTask(run.run_id, run.document, source, study.base_gains)
             for run in study.runs if run.run_id not in records]
    reused = len(study.runs) - len(tasks)
    if dask_address is not None:
        results = _on_dask(tasks, dask_address) if tasks else _in_process(())
    elif workers > 1 and len(tasks) > 1:
        results = _in_pool(tasks, min(workers, len(tasks)))
    else:
        results = _in_process(tasks)
    bar = None
    if progress and tasks:
        from tqdm import tqdm  # type: ignore[import-untyped]

        bar = tqdm(total=len(tasks), desc=study.name, unit='run', file=sys.stderr,
                   mininterval=0.5)
    executed = 0
    try:
        with contextlib.closing(results):
            for record in results:
                run = by_id[record['id']]
                if not record.get('lost'):
                    stored = {'format': RUN_FORMAT, **record, 'study': study.name,
                              'inputs': dict(run.inputs), 'scenario': run.document}
                    _write_json(runs_dir / f'{run.run_id}.json', stored)
                    executed += 1
                records[run.run_id] = record
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    rows = table_rows(study, records)
    write_results(study, rows, out / RESULTS_CSV)
    wall = time.perf_counter() - start
    outcome = StudyOutcome(out, len(study.runs), executed, reused,
                           sum(row['status'] == 'ok' for row in rows),
                           sum(row['status'] != 'ok' for row in rows), wall, rows)
    outcome.summary = summarize(study, rows, outcome)
    if plots:
        from fftsm_tools.sweep_plots import plot_study

        outcome.summary['plots'] = [p.name for p in plot_study(study, rows, out)]
    _write_json(out / SUMMARY_JSON, outcome.summary)
    return outcome


def table_rows(study: Study, records: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per run in study order: inputs, derived inputs, every metric, status, error
    (a run with no record is an error row: not computed)."""
    names = metric_names()
    rows = []
    for run in study.runs:
        record = records.get(run.run_id)
        metrics = dict(record['metrics']) if record is not None else {}
        error = 'not computed' if record is None else record.get('error')
        row: dict[str, Any] = {'run': run.index, 'id': run.run_id, **run.inputs,
                               'e1_0_norm_rad': run.e1_0_norm,
                               'theorem1_sliding_bound_s': run.sliding_bound,
                               'theorem1_reaching_bound_s': run.reaching_bound}
        row.update({name: metrics.get(name) for name in names})
        row['status'] = 'ok' if record is not None and record['status'] == 'ok' else 'error'
        row['error_time_s'] = None if record is None else record.get('error_time_s')
        row['error'] = error
        rows.append(row)
    return rows


def _cell(value: Any, column: str) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int | float | str):
        text = repr(value) if isinstance(value, float) else str(value)
        if column == 'error':
            text = ' '.join(text.split())
            if len(text) > _ERROR_CELL_CHARS:
                text = text[:_ERROR_CELL_CHARS - 3] + '...'
        return text
    return json.dumps(value, separators=(',', ':'))


def write_results(study: Study, rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """``results.csv``: the study's columns, floats at full precision (``repr``)."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    with tmp.open('w', encoding='utf-8', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(study.columns)
        for row in rows:
            writer.writerow([_cell(row.get(column), column) for column in study.columns])
    os.replace(tmp, path)


def read_results(path: Path) -> list[dict[str, str]]:
    """``results.csv`` as a list of rows (column -> cell text)."""
    with path.open(encoding='utf-8', newline='') as stream:
        return list(csv.DictReader(stream))


def _stats(values: Sequence[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {'min': min(values), 'median': statistics.median(values), 'max': max(values)}


def _settled(rows: Iterable[Mapping[str, Any]], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r['status'] == 'ok' and r[key] is not None]


def summarize(study: Study, rows: Sequence[Mapping[str, Any]], outcome: StudyOutcome
              ) -> dict[str, Any]:
    """``summary.json``: counts, metric statistics over ok runs, settling time per factor
    value, the Theorem 1 bounds and how the measured settling times compare with them."""
    ok = [r for r in rows if r['status'] == 'ok']
    positions = 'settling_time_s.position'
    velocities = 'settling_time_s.velocity'
    metrics: dict[str, Any] = {}
    for name in study.metrics:
        values = [r[name] for r in ok if isinstance(r[name], int | float)
                  and not isinstance(r[name], bool)]
        metrics[name] = {'stats': _stats(values), 'missing': len(ok) - len(values)}
    by_factor: dict[str, Any] = {}
    for column in study.input_columns:
        groups: dict[str, list[Mapping[str, Any]]] = {}
        for row in rows:
            groups.setdefault(_cell(row[column], column), []).append(row)
        by_factor[column] = {
            value: {'runs': len(group), 'ok': sum(r['status'] == 'ok' for r in group),
                    'settled': len(_settled(group, positions)),
                    'settling_time_s.position': _stats(_settled(group, positions)),
                    'settling_time_s.velocity': _stats(_settled(group, velocities))}
            for value, group in groups.items()}
    sliding = sorted({r['theorem1_sliding_bound_s'] for r in rows
                      if r['theorem1_sliding_bound_s'] is not None})
    reaching = sorted({r['theorem1_reaching_bound_s'] for r in rows
                       if r['theorem1_reaching_bound_s'] is not None})
    worst = max(_settled(rows, positions), default=None)
    totals = [float(r['theorem1_sliding_bound_s']) + float(r['theorem1_reaching_bound_s'])
              for r in ok if r['theorem1_sliding_bound_s'] is not None
              and r['theorem1_reaching_bound_s'] is not None]
    errors: dict[str, int] = {}
    for row in rows:
        if row['status'] != 'ok':
            text = ' '.join(str(row['error']).split())
            first = re.split(r', got | for |array\(|\[', text)[0].strip()
            errors[first] = errors.get(first, 0) + 1
    e1_0 = [r['e1_0_norm_rad'] for r in rows]
    return {
        'study': study.name, 'base': study.base, 'runs': outcome.runs, 'ok': outcome.ok,
        'failed': outcome.failed, 'executed': outcome.executed, 'reused': outcome.reused,
        'wall_s': outcome.wall_s,
        'never_settled': {key: sum(r[key] is None for r in ok) for key in (positions,
                                                                           velocities)},
        'initial_error_norm_rad': {'min': min(e1_0), 'max': max(e1_0)},
        'metrics': metrics,
        'by_factor': by_factor,
        'theorem1': {
            'sliding_bound_s': sliding, 'reaching_bound_s': reaching,
            'max_settling_time_s.position': worst,
            'max_settling_over_sliding_plus_reaching': None if worst is None or not totals
            else worst / min(totals),
            'note': 'bounds of eq. (6) for the surface (k_a, k_b, 2 alpha1, 2 beta1 - 1) and '
                    'the nominal reaching law (gamma1, gamma2, 2 alpha2, 2 beta2 - 1), in '
                    'continuous time, to zero error; see docs/sweeps.md',
        },
        'errors': errors,
    }
