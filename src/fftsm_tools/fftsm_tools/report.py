"""Reports of recorded runs (``fftsm report``): a rosbag2 bag back to the headless time series,
the docs/design.md metrics, the parameter changes, plots and an HTML page.

Reading needs rosbags and numpy only (no rclpy). How each series is rebuilt from the topics
(one row per state stamp, ``tau_k = effort_{k+1}``, ``c_hat`` by message order), which rows
each metric uses and where a parameter change is marked on the time axis: docs/reports.md.
A row that a topic lacks is NaN, and coverage (:mod:`fftsm_tools.coverage`) decides which
metrics the data can give.
"""

from __future__ import annotations

import html
import json
import math
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.contract import (
    BASE_ODOM,
    C_HAT,
    C_HAT_LABELS,
    COMMANDS,
    CONTROLLER_NODE,
    DIAGNOSTICS,
    E1,
    E2,
    JOINT_NAMES,
    JOINT_STATES,
    JOINT_VECTOR_TOPICS,
    PARAMETER_EVENTS,
    REFERENCE,
    ROBOT_DESCRIPTION,
    SIM_NODE,
    TIMING,
    TIMING_LABELS,
    expand_private,
)
from fftsm_tools.coverage import Completeness, RunFacts, assess, blank_metrics
from fftsm_tools.errors import ToolsError
from fftsm_tools.metrics import compute_metrics, flatten_metrics

Array = NDArray[np.float64]

#: Bags with at least this many messages to read show a progress bar on stderr.
PROGRESS_MIN_MESSAGES = 20_000
#: The sim's counter of control steps without a command (docs/design.md "missed control steps").
MISSED_COUNTER = 'missed_commands'

#: Stamped JointState topics of the controller: ``~/`` name -> (series key, field) pairs.
JOINT_TOPICS: Mapping[str, tuple[tuple[str, str], ...]] = JOINT_VECTOR_TOPICS

#: rcl_interfaces/ParameterValue.type -> the field holding the value.
_PARAMETER_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                     5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                     8: 'double_array_value', 9: 'string_array_value'}


#: The report's animation of the run (fftsm_tools.replay).
REPLAY = 'replay.gif'


@dataclass(frozen=True)
class ParameterChange:
    """One changed parameter of a ``/parameter_events`` message."""

    t: float  #: s, the run clock: the latest state at or before the event (module docstring)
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
    scenario: str | None = None  #: the controller's ``scenario`` parameter, if recorded
    #: What the bag holds of the run (fftsm_tools.coverage); None for reports of old callers.
    completeness: Completeness | None = None
    #: Per metric: the rows it was computed over.
    metric_rows: dict[str, str] = field(default_factory=dict)
    urdf: str | None = None  #: the bag's /robot_description, if it has one
    joint_names: tuple[str, ...] = ()  #: the order of every joint column of the series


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


# --- reading ----------------------------------------------------------------------------------


class _JointOrder:
    """Index arrays that put a message's joint fields in the report's joint order."""

    def __init__(self) -> None:
        self.names: tuple[str, ...] | None = None
        self._maps: dict[tuple[str, ...], NDArray[np.intp]] = {}

    def index(self, topic: str, names: Sequence[str]) -> NDArray[np.intp]:
        key = tuple(str(n) for n in names)
        idx = self._maps.get(key)
        if idx is not None:
            return idx
        if self.names is None:
            self.names = JOINT_NAMES if sorted(key) == sorted(JOINT_NAMES) else key
        if len(set(key)) != len(key) or sorted(key) != sorted(self.names):
            raise ToolsError(f'{topic}: joint names {list(key)!r} are not the joints '
                             f'{list(self.names)!r} of the other messages')
        where = {n: i for i, n in enumerate(key)}
        idx = np.array([where[n] for n in self.names], dtype=np.intp)
        self._maps[key] = idx
        return idx


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _values(topic: str, stamp_ns: int, what: str, raw: Any, n: int) -> Array:
    v = np.asarray(raw, dtype=np.float64)
    if v.shape != (n,):
        raise ToolsError(f'{topic} at t = {stamp_ns / 1e9!r} s: {what} has {v.size} values, '
                         f'expected {n}')
    if not np.all(np.isfinite(v)):
        raise ToolsError(f'{topic} at t = {stamp_ns / 1e9!r} s: {what} is not finite: '
                         f'{v.tolist()!r}')
    return v


