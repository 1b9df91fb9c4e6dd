"""A bag's messages, read as raw CDR bytes and decoded a topic at a time
(:mod:`fftsm_msgs_py.cdr_batch`), into the arrays a report is built from (:class:`Collected`).

The few messages of the other topics (``/parameter_events``, ``/diagnostics``,
``/robot_description``) are deserialised one by one with the rosbags typestore.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py import cdr_batch
from fftsm_msgs_py.contract import (
    BASE_ODOM,
    C_HAT,
    C_HAT_LABELS,
    COMMANDS,
    DIAGNOSTICS,
    JOINT_NAMES,
    JOINT_STATES,
    JOINT_VECTOR_TOPICS,
    PARAMETER_EVENTS,
    REFERENCE,
    ROBOT_DESCRIPTION,
    SIM_NODE,
    TIMING,
    TIMING_LABELS,
    TRUE_JOINT_STATES,
    expand_private,
)
from fftsm_msgs_py.errors import InterfaceError
from fftsm_tools.errors import ToolsError
from fftsm_tools.report.model import Array, parameter_value

#: Bags with at least this many messages to read show a progress bar on stderr.
PROGRESS_MIN_MESSAGES = 20_000
#: The sim's counter of control steps without a command (docs/design.md "missed control steps").
MISSED_COUNTER = 'missed_commands'
#: Stamped JointState topics of the controller: ``~/`` name -> (series key, field) pairs.
JOINT_TOPICS: Mapping[str, tuple[tuple[str, str], ...]] = JOINT_VECTOR_TOPICS

Int64 = NDArray[np.int64]
_JOINT_STATE = 'sensor_msgs/msg/JointState'
_ARRAY = 'std_msgs/msg/Float64MultiArray'
#: The message type each decoded topic must have (contract name -> type).
_TYPES = {JOINT_STATES: _JOINT_STATE, C_HAT: _ARRAY, TIMING: _ARRAY, COMMANDS: _ARRAY,
          BASE_ODOM: 'nav_msgs/msg/Odometry', TRUE_JOINT_STATES: _JOINT_STATE,
          **{t: _JOINT_STATE for t in JOINT_TOPICS}}


@dataclass(frozen=True)
class States:
    """The ``/joint_states`` messages in bag order (repeats included)."""

    stamp_ns: Int64
    log_ns: Int64
    q: Array
    qdot: Array
    effort: Array  #: NaN rows where a message carries no effort
    has_effort: NDArray[np.bool_]


@dataclass
class Collected:
    """Everything read from one bag, before it becomes series."""

    joints: tuple[str, ...]  #: the joint order of every column
    states: States
    counts: dict[str, int]  #: messages per topic in the bag
    #: series key -> (stamps, rows) of the controller's stamped topics, in bag order.
    stamped: dict[str, tuple[Int64, Array]] = field(default_factory=dict)
    reference_stamps: Int64 = field(default_factory=lambda: np.zeros(0, np.int64))
    timing_stamps: Int64 = field(default_factory=lambda: np.zeros(0, np.int64))
    timing_log_ns: Int64 = field(default_factory=lambda: np.zeros(0, np.int64))
    c_hat: Array = field(default_factory=lambda: np.zeros((0, len(C_HAT_LABELS))))
    c_hat_log_ns: Int64 = field(default_factory=lambda: np.zeros(0, np.int64))
    command_log_ns: Int64 = field(default_factory=lambda: np.zeros(0, np.int64))
    commands: Array = field(default_factory=lambda: np.zeros((0, 0)))
    command_valid: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    odom_stamps: Int64 = field(default_factory=lambda: np.zeros(0, np.int64))
    odom: Array = field(default_factory=lambda: np.zeros((0, 13)))  #: p 3, xyzw 4, twist 6
    events: list[tuple[int, int, str, str, Any]] = field(default_factory=list)  # log, stamp
    scenario: str | None = None
    missed: int | None = None
    sim_counters: dict[str, str] | None = None  # the simulator's latest /diagnostics status
    controller_counters: dict[str, str] | None = None  # and the controller's
    urdf: str | None = None
    custom_data: dict[str, str] = field(default_factory=dict)  #: metadata.yaml's


def topic_names(controller_node: str) -> dict[str, str]:
    """Bag topic -> what it is (the contract name of the topic)."""
    names = {JOINT_STATES: JOINT_STATES, COMMANDS: COMMANDS, BASE_ODOM: BASE_ODOM,
             ROBOT_DESCRIPTION: ROBOT_DESCRIPTION, DIAGNOSTICS: DIAGNOSTICS,
             PARAMETER_EVENTS: PARAMETER_EVENTS, TRUE_JOINT_STATES: TRUE_JOINT_STATES}
    for private in (*JOINT_TOPICS, C_HAT, TIMING):
        names[expand_private(private, controller_node)] = private
    return names


def _is_node(fqn: str, node: str) -> bool:
    return fqn == node or fqn.lstrip('/') == node or fqn.endswith(f'/{node}')


@dataclass
class _Raw:
    """One topic's messages: its name, type, bytes and log times, in bag order."""

    topic: str
    msgtype: str
    data: list[bytes] = field(default_factory=list)
    log_ns: list[int] = field(default_factory=list)


