"""A study spec: parsed, validated and expanded into runs (docs/sweeps.md).

:func:`load_study` and :func:`parse_study` turn a spec's factors (grids, decades, seeded
draws over key paths of the scenario document, and the initial position error) into a
:class:`Study`; every run's scenario is validated before anything runs, and a bad spec raises
:class:`SweepError` naming the key path and the offending value.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.scenario_files import read_text
from fftsm_msgs_py.values import ValueChecks
from fftsm_tools.errors import ToolsError
from fftsm_tools.metrics import flatten_metrics

if TYPE_CHECKING:
    from fftsm_controller.law.gains import Gains
    from fftsm_tools.sweep.runs import Run

SPEC_KEYS = ('study', 'description', 'base', 'duration', 'seed', 'samples', 'set', 'vary',
             'combine', 'metrics')
#: The factor that varies the initial position error (not a key path).
INITIAL_ERROR = 'initial_error'
_INITIAL_ERROR_KEYS = ('magnitude', 'direction', 'samples', 'about')
Q0_PATH: tuple[str | int, ...] = ('plant', 'initial_state', 'q')
_GRID_FORMS = ('grid', 'linspace', 'logspace')
_RANDOM_FORMS = ('uniform', 'loguniform', 'normal')
_COMBINE = ('product', 'zip')
_N_JOINTS = 7  # (only to name the metrics: their names do not depend on it)
#: Format of the run files and of the hashed inputs; bump it to invalidate every stored run.
MAX_RUNS = 100_000

DERIVED_COLUMNS = ('e1_0_norm_rad', 'theorem1_sliding_bound_s', 'theorem1_reaching_bound_s')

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


# -- small helpers -----------------------------------------------------------------------------

def plain(value: Any, where: str) -> Any:
    """``value`` as JSON-native data (dict, list, str, int, float, bool, None)."""
    if value is None or isinstance(value, bool | str | int):
        return value
    if isinstance(value, float | np.floating):
        return float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return plain(value.tolist(), where)
    if isinstance(value, Mapping):
        return {str(k): plain(v, f'{where}.{k}') for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v, f'{where}[{i}]') for i, v in enumerate(value)]
    raise SweepError(f'{where}: expected numbers, strings, lists or mappings, got {value!r}')


_checks = ValueChecks(SweepError)  # (the value checks every parser shares)


def _number(value: Any, where: str) -> float:
    return _checks.as_float(value, where)


def _count(value: Any, where: str) -> int:
    return _checks.as_int(value, where, minimum=1, expect='an integer >= 1')


def _numbers(value: Any, arity: int, where: str) -> list[float]:
    return [float(x) for x in _checks.as_vector(value, where, arity,
                                                 expect=f'a list of {arity} numbers')]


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


def set_path(doc: dict[str, Any], path: tuple[str | int, ...], value: Any, where: str) -> None:
    """Set ``doc[path] = value`` in place, creating missing mappings along the way."""
    node: Any = doc
    for depth, key in enumerate(path):
        last = depth == len(path) - 1
        shown = show_path(path[:depth + 1])
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise SweepError(f'{where}: {shown} does not exist (the base value is '
                                 f'{node!r})')
        elif not isinstance(node, dict):
            raise SweepError(f'{where}: cannot set {shown}: {show_path(path[:depth])} is '
                             f'{node!r}, not a mapping')
        if last:
            node[key] = copy.deepcopy(value)
            return
        child = node[key] if isinstance(key, int) else node.get(key)
        if child is None and isinstance(key, str):
            child = {}
            node[key] = child
        node = child


def show_path(path: Sequence[str | int]) -> str:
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
        return [plain(v, f'{at}[{i}]') for i, v in enumerate(arg)]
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
        Level(((Q0_PATH, None),),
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
        set_path(base, parse_key_path(key, f'set.{key}'), value, f'set.{key}')
    from fftsm_tools.sweep.runs import RunBuilder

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
