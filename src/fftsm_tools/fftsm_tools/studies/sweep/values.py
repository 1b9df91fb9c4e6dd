"""Values in a study spec: the checks of its numbers and counts (the shared
:class:`~fftsm_msgs_py.values.ValueChecks`, raising
:class:`~fftsm_tools.studies.sweep.errors.SweepError`), and any value as plain JSON data (for
``spec.yaml``, the run ids and the records).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fftsm_msgs_py.values import ValueChecks
from fftsm_tools.studies.sweep.errors import SweepError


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


def number(value: Any, where: str) -> float:
    """``value`` as a finite float, else a SweepError naming ``where``."""
    return _checks.as_float(value, where)


def count(value: Any, where: str) -> int:
    """``value`` as an integer >= 1, else a SweepError naming ``where``."""
    return _checks.as_int(value, where, minimum=1, expect='an integer >= 1')


def numbers(value: Any, arity: int, where: str) -> list[float]:
    """``value`` as a list of ``arity`` finite floats, else a SweepError naming ``where``."""
    return [float(x) for x in _checks.as_vector(value, where, arity,
                                                 expect=f'a list of {arity} numbers')]