def _read_raw(path: Path, topics: Mapping[str, str], progress: bool
              ) -> tuple[dict[str, int], dict[str, _Raw], dict[str, str]]:
    """The bag's message counts per topic, the raw messages of ``topics``, by kind, and its
    ``custom_data``."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    from fftsm_tools.recording.bag import custom_data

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
    try:
        counts = {name: info.msgcount for name, info in reader.topics.items()}
        custom = custom_data(reader)
        if JOINT_STATES not in counts:
            raise ToolsError(f'bag {str(path)!r} has no {JOINT_STATES} topic; its topics: '
                             f'{sorted(counts)!r}')
        wanted = [c for c in reader.connections if c.topic in topics]
        for conn in wanted:
            kind = topics[conn.topic]
            expected = _TYPES.get(kind)
            if expected is not None and conn.msgtype != expected:
                raise ToolsError(f'{conn.topic} in {str(path)!r} has type {conn.msgtype!r}, '
                                 f'expected {expected}')
        raw: dict[str, _Raw] = {}
        by_id = {}
        for conn in wanted:
            kind = topics[conn.topic]
            by_id[conn.id] = raw.setdefault(kind, _Raw(conn.topic, conn.msgtype))
        total = sum(c.msgcount for c in wanted)
        bar = None
        if progress and total >= PROGRESS_MIN_MESSAGES:
            from tqdm import tqdm

            bar = tqdm(total=total, desc=path.name, unit='msg', unit_scale=True,
                       mininterval=0.2, leave=False, disable=None)  # None: off a terminal
        if _read_fast(path, wanted, by_id):
            return counts, raw, custom
        try:
            for done, (conn, log_ns, data) in enumerate(reader.messages(connections=wanted), 1):
                into = by_id[conn.id]
                into.data.append(data)
                into.log_ns.append(log_ns)
                if bar is not None and done % 1000 == 0:
                    bar.update(1000)
        finally:
            if bar is not None:
                bar.close()
    finally:
        reader.close()
    return counts, raw, custom


def _read_fast(path: Path, wanted: Sequence[Any], by_id: Mapping[int, _Raw]) -> bool:
    """The messages of ``wanted`` (rosbags connections) into ``by_id``, read by
    :func:`fftsm_tools.recording.mcap_splice.read_mcap` (a chunk's messages found through its
    message indexes at once, not a record at a time: about 6 times faster than rosbags' reader on a
    recorded run), in the order rosbags gives them (log time, then file order); False, with
    nothing read, for what it does not read: a bag of several files, one topic on several
    connections, a file it refuses."""
    from fftsm_tools.recording.mcap_splice import read_mcap

    files = [path] if path.is_file() else sorted(path.glob('*.mcap'))
    topics = [c.topic for c in wanted]
    if len(files) != 1 or files[0].suffix != '.mcap' or len(set(topics)) != len(topics):
        return False
    try:
        mcap = read_mcap(files[0])
    except ToolsError:
        return False
    for conn in wanted:
        channel = mcap.topics.get(conn.topic)
        if channel is None:
            continue
        data, log_ns, _ = mcap.messages(channel)
        order = np.argsort(log_ns, kind='stable')
        into = by_id[conn.id]
        into.data.extend(data[i] for i in order.tolist())
        into.log_ns.extend(log_ns[order].tolist())
    return True


def _finite(topic: str, stamps: Int64 | None, what: str, rows: Array) -> None:
    bad = np.flatnonzero(~np.isfinite(rows).all(axis=1))
    if bad.size:
        i = int(bad[0])
        where = f'at t = {int(stamps[i]) / 1e9!r} s' if stamps is not None else f'message {i}'
        raise ToolsError(f'{topic} {where}: {what} is not finite: {rows[i].tolist()!r}')


def _joint_order(raw: Mapping[str, _Raw]) -> tuple[str, ...]:
    """The report's joint order: the contract's if the first joint message (in bag order) has
    exactly its joints, else that message's order."""
    firsts = [(r.log_ns[0], r) for kind, r in raw.items()
              if r.data and (kind == JOINT_STATES or kind in JOINT_TOPICS)]
    first = min(firsts, key=lambda x: x[0])[1]
    names = cdr_batch.joint_state_names(first.data[0])
    return JOINT_NAMES if sorted(names) == sorted(JOINT_NAMES) else names


def _joint_states(r: _Raw, joints: Sequence[str]) -> cdr_batch.JointStates:
    return cdr_batch.joint_states(r.data, joints)


def _float64_arrays(r: _Raw, n: int, exact: bool) -> cdr_batch.Float64Arrays:
    arrays = cdr_batch.float64_arrays(r.data, n)
    if exact:
        offsets = np.flatnonzero(arrays.data_offset != 0)
        if offsets.size:
            i = int(offsets[0])
            raise ToolsError(f'{r.topic} message {i}: data_offset must be 0, got '
                             f'{int(arrays.data_offset[i])!r}')
        sizes = np.flatnonzero(arrays.sizes != n)
        if sizes.size:
            i = int(sizes[0])
            raise ToolsError(f'{r.topic} at t = 0.0 s: data of message {i} has '
                             f'{int(arrays.sizes[i])} values, expected {n}')
        _finite(r.topic, None, 'data', arrays.data)
    return arrays


