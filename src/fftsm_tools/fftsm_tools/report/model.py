"""What a report knows of one bag (:class:`BagReport`) and of a parameter change, and how a
parameter value is written (docs/reports.md)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fftsm_tools.analysis.coverage import Completeness
from fftsm_tools.recording.description import BagDescription

Array = NDArray[np.float64]

#: The report's animation of the run (fftsm_tools.figures.replay).
REPLAY = 'replay.gif'

#: rcl_interfaces/ParameterValue.type -> the field holding the value.
_PARAMETER_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                     5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                     8: 'double_array_value', 9: 'string_array_value'}


@dataclass(frozen=True)
class ParameterChange:
    """One changed parameter of a ``/parameter_events`` message."""

    t: float  #: s, the run clock: the latest state at or before the event (docs/reports.md)
    log_time_ns: int  #: the recorder's clock when the event arrived
    node: str
    name: str
    value: Any

    @property
    def label(self) -> str:
        return f'{self.name}={format_value(self.value)}'


@dataclass(frozen=True)
class BagReport:
    """What one bag gave: series (keys of ``SERIES``), metrics and how complete they are."""

    path: Path
    series: dict[str, Array]
    metrics: dict[str, Any]
    changes: tuple[ParameterChange, ...]
    topics: dict[str, int]  #: messages per topic in the bag
    coverage: dict[str, int]  #: rows with a value, per series key
    notes: tuple[str, ...]
    scenario: str | None = None  #: the controller's ``scenario`` parameter, if known
    #: What the bag holds of the run (analysis.coverage); None for reports of old callers.
    completeness: Completeness | None = None
    #: Per metric: the rows it was computed over.
    metric_rows: dict[str, str] = field(default_factory=dict)
    urdf: str | None = None  #: the bag's /robot_description, if it has one
    joint_names: tuple[str, ...] = ()  #: the order of every joint column of the series
    sim_steps: int | None = None  #: control steps the simulator counted (its last status)
    #: What the bag's custom_data says of its run (fftsm_tools.recording.description).
    description: BagDescription = field(default_factory=BagDescription)
    #: node -> its loop timing from its last /diagnostics status (report.timing.NodeTiming).
    timing: dict[str, Any] = field(default_factory=dict)


def format_value(value: Any) -> str:
    """A parameter value as YAML would write it (``2``, ``0.8``, ``[0.8, 0.3]``, ``true``)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list | tuple):
        return '[' + ', '.join(format_value(v) for v in value) + ']'
    return str(value)


def parameter_value(msg: Any) -> Any:
    """An ``rcl_interfaces/ParameterValue`` as a Python value (None when not set)."""
    name = _PARAMETER_FIELDS.get(int(msg.type))
    if name is None:
        return None
    value = getattr(msg, name)
    if isinstance(value, np.ndarray):
        return value.tolist()
    return list(value) if isinstance(value, list | tuple) else value
