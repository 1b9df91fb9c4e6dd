"""A rosbag2 recorder node: raw CDR bytes off the wire into a
:class:`~fftsm_tools.recording.bag.BagWriter` (which topics, with which QoS, and how a lockstep
run waits for it: docs/recording.md).

Subscriptions are ``raw=True``, so the bag holds the bytes the publisher sent. Contract topics
are subscribed at once; any other topic when the discovery poll (``discovery_period_s``) first
shows a publisher, with QoS adapted to the publishers as rosbag2 does. Log times are the wall
clock, or with ``use_sim_time`` the latest ``/clock`` the recorder has taken itself (0 before the
first). The subscriptions belong to a second node, :attr:`Recorder.reader`, that no executor
spins: the caller takes what has arrived, every topic at once, with :meth:`Recorder.take_pending`
(about once a millisecond), in the order the messages arrived, so a message costs one take
and one append to the pending MCAP chunk (:meth:`~fftsm_tools.recording.bag.BagWriter.write`)
instead of a wake-up and a callback of the executor (docs/performance.md). The bag is flushed every
``flush_period_s`` of steady time; closing it is the caller's job. The recorder publishes its
progress on ``/fftsm_recorder/status``, which lockstep nodes wait on
(:mod:`fftsm_msgs_py.recorder_link`). It asks the controller and the simulator for their
parameters when it first sees them (the start of a run): :meth:`Recorder.description` is what
the bag then says of its run (:mod:`fftsm_tools.recording.description`).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from fftsm_msgs_py.cdr import clock_from_bytes
from fftsm_msgs_py.contract import (
    CLOCK,
    CONTROLLER_NODE,
    DIAGNOSTICS,
    FIELDS,
    JOINT_STATES,
    PARAMETER_EVENTS,
    QOS,
    SIM_NODE,
    QosSpec,
    expand_private,
)
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.qos import RECORDER_STATUS_QOS
from fftsm_msgs_py.recorder_link import (
    READER_NODE_SUFFIX,
    RECORDER_STATUS,
    TopicProgress,
    status_bytes,
)
from fftsm_tools.errors import ToolsError
from fftsm_tools.live.local_node import ResendSchedule, destroyable_subscription_options
from fftsm_tools.recording.bag import BagWriter, known_type, rosbags_qos

#: Reader history depth of every recording subscription: 5 s of a 1 kHz stream, so a recorder
#: that falls behind for a while in real time (2 cores, pinned FIFO nodes) catches up without
#: losing any message. Fast DDS allocates it as it fills: no memory is taken up front (RSS
#: measured the same at 100 and 1000). Lockstep needs only the recorder window (8).
RECORD_DEPTH = 5000
ROSOUT = '/rosout'
#: Status publishing: with use_sim_time, once any topic has had this many messages since the
#: previous status (half the lockstep nodes' window of 8: a node held at the window always
#: sees the recorder catch up); and this often at least (s), with the publishers counted.
STATUS_EVERY = 4
STATUS_PERIOD_S = 0.005
#: Wall time (s) one Recorder.take_pending may spend writing; a lockstep step's messages take
#: some 0.1 ms.
TAKE_BUDGET_S = 0.02

#: Topics every rcl node publishes, with their type and publisher QoS (rcl defaults).
RCL_TOPICS: Mapping[str, tuple[str, QosSpec]] = {
    PARAMETER_EVENTS: (
        'rcl_interfaces/msg/ParameterEvent', QosSpec('reliable', 'volatile', 1000, 'rcl')
    ),
    ROSOUT: ('rcl_interfaces/msg/Log', QosSpec('reliable', 'transient_local', 1000, 'rcl')),
}

#: The nodes' counters (the report reads the simulator's missed steps from them).
DIAGNOSTICS_TOPIC: tuple[str, QosSpec] = (
    'diagnostic_msgs/msg/DiagnosticArray',
    QosSpec('reliable', 'volatile', 10, 'the nodes publish with depth 10'),
)


class TopicRequest(NamedTuple):
    """A topic to record; ``msgtype`` None means "as discovered"."""

    name: str
    msgtype: str | None = None


def parse_topic(text: str) -> TopicRequest:
    """``/name`` or ``/name:pkg/msg/Type`` (':' cannot occur in a ROS name)."""
    name, sep, msgtype = text.partition(':')
    if not name.startswith('/') or name.endswith('/') or '//' in name or ' ' in name:
        raise ToolsError(f'topic must be an absolute ROS name like /joint_states, got {text!r}')
    if sep and msgtype.count('/') != 2:
        raise ToolsError(f'message type must look like pkg/msg/Type, got {msgtype!r}')
    return TopicRequest(name, msgtype if sep else None)


def _known_topics(controller_node: str) -> dict[str, tuple[str, QosSpec]]:
    known = {
        expand_private(name, controller_node): (spec.msgtype, QOS[spec.qos])
        for name, spec in FIELDS.items()
    }
    known.update(RCL_TOPICS)
    known[DIAGNOSTICS] = DIAGNOSTICS_TOPIC
    return known


def default_topics(controller_node: str = CONTROLLER_NODE) -> tuple[TopicRequest, ...]:
    """The contract topics (introspection under ``controller_node``), /diagnostics and the rcl
    topics."""
    return tuple(TopicRequest(name, msgtype) for name, (msgtype, _) in
                 _known_topics(controller_node).items())


def _record_qos(reliable: bool, transient_local: bool) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                    else DurabilityPolicy.VOLATILE),
    )


def adapted_qos(publishers: Sequence[QoSProfile]) -> QoSProfile:
    """The rosbag2 rule: the strongest reader QoS that every publisher in the list can serve."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return _record_qos(reliable and bool(publishers), latched and bool(publishers))


