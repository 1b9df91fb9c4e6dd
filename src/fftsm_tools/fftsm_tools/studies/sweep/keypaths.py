"""Key paths into a scenario document, the way a study's ``set:`` and ``vary:`` name a value
(``plant.initial_state.q[2]``): parsed into segments, set in a document, shown in messages.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from typing import Any

from fftsm_tools.studies.sweep.errors import SweepError

_SEGMENT = re.compile(r'([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$')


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
