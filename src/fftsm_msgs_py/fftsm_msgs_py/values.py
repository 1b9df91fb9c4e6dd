"""The checks of configuration values (YAML mappings, keys, numbers, lists), written once for
every parser: the plant's sections, the robot, scenarios, studies and trajectories.

Each parser binds them to its own error type (``ValueChecks(SimError)``, ...). Every failure
message starts with the key path of the offending value and shows the value
(``plant.uncertainty.mass_scale: expected a number > 0, got -1.0``); ``expect=`` replaces what
the message says is expected, for a parser whose users know the value by another rule.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

_NUMBER = (int, float, np.integer, np.floating)


class ValueChecks:
    """The value checks, raising ``error`` (a ``ValueError`` subclass, usually)."""

    def __init__(self, error: type[Exception]) -> None:
        self.error = error

    def as_mapping(self, value: object, path: str) -> Mapping[str, object]:
        """Return ``value`` as a mapping with string keys, or raise naming ``path``."""
        if not isinstance(value, Mapping):
            raise self.error(f'{path}: expected a mapping, got {value!r}')
        for key in value:
            if not isinstance(key, str):
                raise self.error(f'{path}: expected string keys, got {key!r}')
        return value

    def check_keys(self, mapping: Mapping[str, object], allowed: Collection[str], path: str
                   ) -> None:
        """Reject any key of ``mapping`` that is not in ``allowed``."""
        for key in mapping:
            if key not in allowed:
                raise self.error(
                    f'{path}.{key}: unknown key {key!r}; expected one of {sorted(allowed)!r}')

    def as_names(self, value: object, path: str, what: str = 'joint names'
                 ) -> tuple[str, ...]:
        """Return ``value``, a list of strings (``what``: the robot's joints, for example),
        as a tuple, or raise naming ``path``."""
        if isinstance(value, str) or not isinstance(value, Sequence) or \
                not all(isinstance(v, str) for v in value):
            raise self.error(f'{path}: expected a list of {what}, got {value!r}')
        return tuple(value)

    def as_float(self, value: object, path: str, *, minimum: float | None = None,
                 strictly_positive: bool = False, expect: str | None = None) -> float:
        """Return ``value`` as a finite float (bools rejected), optionally bounded below."""
        if isinstance(value, bool) or not isinstance(value, _NUMBER) or \
                not math.isfinite(float(value)):
            raise self.error(f'{path}: expected {expect or "a finite number"}, got {value!r}')
        number = float(value)
        if strictly_positive and number <= 0.0:
            raise self.error(f'{path}: expected {expect or "a number > 0"}, got {value!r}')
        if minimum is not None and number < minimum:
            raise self.error(f'{path}: expected {expect or f"a number >= {minimum!r}"}, '
                             f'got {value!r}')
        return number

    def as_int(self, value: object, path: str, *, minimum: int, expect: str | None = None
               ) -> int:
        """Return ``value`` as an int >= ``minimum`` (bools and floats rejected)."""
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise self.error(f'{path}: expected {expect or "an integer"}, got {value!r}')
        if value < minimum:
            raise self.error(f'{path}: expected {expect or f"an integer >= {minimum!r}"}, '
                             f'got {value!r}')
        return int(value)

    def as_vector(self, value: object, path: str, n: int, *, minimum: float | None = None,
                  expect: str | None = None) -> NDArray[np.float64]:
        """Return ``value`` as a new finite float vector of length ``n`` (entries >=
        ``minimum``); ``expect`` names the list in the message of a wrong one."""
        what = expect or f'a list of {n} finite numbers'
        if isinstance(value, (str, bytes, Mapping)) or \
                not isinstance(value, (Sequence, np.ndarray)):
            raise self.error(f'{path}: expected {what}, got {value!r}')
        if len(value) != n:
            shown = f'{value!r}' if expect else f'{len(value)}: {value!r}'
            raise self.error(f'{path}: expected {what}, got {shown}')
        out = np.empty(n, dtype=np.float64)
        for i, item in enumerate(value):
            out[i] = self.as_float(item, f'{path}[{i}]', minimum=minimum)
        return out

    def as_scale(self, value: object, path: str, n: int) -> float | tuple[float, ...]:
        """Return a scale factor (> 0) as a float, or as a tuple of ``n`` of them."""
        if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, (str, bytes)):
            vector = self.as_vector(value, path, n)
            for i, item in enumerate(vector):
                if item <= 0.0:
                    raise self.error(f'{path}[{i}]: expected a scale factor > 0, '
                                     f'got {value[i]!r}')
            return tuple(float(item) for item in vector)
        if isinstance(value, bool) or not isinstance(value, _NUMBER):
            raise self.error(
                f'{path}: expected a scale factor > 0 or a list of {n} of them, got {value!r}')
        return self.as_float(value, path, strictly_positive=True)

    def as_broadcast_vector(self, value: object, path: str, n: int | None = None
                            ) -> NDArray[np.float64]:
        """Return ``value`` (a number or a list, nested lists flattened) as a finite float
        vector; with ``n``, a single number is repeated ``n`` times and the length must be
        ``n`` (the trajectories' per-joint values)."""
        try:
            x = np.array(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise self.error(f'{path}: expected a list of numbers, got {value!r}') from err
        if n is not None and x.size == 1:
            x = np.full(n, float(x[0]))
        if (n is not None and x.shape != (n,)) or not np.isfinite(x).all():
            raise self.error(f'{path}: expected {n or "some"} finite numbers, got {value!r}')
        return x