def _array_data(topic: str, msg: Any, n: int, index: int) -> Array:
    """The data of a Float64MultiArray (``data_offset`` must be 0); ``index`` names it."""
    if int(msg.layout.data_offset) != 0:
        raise ToolsError(f'{topic} message {index}: data_offset must be 0, got '
                         f'{int(msg.layout.data_offset)!r}')
    return _values(topic, 0, f'data of message {index}', msg.data, n)


@dataclass
class _Collected:
    """Everything read from one bag, before it becomes series."""

    joints: _JointOrder = field(default_factory=_JointOrder)
    states: list[tuple[int, int, Array, Array, Array | None]] = field(default_factory=list)
    stamped: dict[str, dict[int, Array]] = field(default_factory=dict)
    reference_stamps: list[int] = field(default_factory=list)
    timing_stamps: list[int] = field(default_factory=list)
    c_hat: list[Array] = field(default_factory=list)
    commands: list[tuple[int, Array]] = field(default_factory=list)
    odom: dict[int, tuple[Array, Array, Array]] = field(default_factory=dict)
    events: list[tuple[int, int, str, str, Any]] = field(default_factory=list)  # log, stamp
    scenario: str | None = None
    missed: int | None = None
    sim_counters: dict[str, str] | None = None  # the simulator's latest /diagnostics status
    controller_counters: dict[str, str] | None = None  # and the controller's
    urdf: str | None = None

    def put(self, key: str, stamp: int, value: Array) -> None:
        self.stamped.setdefault(key, {}).setdefault(stamp, value)


def _topic_names(controller_node: str) -> dict[str, str]:
    """Bag topic -> what it is (the contract name of the topic)."""
    names = {JOINT_STATES: JOINT_STATES, COMMANDS: COMMANDS, BASE_ODOM: BASE_ODOM,
             ROBOT_DESCRIPTION: ROBOT_DESCRIPTION, DIAGNOSTICS: DIAGNOSTICS,
             PARAMETER_EVENTS: PARAMETER_EVENTS}
    for private in (*JOINT_TOPICS, C_HAT, TIMING):
        names[expand_private(private, controller_node)] = private
    return names


def _is_node(fqn: str, node: str) -> bool:
    return fqn == node or fqn.lstrip('/') == node or fqn.endswith(f'/{node}')


