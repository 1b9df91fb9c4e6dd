"""Checks shared by the configuration parsers of fftsm_sim (uncertainty, disturbance).

Every failure is a :class:`~fftsm_sim.errors.SimError` whose message starts with the key path of
the offending value (``plant.uncertainty.mass_scale: expected ...``) and shows the value.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from fftsm_sim.errors import SimError


def as_mapping(value: object, path: str) -> Mapping[str, object]:
    """Return ``value`` as a mapping with string keys, or raise naming ``path``."""
    if not isinstance(value, Mapping):
        raise SimError(f'{path}: expected a mapping, got {value!r}')
    for key in value:
        if not isinstance(key, str):
            raise SimError(f'{path}: expected string keys, got {key!r}')
    return value


def check_keys(mapping: Mapping[str, object], allowed: Collection[str], path: str) -> None:
    """Reject any key of ``mapping`` that is not in ``allowed``."""
    for key in mapping:
        if key not in allowed:
            raise SimError(
                f'{path}.{key}: unknown key {key!r}; expected one of {sorted(allowed)!r}'
            )


def as_float(value: object, path: str, *, minimum: float | None = None,
             strictly_positive: bool = False) -> float:
    """Return ``value`` as a finite float (bools rejected), optionally bounded below."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SimError(f'{path}: expected a finite number, got {value!r}')
    number = float(value)
    if not math.isfinite(number):
        raise SimError(f'{path}: expected a finite number, got {value!r}')
    if strictly_positive and number <= 0.0:
        raise SimError(f'{path}: expected a number > 0, got {value!r}')
    if minimum is not None and number < minimum:
        raise SimError(f'{path}: expected a number >= {minimum!r}, got {value!r}')
    return number


def as_int(value: object, path: str, *, minimum: int) -> int:
    """Return ``value`` as an int >= ``minimum`` (bools and floats rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise SimError(f'{path}: expected an integer, got {value!r}')
    if value < minimum:
        raise SimError(f'{path}: expected an integer >= {minimum!r}, got {value!r}')
    return int(value)


def as_vector(value: object, path: str, n: int, *, minimum: float | None = None
              ) -> NDArray[np.float64]:
    """Return ``value`` as a new finite float vector of length ``n`` (entries >= ``minimum``)."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise SimError(f'{path}: expected a list of {n} finite numbers, got {value!r}')
    if len(value) != n:
        raise SimError(
            f'{path}: expected a list of {n} finite numbers, got {len(value)}: {value!r}'
        )
    out = np.empty(n, dtype=np.float64)
    for i, item in enumerate(value):
        out[i] = as_float(item, f'{path}[{i}]', minimum=minimum)
    return out


def as_scale(value: object, path: str, n: int) -> float | tuple[float, ...]:
    """Return a scale factor (> 0) as a float, or as a tuple of ``n`` of them."""
    if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, (str, bytes)):
        vector = as_vector(value, path, n)
        for i, item in enumerate(vector):
            if item <= 0.0:
                raise SimError(f'{path}[{i}]: expected a scale factor > 0, got {value[i]!r}')
        return tuple(float(item) for item in vector)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SimError(
            f'{path}: expected a scale factor > 0 or a list of {n} of them, got {value!r}'
        )
    return as_float(value, path, strictly_positive=True)