def serves(publisher: QoSProfile, reader: QoSProfile) -> bool:
    """Whether a publisher with QoS ``publisher`` matches a reader with QoS ``reader``."""
    if (reader.reliability == ReliabilityPolicy.RELIABLE
            and publisher.reliability != ReliabilityPolicy.RELIABLE):
        return False
    return not (reader.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and publisher.durability != DurabilityPolicy.TRANSIENT_LOCAL)


def message_class(msgtype: str) -> Any:
    pkg, kind, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ImportError, AttributeError) as err:
        raise ToolsError(f'cannot import message type {msgtype!r}: {err}') from err


class _Sub(NamedTuple):
    msgtype: str
    qos: QoSProfile
    handle: Subscription


class Recorder(Node):  # type: ignore[misc]  # (rclpy is read as Any: pyproject.toml)
    """Records ``topics`` (default :func:`default_topics`) into ``bag``.

    ``fail_after``, ``delay_us`` and ``status_delay_s`` are test hooks: the callback raises
    after that many messages, to check that the caller still finalises the bag; it spends that
    long on each message, as a recorder on a slow disk or a loaded CPU would; the status
    publisher is created that long after the /joint_states reader first matched a publisher,
    as discovery under load may match them (its statuses are skipped until then).
    """

    def __init__(
        self,
        bag: BagWriter,
        topics: Sequence[TopicRequest] | None = None,
        *,
        node_name: str = 'fftsm_recorder',
        use_sim_time: bool = False,
        controller_node: str = CONTROLLER_NODE,
        discovery_period_s: float = 0.5,
        flush_period_s: float = 1.0,
        fail_after: int | None = None,
        delay_us: int = 0,
        status_delay_s: float = 0.0,
        context: Any = None,
    ) -> None:
        # Not rclpy's use_sim_time: its time source would take every /clock message again, as
        # a message object, on a subscription of its own.
        super().__init__(node_name, context=context)
        #: The node of the recording subscriptions, which no executor spins (take_pending).
        self.reader = Node(node_name + READER_NODE_SUFFIX, context=context,
                           start_parameter_services=False, enable_rosout=False)
        self._clock_sub: Subscription | None = None  # /clock for the time, not recorded
        #: Messages taken but not written yet (take_pending's budget), in arrival order.
        self._left: list[_Taken] = []
        if discovery_period_s <= 0 or flush_period_s <= 0:
            raise ToolsError(
                f'periods must be > 0 s, got discovery {discovery_period_s!r}, '
                f'flush {flush_period_s!r}'
            )
        self._bag = bag
        self._fail_after = fail_after
        self._delay_s = delay_us / 1e6
        self._received = 0
        self._use_sim_time = use_sim_time
        self._sim_now_ns = 0  # the latest /clock taken (use_sim_time)
        self._matched: dict[str, int] = {}  # publishers per subscription, as last counted
        self._requests = {t.name: t for t in (topics or default_topics(controller_node))}
        self._known = _known_topics(controller_node)
        self._subs: dict[str, _Sub] = {}
        self._warned: set[tuple[str, str]] = set()
        #: node -> its parameters when first seen, or why they are not known (yet).
        self._parameters: dict[str, dict[str, Any] | str] = {
            node: 'not seen by the recorder' for node in (controller_node, SIM_NODE)}
        self._parameter_clients: dict[str, Any] = {}
        #: node -> when to ask it again while its parameters are unanswered.
        self._ask_again: dict[str, ResendSchedule] = {}
        from fftsm_tools.recording.description import code_facts

        self._facts = code_facts()  # (and the scenario's, once a node names it)
        self._scenario_known = False
        for request in self._requests.values():
            known = self._known.get(request.name)
            if known is not None and request.msgtype in (None, known[0]):
                spec = known[1]
                self._subscribe(request.name, known[0], _record_qos(
                    spec.reliability == 'reliable', spec.durability == 'transient_local'))
        if use_sim_time and CLOCK not in self._subs:  # the time, without recording /clock
            from rosgraph_msgs.msg import Clock as ClockMessage

            self._clock_sub = self.reader.create_subscription(
                ClockMessage, CLOCK, _never_called, _record_qos(False, False), raw=True)
        from diagnostic_msgs.msg import DiagnosticStatus

        self._status_pub: Any = None

        def publish_statuses() -> None:
            self._status_pub = self.create_publisher(DiagnosticStatus, RECORDER_STATUS,
                                                     RECORDER_STATUS_QOS)

        if status_delay_s > 0:  # (the test hook: once a simulator's states can reach us)
            matched_at: list[float] = []

            def late() -> None:
                states = self._subs.get(JOINT_STATES)
                if not matched_at and states is not None and \
                        states.handle.get_publisher_count() > 0:
                    matched_at.append(time.monotonic())
                if matched_at and time.monotonic() - matched_at[0] >= status_delay_s:
                    self.destroy_timer(poll)
                    publish_statuses()
            poll = self.create_timer(0.01, late)
        else:
            publish_statuses()
        self._status_name = self.get_fully_qualified_name()
        self._status_per_message = use_sim_time  # lockstep nodes wait for it
        self._since_status: dict[str, int] = {}  # messages per topic since the last status
        self._status_sent = -float('inf')  # (monotonic s) when the last status went out
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery_period_s, self.discover, clock=steady)
        self.create_timer(flush_period_s, self._bag.flush, clock=steady)
        self.create_timer(STATUS_PERIOD_S, self._publish_counted_status, clock=steady)

    # -- public state ---------------------------------------------------------------------------

    @property
    def counts(self) -> Mapping[str, int]:
        """Messages recorded so far, per topic."""
        return self._bag.counts

    @property
    def subscribed(self) -> tuple[str, ...]:
        return tuple(self._subs)

    @property
    def waiting(self) -> tuple[str, ...]:
        """Requested topics not subscribed yet (no publisher seen)."""
        return tuple(name for name in self._requests if name not in self._subs)

    def progress(self, count_publishers: bool = True) -> dict[str, TopicProgress]:
        """Per requested topic: messages written and publishers matched (0 while not
        subscribed; as last counted unless ``count_publishers``)."""
        if count_publishers:
            self._matched = {name: sub.handle.get_publisher_count()
                             for name, sub in self._subs.items()}
        counts, matched = self._bag.counts, self._matched
        return {name: TopicProgress(counts.get(name, 0), matched.get(name, 0))
                for name in self._requests}

    def publish_status(self, count_publishers: bool = True) -> None:
        if self._status_pub is None:  # (status_delay_s)
            return
        self._since_status = dict.fromkeys(self._since_status, 0)
        self._status_sent = time.monotonic()
        self._status_pub.publish(status_bytes(self._status_name,
                                              self.progress(count_publishers)))

    def _publish_counted_status(self) -> None:
        """The periodic status, with the publishers counted again: skipped while statuses go
        out more often anyway (a lockstep run's, every few messages). Only the simulator's
        start gate reads the counts, before any message flows."""
        if time.monotonic() - self._status_sent >= STATUS_PERIOD_S:
            self.publish_status()

    def description(self, extra: Mapping[str, str] | None = None) -> dict[str, str]:
        """The bag's ``custom_data`` entries (:func:`fftsm_tools.recording.description.describe`)
        with the parameters learnt so far; ``extra``: the user's own entries."""
        from fftsm_tools.recording.description import describe

        return describe(self._parameters, self._facts, extra)

    # -- discovery ------------------------------------------------------------------------------

    def _ask_parameters(self) -> None:
        """Ask every node of the stack that has appeared for all its parameters, until one
        answer has come: unanswered, the question is asked again on the schedule of
        :class:`~fftsm_tools.live.local_node.ResendSchedule` (a reply can be lost for good through
        Fast DDS: docs/interfaces.md, "Calls into a running stack")."""
        from rclpy.parameter_client import AsyncParameterClient

        present = {f'{ns.rstrip("/")}/{name}' for name, ns in
                   self.get_node_names_and_namespaces()}
        now = time.monotonic()
        for node, known in self._parameters.items():
            if not isinstance(known, str) or f'/{node}' not in present:
                continue
            client = self._parameter_clients.get(node)
            if client is None:
                client = self._parameter_clients[node] = AsyncParameterClient(self, node)
                self._parameters[node] = 'seen, its parameter services not answering'
            if not client.services_are_ready():
                continue
            if known.startswith('asked'):
                schedule = self._ask_again[node]
                if now < schedule.due:
                    continue
                schedule.sent_again(now)
            else:
                self._ask_again[node] = ResendSchedule(now)
            self._parameters[node] = 'asked, no answer before the bag was closed'
            client.list_parameters(callback=lambda f, n=node, c=client: self._on_names(n, c, f))

    def _on_names(self, node: str, client: Any, future: Any) -> None:
        if not isinstance(self._parameters[node], str):  # a copy of the question answered
            return
        if future.exception() is not None or future.result() is None:
            self._parameters[node] = f'its parameters could not be listed: {future.exception()}'
            return
        names = sorted(future.result().result.names)
        client.get_parameters(names, callback=lambda f: self._on_values(node, names, f))

    def _on_values(self, node: str, names: list[str], future: Any) -> None:
        from rclpy.parameter import parameter_value_to_python

        if not isinstance(self._parameters[node], str):  # a copy of the question answered
            return
        if future.exception() is not None or future.result() is None:
            self._parameters[node] = f'its parameters could not be read: {future.exception()}'
            return
        values = future.result().values
        self._parameters[node] = {name: parameter_value_to_python(v)
                                  for name, v in zip(names, values, strict=True)}
        from fftsm_tools.recording.description import scenario_facts, scenario_name

        name = scenario_name(self._parameters)
        if name is not None and not self._scenario_known:  # its file as the run starts
            self._facts.update(scenario_facts(name))
            self._scenario_known = True

    def discover(self) -> None:
        """Subscribe newly published topics; re-subscribe where a publisher cannot serve us.

        The graph says which requested topics exist; their publishers (not subscribers, such as
        our own) give the types and QoS.
        """
        self._ask_parameters()
        graph = dict(self.get_topic_names_and_types())
        for name, request in self._requests.items():
            if name not in graph:
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            types = list(dict.fromkeys(i.topic_type for i in infos))
            publishers = [i.qos_profile for i in infos]
            current = self._subs.get(name)
            if current is None:
                msgtype = self._pick_type(request, types)
                if msgtype is not None:
                    self._subscribe(name, msgtype, adapted_qos(publishers))
            elif current.msgtype not in types:
                self._warn_once(name, 'type', f'{name}: recording {current.msgtype!r} but '
                                f'publishers offer {types!r}; they do not match')
            elif not all(serves(p, current.qos) for p in publishers):
                qos = adapted_qos(publishers)
                self._warn_once(name, 'qos', f'{name}: a publisher cannot serve the recording '
                                f'QoS; re-subscribing with {qos.reliability.name}, '
                                f'{qos.durability.name}')
                self.reader.destroy_subscription(current.handle)
                del self._subs[name]
                self._subscribe(name, current.msgtype, qos)

    def _pick_type(self, request: TopicRequest, types: Sequence[str]) -> str | None:
        if request.msgtype is not None:
            if request.msgtype in types:
                return request.msgtype
            self._warn_once(request.name, 'type', f'{request.name}: requested type '
                            f'{request.msgtype!r} but publishers offer {list(types)!r}; skipped')
            return None
        if len(types) > 1:
            self._warn_once(request.name, 'types', f'{request.name}: several types '
                            f'{list(types)!r}; recording {types[0]!r}')
        return types[0]

    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile) -> None:
        if not known_type(msgtype):
            self._warn_once(topic, 'unknown', f'{topic}: type {msgtype!r} is not in the Jazzy '
                            'typestore; skipped')
            return
        try:
            cls = message_class(msgtype)
        except ToolsError as err:
            self._warn_once(topic, 'import', f'{err}; skipped')
            return

        # (no event handlers: discover re-subscribes, docs/recording.md "Re-subscribing")
        handle = self.reader.create_subscription(cls, topic, _never_called, qos, raw=True,
                                                 **destroyable_subscription_options())
        self._subs[topic] = _Sub(msgtype, qos, handle)

    def _warn_once(self, topic: str, kind: str, text: str) -> None:
        if (topic, kind) not in self._warned:
            self._warned.add((topic, kind))
            self.get_logger().warning(text)

    # -- the one write path ---------------------------------------------------------------------

    def _on_clock(self, raw: bytes) -> None:
        try:
            self._sim_now_ns = clock_from_bytes(raw)
        except InterfaceError as err:
            self._warn_once(CLOCK, 'clock', f'{CLOCK}: a message that is not a time ({err}); '
                            'log times stay at the previous one')

    def take_pending(self, budget_s: float = TAKE_BUDGET_S) -> int:
        """Write the messages waiting in the subscriptions' histories, in the order they
        arrived (their reception times): each has the log time it would have had with a
        callback of its own (the latest /clock taken before it, with ``use_sim_time``). At
        most ``budget_s`` of wall time is spent writing: what is left waits, in order, for
        the next call (a recorder far behind still answers its timers, and a stop's drain
        keeps to its limit). Then, with ``use_sim_time``, the status once any topic has had
        :data:`STATUS_EVERY` messages since the last one. The number of messages written."""
        pending = self._left
        for topic, sub in self._subs.items():
            _take_all(sub.handle, topic, sub.msgtype, pending)
        if self._clock_sub is not None:  # ('': the time only, not recorded)
            _take_all(self._clock_sub, '', '', pending)
        self._left = []
        if not pending:
            return 0
        pending.sort(key=_received)  # (stable: a topic's messages stay in their order)
        sim_time = self._use_sim_time
        deadline = time.monotonic() + budget_s
        written = 0
        for index, (_, topic, msgtype, raw) in enumerate(pending):
            if written and time.monotonic() > deadline:
                self._left = pending[index:]
                break
            if sim_time and topic in (CLOCK, ''):
                self._on_clock(raw)  # so /clock k is logged at k
            if topic:
                self._on_message(topic, msgtype, raw)
                written += 1
        if self._status_per_message and any(
                n >= STATUS_EVERY for n in self._since_status.values()):
            self.publish_status(count_publishers=False)
        return written

    def _on_message(self, topic: str, msgtype: str, raw: bytes) -> None:
        if self._fail_after is not None and self._received >= self._fail_after:
            raise RuntimeError(f'injected recorder fault after {self._received} messages')
        if self._delay_s:
            time.sleep(self._delay_s)
        bag = self._bag
        conn = bag.connection(topic)
        if conn is None:
            infos = self.get_publishers_info_by_topic(topic)
            offered = [rosbags_qos(i.qos_profile) for i in infos]
            conn = bag.add_topic(topic, msgtype, offered)
        bag.write(conn, self._sim_now_ns if self._use_sim_time else time.time_ns(), raw)
        self._received += 1
        if self._status_per_message:
            self._since_status[topic] = self._since_status.get(topic, 0) + 1

    def destroy_node(self) -> None:
        """Destroy the reader node (its subscriptions) and this node."""
        self.reader.destroy_node()
        super().destroy_node()


def _never_called(_: bytes) -> None:  # (the reader node is never spun: take_pending takes)
    raise AssertionError('a recording subscription is read by Recorder.take_pending')


#: A message taken: (reception time ns, topic, its type, CDR bytes).
_Taken = tuple[int, str, str, bytes]


def _take_all(sub: Subscription, topic: str, msgtype: str, into: list[_Taken]) -> None:
    """Append each message ``sub`` holds to ``into``."""
    handle, msg_type = sub.handle, sub.msg_type
    with handle:
        while (got := handle.take_message(msg_type, True)) is not None:
            into.append((got[1]['received_timestamp'], topic, msgtype, got[0]))


def _received(item: _Taken) -> int:
    return item[0]