def _decode(c: Collected, kind: str, r: _Raw, controller: str) -> None:
    if kind in JOINT_TOPICS:
        batch = _joint_states(r, c.joints)
        arrays = {'position': batch.position, 'velocity': batch.velocity,
                  'effort': batch.effort}
        for key, slot in JOINT_TOPICS[kind]:
            missing = np.flatnonzero(~batch.present[slot])
            if missing.size:
                i = int(missing[0])
                raise ToolsError(f'{r.topic} at t = {int(batch.stamp_ns[i]) / 1e9!r} s: '
                                 f'{slot} has 0 values, expected {len(c.joints)}')
            _finite(r.topic, batch.stamp_ns, slot, arrays[slot])
            c.stamped.setdefault(key, (batch.stamp_ns, arrays[slot]))
        if kind == REFERENCE:
            c.reference_stamps = batch.stamp_ns
    elif kind == C_HAT:
        c.c_hat = _float64_arrays(r, len(C_HAT_LABELS), exact=True).data
        c.c_hat_log_ns = np.array(r.log_ns, dtype=np.int64)
    elif kind == TIMING:
        data = _float64_arrays(r, len(TIMING_LABELS), exact=True).data
        stamp_s = data[:, TIMING_LABELS.index('stamp_s')]
        c.timing_stamps = np.rint(stamp_s * 1e9).astype(np.int64)
        c.timing_log_ns = np.array(r.log_ns, dtype=np.int64)
    elif kind == COMMANDS:
        commands = _float64_arrays(r, len(c.joints), exact=False)
        c.command_log_ns = np.array(r.log_ns, dtype=np.int64)
        c.commands = commands.data
        c.command_valid = (commands.sizes == len(c.joints)) & np.isfinite(
            commands.data).all(axis=1)
    elif kind == TRUE_JOINT_STATES:  # (a plant with sensors, actuators or pushes)
        batch = _joint_states(r, c.joints)
        for key, slot, values in (('q_true', 'position', batch.position),
                                  ('qdot_true', 'velocity', batch.velocity)):
            if not batch.present[slot].all():
                raise ToolsError(f'{r.topic}: a message without {slot}')
            _finite(r.topic, batch.stamp_ns, slot, values)
            c.stamped[key] = (batch.stamp_ns, values)
    elif kind == BASE_ODOM:
        stamps, values = cdr_batch.odometry(r.data)
        _finite(r.topic, stamps, 'pose and twist', values)
        c.odom_stamps, c.odom = stamps, values
    else:
        _decode_objects(c, kind, r, controller)


def _decode_objects(c: Collected, kind: str, r: _Raw, controller: str) -> None:
    from fftsm_tools.recording.bag import typestore

    store = typestore()
    for data, log_ns in zip(r.data, r.log_ns, strict=True):
        try:
            msg: Any = store.deserialize_cdr(data, r.msgtype)
        except Exception as err:  # rosbags raises plain errors on bad CDR
            raise ToolsError(f'{r.topic}: cannot decode a {r.msgtype!r} message at log time '
                             f'{log_ns}: {err}') from err
        if kind == PARAMETER_EVENTS:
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


def collect(path: Path, controller_node: str, progress: bool) -> Collected:
    """Read the bag at ``path`` (a rosbag2 directory or an .mcap file) into arrays."""
    counts, raw, custom = _read_raw(path, topic_names(controller_node), progress)
    states_raw = raw.get(JOINT_STATES)
    if states_raw is None or not states_raw.data:
        raise ToolsError(f'bag {str(path)!r} has no {JOINT_STATES} messages')
    try:
        joints = _joint_order(raw)
        batch = _joint_states(states_raw, joints)
        for field_, v in (('position', batch.position), ('velocity', batch.velocity)):
            if not batch.present[field_].all():
                i = int(np.flatnonzero(~batch.present[field_])[0])
                raise ToolsError(f'{JOINT_STATES} at t = {int(batch.stamp_ns[i]) / 1e9!r} s: '
                                 f'{field_} has 0 values, expected {len(joints)}')
            _finite(JOINT_STATES, batch.stamp_ns, field_, v)
        has_effort = batch.present['effort']
        _finite(JOINT_STATES, batch.stamp_ns[has_effort], 'effort', batch.effort[has_effort])
        states = States(batch.stamp_ns, np.array(states_raw.log_ns, dtype=np.int64),
                        batch.position, batch.velocity, batch.effort, has_effort)
        collected = Collected(joints, states, counts, custom_data=custom)
        for kind, r in raw.items():
            if kind != JOINT_STATES:
                _decode(collected, kind, r, controller_node)
    except InterfaceError as err:
        raise ToolsError(f'bag {str(path)!r}: cannot decode a message: {err}') from err
    return collected
