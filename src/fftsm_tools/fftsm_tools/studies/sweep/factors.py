"""The factors of a study's ``vary:`` (docs/sweeps.md): each a list of levels, from a grid,
decades, seeded random draws over a key path of the scenario, or the initial position error
(magnitudes times directions). Every factor's draws are seeded by the study seed and the
factor's name, so adding or reordering factors leaves the other factors' draws unchanged.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fftsm_tools.studies.sweep.errors import SweepError
from fftsm_tools.studies.sweep.keypaths import parse_key_path
from fftsm_tools.studies.sweep.values import count, number, numbers, plain

#: The factor that varies the initial position error (not a key path).
INITIAL_ERROR = 'initial_error'
_INITIAL_ERROR_KEYS = ('magnitude', 'direction', 'samples', 'about')
Q0_PATH: tuple[str | int, ...] = ('plant', 'initial_state', 'q')
_GRID_FORMS = ('grid', 'linspace', 'logspace')
_RANDOM_FORMS = ('uniform', 'loguniform', 'normal')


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



def _rng(seed: int, name: str) -> np.random.Generator:
    """The generator of one factor: seeded by the study seed and the factor's name, so adding
    or reordering factors leaves the other factors' draws unchanged."""
    return np.random.default_rng([seed, zlib.crc32(name.encode('utf-8'))])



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
        start, stop = (number(v, f'{at}[{i}]') for i, v in enumerate(arg[:2]))
        num = count(arg[2], f'{at}[2]')
        if form == 'logspace' and max(start, stop) > 300:
            raise SweepError(f'{at}: exponents of 10 must be <= 300, got {arg!r}')
        grid = np.linspace(start, stop, num) if form == 'linspace' else \
            np.logspace(start, stop, num)
        return [float(v) for v in grid]
    if 'samples' in spec:
        samples = count(spec['samples'], f'{where}.samples')
    elif default_samples is not None:
        samples = default_samples
    else:
        raise SweepError(f'{where}.samples: required for random draws ({form}); or give '
                         'samples: at the top level of the spec')
    p1, p2 = numbers(arg, 2, at)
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


def initial_error_factor(spec: Any, where: str, seed: int, default_samples: int | None,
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
        if number(m, f'{where}.magnitude[{i}]') < 0.0:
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
        samples = count(spec.get('samples', default_samples or 1), f'{where}.samples')
        u = rng.standard_normal((samples, n))
        labels = [f'random[{j}]' for j in range(samples)]
    elif direction == 'each_joint':
        u = np.eye(n)
        labels = [f'joint_{j + 1}' for j in range(n)]
    else:
        rows = direction if isinstance(direction, list) and direction and \
            all(isinstance(r, list) for r in direction) else [direction]
        u = np.array([numbers(r, n, f'{where}.direction') for r in rows])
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


def key_path_factor(name: str, spec: Any, seed: int, default_samples: int | None) -> Factor:
    where = f'vary.{name}'
    path = parse_key_path(name, where)
    values = _values(spec, where, _rng(seed, name), default_samples)
    levels = tuple(Level(((path, v),), ((name, v),)) for v in values)
    return Factor(name, levels, values)