def _read_message(c: _Collected, kind: str, msg: Any, log_ns: int, controller: str) -> None:
    if kind == JOINT_STATES:
        stamp = _stamp_ns(msg)
        idx = c.joints.index(JOINT_STATES, msg.name)
        n = idx.size
        q = _values(kind, stamp, 'position', msg.position, n)[idx]
        qdot = _values(kind, stamp, 'velocity', msg.velocity, n)[idx]
        effort = _values(kind, stamp, 'effort', msg.effort, n)[idx] if len(msg.effort) else None
        c.states.append((stamp, log_ns, q, qdot, effort))
    elif kind in JOINT_TOPICS:
        stamp = _stamp_ns(msg)
        idx = c.joints.index(kind, msg.name)
        for key, slot in JOINT_TOPICS[kind]:
            c.put(key, stamp, _values(kind, stamp, slot, getattr(msg, slot), idx.size)[idx])
        if kind == REFERENCE:
            c.reference_stamps.append(stamp)
    elif kind == C_HAT:
        c.c_hat.append(_array_data(kind, msg, len(C_HAT_LABELS), len(c.c_hat)))
    elif kind == TIMING:
        data = _array_data(kind, msg, len(TIMING_LABELS), len(c.timing_stamps))
        c.timing_stamps.append(round(float(data[TIMING_LABELS.index('stamp_s')]) * 1e9))
    elif kind == COMMANDS:
        c.commands.append((log_ns, np.asarray(msg.data, dtype=np.float64)))
    elif kind == BASE_ODOM:
        stamp = _stamp_ns(msg)
        pose, twist = msg.pose.pose, msg.twist.twist
        p, o = pose.position, pose.orientation
        values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w, twist.linear.x, twist.linear.y,
                  twist.linear.z, twist.angular.x, twist.angular.y, twist.angular.z]
        v = _values(kind, stamp, 'pose and twist', values, 13)
        c.odom.setdefault(stamp, (v[:3], v[3:7], v[7:]))
    elif kind == PARAMETER_EVENTS:
        node = str(msg.node)
        stamp = int(msg.stamp.sec) * 1_000_000_000 + int(msg.stamp.nanosec)
        for p in msg.changed_parameters:
            c.events.append((log_ns, stamp, node, str(p.name), parameter_value(p.value)))
        if _is_node(node, controller):
            for p in msg.new_parameters:
                if p.name == 'scenario' and parameter_value(p.value):
                    c.scenario = str(parameter_value(p.value))
    elif kind == DIAGNOSTICS:
        for status in msg.status:
            if _is_node(str(status.name), SIM_NODE):
                counters = {str(kv.key): str(kv.value) for kv in status.values}
                c.sim_counters = counters
                if MISSED_COUNTER in counters:
                    c.missed = int(counters[MISSED_COUNTER])
            elif _is_node(str(status.name), controller):
                c.controller_counters = {str(kv.key): str(kv.value) for kv in status.values}
    elif kind == ROBOT_DESCRIPTION:
        c.urdf = str(msg.data)


def _open_messages(path: Path, topics: Mapping[str, str], progress: bool
                   ) -> tuple[dict[str, int], Iterator[tuple[str, Any, int]]]:
    """The bag's message counts per topic and an iterator of (kind, message, log time)."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    from fftsm_tools.bag import typestore

    if not path.exists():
        raise ToolsError(f'{str(path)!r} is not a readable rosbag2 bag: no such file or '
                         'directory')
    if path.is_dir() and not (path / 'metadata.yaml').is_file():
        raise ToolsError(f'{str(path)!r} is not a readable rosbag2 bag: it has no '
                         'metadata.yaml (a recorder killed with -9 leaves none: '
                         f'"fftsm bag repair {path}" rebuilds it)')
    try:
        reader = Reader(path)
        reader.open()
    except (FileNotFoundError, ReaderError, OSError, ValueError, KeyError) as err:
        hint = (' (an unfinished file? "fftsm bag repair" on its bag directory rebuilds it)'
                if path.suffix == '.mcap' else '')
        raise ToolsError(f'{str(path)!r} is not a readable rosbag2 bag: {err}{hint}') from err
    counts = {name: info.msgcount for name, info in reader.topics.items()}
    if JOINT_STATES not in counts:
        reader.close()
        raise ToolsError(f'bag {str(path)!r} has no {JOINT_STATES} topic; its topics: '
                         f'{sorted(counts)!r}')
    store = typestore()
    wanted = [c for c in reader.connections if c.topic in topics]
    for conn in wanted:
        if conn.topic == JOINT_STATES and conn.msgtype != 'sensor_msgs/msg/JointState':
            reader.close()
            raise ToolsError(f'{JOINT_STATES} in {str(path)!r} has type {conn.msgtype!r}, '
                             'expected sensor_msgs/msg/JointState')

    def messages() -> Iterator[tuple[str, Any, int]]:
        total = sum(c.msgcount for c in wanted)
        bar = None
        if progress and total >= PROGRESS_MIN_MESSAGES:
            from tqdm import tqdm

            bar = tqdm(total=total, desc=path.name, unit='msg', unit_scale=True,
                       mininterval=0.2, leave=False, disable=None)  # None: off a terminal
        try:
            for done, (conn, log_ns, raw) in enumerate(reader.messages(connections=wanted), 1):
                try:
                    msg = store.deserialize_cdr(raw, conn.msgtype)
                except Exception as err:  # rosbags raises plain errors on bad CDR
                    raise ToolsError(f'{conn.topic} in {str(path)!r}: cannot decode a '
                                     f'{conn.msgtype!r} message at log time {log_ns}: '
                                     f'{err}') from err
                if bar is not None and done % 1000 == 0:
                    bar.update(1000)
                yield topics[conn.topic], msg, log_ns
        finally:
            if bar is not None:
                bar.close()
            reader.close()

    return counts, messages()


def read_bag(path: Path | str, controller_node: str = CONTROLLER_NODE,
             progress: bool = False) -> BagReport:
    """Read one bag (a rosbag2 directory or an .mcap file) into series and metrics."""
    path = Path(path)
    counts, messages = _open_messages(path, _topic_names(controller_node), progress)
    collected = _Collected()
    for kind, msg, log_ns in messages:
        _read_message(collected, kind, msg, log_ns, controller_node)
    from fftsm_tools.report_divergence import with_divergence

    return with_divergence(_assemble(path, collected, counts, controller_node),
                           collected.controller_counters, collected.sim_counters)


# --- series and metrics -----------------------------------------------------------------------


def _unique_states(path: Path, states: list[tuple[int, int, Array, Array, Array | None]]
                   ) -> list[tuple[int, int, Array, Array, Array | None]]:
    if not states:
        raise ToolsError(f'bag {str(path)!r} has no {JOINT_STATES} messages')
    unique: dict[int, tuple[int, int, Array, Array, Array | None]] = {}
    for state in states:
        first = unique.setdefault(state[0], state)
        if first is not state and not (np.array_equal(first[2], state[2])
                                       and np.array_equal(first[3], state[3])):
            raise ToolsError(f'bag {str(path)!r} has two different states at t = '
                             f'{state[0] / 1e9!r} s: it holds more than one run (a simulator '
                             'restart?); record one run per bag')
    return [unique[k] for k in sorted(unique)]


def _rows(stamps: Sequence[int], values: Mapping[int, Array], width: int) -> Array:
    out = np.full((len(stamps), width), np.nan)
    for row, stamp in enumerate(stamps):
        v = values.get(stamp)
        if v is not None:
            out[row] = v
    return out


def _torque(c: _Collected, stamps: list[int], log_ns: NDArray[np.int64],
            efforts: list[Array | None], series: dict[str, Array], n: int,
            notes: list[str]) -> Array:
    K = len(stamps)
    parts = [series[k] for k in ('u_eq', 'u_sw', 'u_ad') if k in series]
    u_sum = parts[0] + parts[1] + parts[2] if len(parts) == 3 else np.full((K, n), np.nan)
    valid = [(t, v) for t, v in c.commands if v.shape == (n,) and np.all(np.isfinite(v))]
    if len(valid) != len(c.commands):
        notes.append(f'{len(c.commands) - len(valid)} of {len(c.commands)} {COMMANDS} '
                     f'messages are not {n} finite values; ignored')
    commands = [v for _, v in valid]
    if all(e is not None for e in efforts):
        tau = np.full((K, n), np.nan)
        tau[:-1] = np.array(efforts[1:], dtype=np.float64).reshape(K - 1, n)
        steps = np.diff(np.array(stamps, dtype=np.int64))
        gaps = np.flatnonzero(steps > 1.5 * np.median(steps)) if K > 1 else steps
        tau[gaps] = np.nan
        if gaps.size:
            notes.append(f'{gaps.size} gap(s) between states: no torque for the rows before '
                         f'them (first at t = {stamps[int(gaps[0])] / 1e9!r} s)')
        # The last command answers the last state if it came after it.
        last = valid[-1] if valid else None
        tau[-1] = last[1] if last is not None and last[0] >= log_ns[-1] else u_sum[-1]
        return tau
    if len(commands) == K:
        return np.array(commands, dtype=np.float64)
    notes.append(f'{JOINT_STATES} carries no efforts and {len(commands)} commands do not pair '
                 f'with {K} states: tau = u_eq + u_sw + u_ad')
    return u_sum


def _c_hat_stamps(c: _Collected, stamps: list[int], notes: list[str]) -> list[int] | None:
    n = len(c.c_hat)
    for candidate in (c.reference_stamps, c.timing_stamps, stamps):
        if len(candidate) == n:
            return candidate
    notes.append(f'{n} c_hat messages pair with neither the {len(c.reference_stamps)} '
                 f'reference nor the {len(c.timing_stamps)} timing messages nor the '
                 f'{len(stamps)} states (messages dropped): c_hat left out')
    return None


def effort_limits(urdf: str, joints: Sequence[str]) -> Array | None:
    """``<limit effort>`` (N*m) of ``joints`` in a URDF; None if any is missing."""
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError:
        return None
    limits = {}
    for joint in root.iter('joint'):
        limit = joint.find('limit')
        if limit is not None and limit.get('effort') is not None:
            limits[joint.get('name')] = float(limit.get('effort', 'nan'))
    if not all(j in limits for j in joints):
        return None
    return np.array([limits[j] for j in joints], dtype=np.float64)


def _assemble(path: Path, c: _Collected, counts: dict[str, int],
              controller_node: str) -> BagReport:
    states = _unique_states(path, c.states)
    notes: list[str] = []
    if len(states) < len(c.states):
        notes.append(f'{len(c.states) - len(states)} repeated state(s) (lockstep re-sends) '
                     'counted once')
    stamps = [s[0] for s in states]
    log_ns = np.maximum.accumulate(np.array([s[1] for s in states], dtype=np.int64))
    assert c.joints.names is not None
    joints = c.joints.names
    n = len(joints)
    K = len(stamps)
    series: dict[str, Array] = {
        't': np.array(stamps, dtype=np.int64) / 1e9,
        'q': np.array([s[2] for s in states], dtype=np.float64),
        'qdot': np.array([s[3] for s in states], dtype=np.float64),
    }
    for key, values in c.stamped.items():
        series[key] = _rows(stamps, values, n)
    if 'q_d' in series:
        for key, x, x_d in (('e1', 'q', 'q_d'), ('e2', 'qdot', 'qdot_d')):
            derived = series[x] - series[x_d]
            series[key] = np.where(np.isnan(series[key]), derived, series[key]) \
                if key in series else derived
    for key in ('e1', 'e2'):
        if key not in series:
            raise ToolsError(f'bag {str(path)!r} has neither '
                             f'{expand_private(REFERENCE, controller_node)} nor '
                             f'{expand_private(E1 if key == "e1" else E2, controller_node)}: '
                             f'{key} cannot be computed')
    tau = _torque(c, stamps, log_ns, [s[4] for s in states], series, n, notes)
    series['tau'] = tau
    c_hat_stamps = _c_hat_stamps(c, stamps, notes) if c.c_hat else None
    if c_hat_stamps is not None:
        c_hat: dict[int, Array] = {}
        for stamp, value in zip(c_hat_stamps, c.c_hat, strict=True):
            c_hat.setdefault(stamp, value)
        series['c_hat'] = _rows(stamps, c_hat, len(C_HAT_LABELS))
    if c.odom:
        for key, part, width in (('base_position', 0, 3), ('base_quaternion', 1, 4),
                                 ('base_twist', 2, 6)):
            series[key] = _rows(stamps, {k: v[part] for k, v in c.odom.items()}, width)
    coverage = {key: int(np.count_nonzero(np.all(np.isfinite(v.reshape(K, -1)), axis=1)))
                for key, v in series.items()}
    for key, rows in coverage.items():
        if rows < K and not key.startswith('base_'):
            notes.append(f'{key}: {rows} of {K} rows (the rest NaN)')
    if c.odom and coverage['base_quaternion'] < K:
        notes.append(f'base pose on {coverage["base_quaternion"]} of {K} rows (/base/odom '
                     'comes every odom_every steps)')

    rows = np.all(np.isfinite(series['e1']) & np.isfinite(series['e2']) & np.isfinite(tau),
                  axis=1)
    used = int(np.count_nonzero(rows))
    if used < 2:
        raise ToolsError(f'bag {str(path)!r}: fewer than 2 states with e1, e2 and tau known; '
                         'no metrics')
    if not rows.all():
        notes.append(f'metrics over the {used} of {K} rows where e1, e2 and tau are all known')
    quat = None
    if 'base_quaternion' in series:
        q_rows = series['base_quaternion']
        quat = q_rows[np.all(np.isfinite(q_rows), axis=1)]
    limits = effort_limits(c.urdf, joints) if c.urdf is not None else None
    metrics = compute_metrics(series['t'][rows], series['e1'][rows], series['e2'][rows],
                              tau[rows], base_quat_xyzw=quat, effort_limit=limits,
                              missed_steps=c.missed)
    completeness = assess(stamps, RunFacts.from_counters(c.sim_counters))
    notes += completeness.sentences()
    metrics = blank_metrics(metrics, completeness.not_computable)
    for metric, reason in completeness.not_computable.items():
        notes.append(f'{metric}: not computable ({reason})')
    state_rows = f'{used} of {K} states in the bag (those with e1, e2 and tau known)'
    metric_rows = {key: state_rows for key in metrics
                   if key not in ('tolerances', 'not_computable', 'base_attitude_drift_rad',
                                  'missed_steps')}
    if quat is not None:
        metric_rows['base_attitude_drift_rad'] = (f'the first and last of the {len(quat)} '
                                                  'states with a base pose (/base/odom)')
    metric_rows['missed_steps'] = "the simulator's last /diagnostics status"
    changes = _changes(c, series['t'], np.array(stamps, dtype=np.int64), log_ns)
    return BagReport(path, series, metrics, changes, counts, coverage, tuple(notes), c.scenario,
                     completeness, metric_rows, c.urdf, tuple(c.joints.names))


def _changes(c: _Collected, t: Array, stamps: NDArray[np.int64], log_ns: NDArray[np.int64]
             ) -> tuple[ParameterChange, ...]:
    out = []
    for event_ns, event_stamp, node, name, value in c.events:
        on_axis = stamps.size > 0 and stamps[0] <= event_stamp <= stamps[-1]
        times, at = (stamps, event_stamp) if on_axis else (log_ns, event_ns)
        row = max(int(np.searchsorted(times, at, side='right')) - 1, 0)
        out.append(ParameterChange(float(t[row]), event_ns, node, name, value))
    return tuple(out)


# --- output -----------------------------------------------------------------------------------


def run_names(paths: Sequence[Path]) -> list[str]:
    """Labels of the bags: the bag's name, with its parent's where names repeat."""
    names = [p.stem if p.suffix == '.mcap' else p.name for p in paths]
    if len(set(names)) == len(names):
        return names
    full = [f'{p.resolve().parent.name}/{name}' for p, name in zip(paths, names, strict=True)]
    return full if len(set(full)) == len(full) else [f'{i + 1}:{x}' for i, x in enumerate(full)]


def _file_name(name: str) -> str:
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', name)


def metrics_document(report: BagReport) -> dict[str, Any]:
    """The ``metrics.json`` mapping of one bag (the keys of ``fftsm simulate``'s, and 'bag')."""
    return {'scenario': report.scenario, 'bag': str(report.path), **report.metrics}


def _details(report: BagReport) -> dict[str, Any]:
    return {
        'bag': str(report.path), 'states': int(report.series['t'].size),
        'topics': report.topics, 'coverage': report.coverage, 'notes': list(report.notes),
        'completeness': (report.completeness.as_dict() if report.completeness is not None
                         else None),
        'metric_rows': report.metric_rows,
        'parameter_changes': [{'t': ch.t, 'log_time_ns': ch.log_time_ns, 'node': ch.node,
                               'name': ch.name, 'value': ch.value} for ch in report.changes],
    }


def _cell(value: Any) -> str:
    if value is None:
        return 'n/a'
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else str(value)
    return html.escape(str(value))


def index_html(reports: Mapping[str, BagReport], images: Sequence[str]) -> str:
    """The report page: metrics table, parameter changes, recording coverage, the plots."""
    names = list(reports)
    head = ''.join(f'<th>{html.escape(n)}</th>' for n in names)
    docs = {n: metrics_document(r) for n, r in reports.items()}
    blank = {n: d.get('not_computable') or {} for n, d in docs.items()}
    flat = {n: flatten_metrics({k: v for k, v in d.items() if k != 'not_computable'})
            for n, d in docs.items()}
    keys = list(dict.fromkeys(k for f in flat.values() for k in f if k != 'bag'))

    def cell(n: str, k: str) -> str:
        if k in blank[n]:
            return f'<td class="nc">not computable: {html.escape(blank[n][k])}</td>'
        return f'<td>{_cell(flat[n].get(k))}</td>'

    metric_rows = ''.join(
        f'<tr><td><code>{html.escape(k)}</code></td>'
        + ''.join(cell(n, k) for n in names) + '</tr>\n'
        for k in keys)
    complete_items = ''
    for n, r in reports.items():
        c = r.completeness
        if c is None:
            continue
        said = c.sentences() or ['every state of the run']
        verdict = 'complete' if c.complete else 'INCOMPLETE'
        complete_items += (f'<li><b>{html.escape(n)}: {verdict}</b>: '
                           + '; '.join(html.escape(x) for x in said) + '</li>\n')
    rows_items = ''.join(
        f'<li>{html.escape(n)}: <code>{html.escape(k)}</code>: {html.escape(v)}</li>\n'
        for n, r in reports.items() for k, v in r.metric_rows.items())
    changes = [(ch, n) for n, r in reports.items() for ch in r.changes]
    change_rows = ''.join(
        f'<tr><td>{ch.t:.3f}</td><td>{html.escape(n)}</td><td>{html.escape(ch.node)}</td>'
        f'<td><code>{html.escape(ch.name)}</code></td>'
        f'<td><code>{html.escape(format_value(ch.value))}</code></td></tr>\n'
        for ch, n in sorted(changes, key=lambda x: x[0].t))
    change_table = (
        '<table><tr><th>t (s)</th><th>bag</th><th>node</th><th>parameter</th>'
        f'<th>new value</th></tr>\n{change_rows}</table>' if changes else
        '<p>No parameter changed while recording.</p>')
    topics = sorted({t for r in reports.values() for t in r.topics})
    topic_rows = ''.join(
        f'<tr><td><code>{html.escape(t)}</code></td>'
        + ''.join(f'<td>{reports[n].topics.get(t, 0)}</td>' for n in names) + '</tr>\n'
        for t in topics)
    states_row = ''.join(f'<td>{reports[n].series["t"].size}</td>' for n in names)
    notes = ''.join(f'<li>{html.escape(n)}: {html.escape(note)}</li>\n'
                    for n, r in reports.items() for note in r.notes)
    bags = ''.join(f'<li>{html.escape(n)}: <code>{html.escape(str(r.path))}</code></li>\n'
                   for n, r in reports.items())
    figures = ''.join(f'<figure><img src="{html.escape(src)}" alt="{html.escape(src)}">'
                      f'<figcaption>{html.escape(src)}</figcaption></figure>\n'
                      for src in images if src != REPLAY)
    motion = (f'<h2>Motion</h2>\n<figure id="replay"><img src="{REPLAY}" alt="the arm over the '
              f'run"><figcaption>{REPLAY}: the arm and its base (forward kinematics of the '
              "bag's robot description), the error and torque norms</figcaption></figure>\n"
              if REPLAY in images else '')
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>fftsm report</title>
<style>
body {{ font-family: sans-serif; margin: 2em; }} table {{ border-collapse: collapse; }}
td, th {{ border: 1px solid #bbb; padding: 0.2em 0.6em; text-align: right; }}
td:first-child {{ text-align: left; }} img {{ max-width: 100%; }}
td.nc {{ color: #a00; text-align: left; }}
</style></head><body>
<h1>fftsm report</h1>
<ul>
{bags}</ul>
<h2>What the bag holds of the run</h2>
<ul>
{complete_items}</ul>
{motion}<h2>Metrics</h2>
<p>Definitions in docs/design.md (<code>fftsm_tools.metrics</code>), as in
<code>metrics.json</code>. A metric the bag's data cannot give is marked not computable, with
the reason.</p>
<table><tr><th>metric</th>{head}</tr>
{metric_rows}</table>
<details><summary>Rows each metric used</summary><ul>
{rows_items}</ul></details>
<h2>Parameter changes</h2>
<p>From <code>/parameter_events</code>, at the state the run was in when the change arrived;
the node applies it from that step or the next (dotted red lines on the plots).</p>
{change_table}
<h2>Recording</h2>
<table><tr><th>topic</th>{head}</tr>
<tr><td>distinct states</td>{states_row}</tr>
{topic_rows}</table>
<ul>
{notes}</ul>
<h2>Plots</h2>
{figures}</body></html>
"""


def _replay(report: BagReport, path: Path) -> Path | None:
    """The run's motion as ``replay.gif`` (:mod:`fftsm_tools.replay`), when the bag has the
    robot description and states to draw; a description that does not build is a note."""
    from fftsm_msgs_py.errors import InterfaceError
    from fftsm_tools.replay import write_replay

    if not report.urdf or not report.joint_names:
        return None
    try:
        return write_replay(report.series, report.urdf, report.joint_names, path)
    except InterfaceError as err:
        print(f'fftsm report: no replay: {err}', file=sys.stderr)
        return None


def write_report(bags: Sequence[Path | str], out: Path, controller_node: str = CONTROLLER_NODE,
                 plots: bool = True, progress: bool = False) -> list[BagReport]:
    """Read ``bags`` and write their report into ``out`` (what ``fftsm report`` does)."""
    reports = [read_bag(bag, controller_node, progress) for bag in bags]
    write_reports(reports, out, plots)
    return reports


def write_reports(reports: Sequence[BagReport], out: Path, plots: bool = True) -> list[Path]:
    """``out/metrics.json``, ``out/report.json``, the series (``.npz``), the plots and
    ``out/index.html`` of bags already read; returns the files written."""
    if not reports:
        raise ToolsError('no bag to report on')
    out.mkdir(parents=True, exist_ok=True)
    names = run_names([r.path for r in reports])
    by_name = dict(zip(names, reports, strict=True))
    single = len(reports) == 1
    written: list[Path] = []
    metrics: Any = metrics_document(reports[0]) if single else {
        n: metrics_document(r) for n, r in by_name.items()}
    details: Any = _details(reports[0]) if single else {
        n: _details(r) for n, r in by_name.items()}
    for name, doc in (('metrics.json', metrics), ('report.json', details)):
        (out / name).write_text(json.dumps(doc, indent=2) + '\n', encoding='utf-8')
        written.append(out / name)
    savez: Any = np.savez_compressed  # numpy's stub mistypes **arrays beside allow_pickle
    for name, report in by_name.items():
        npz = out / ('timeseries.npz' if single else f'timeseries_{_file_name(name)}.npz')
        savez(npz, **report.series)
        written.append(npz)
    images: list[Path] = []
    if plots:
        from fftsm_tools.plots import plot_run

        events = [(ch.t, ch.label if single else f'{n}: {ch.label}')
                  for n, r in by_name.items() for ch in r.changes]
        images = plot_run({n: r.series for n, r in by_name.items()}, out, events)
        written += images
        replay = _replay(reports[0], out / REPLAY) if single else None
        if replay is not None:
            images.append(replay)
            written.append(replay)
    (out / 'index.html').write_text(index_html(by_name, [p.name for p in images]),
                                    encoding='utf-8')
    written.append(out / 'index.html')
    return written
