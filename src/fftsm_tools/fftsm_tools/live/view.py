"""A live view of a running stack over the Foxglove WebSocket protocol (``fftsm run
--foxglove``, docs/recording.md).

Every topic of the graph is advertised as a channel (CDR, with its ros2msg schema from the
rosbags typestore), and ``/tf`` is computed from ``/joint_states`` and ``/base/odom`` (forward
kinematics of ``/robot_description``, as ``fftsm bag add-tf`` does for bags), so that the
Foxglove app connected to ws://127.0.0.1:PORT shows the arm moving and plots its topics.

Nothing is read that no client watches: a topic gets its (best-effort, raw) ROS subscription
when a client subscribes to its channel and loses it when the last client leaves, so the
view costs the running stack nothing until someone looks, and can never hold a publisher
back. A channel is fed at most ``rate_hz`` messages a second (a screen needs no more).
With the Parameters capability the app's Parameters panel lists both nodes' parameters as
``/node.name`` and sets them through the nodes' own services, so a refused change comes back
as an error status with the node's reason and the value the node kept. The server listens on
127.0.0.1 only.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

from fftsm_msgs_py import contract

#: The default port of the Foxglove app's WebSocket connection.
DEFAULT_PORT = 8765
#: Topics computed here rather than relayed.
TF = '/tf'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
#: What /tf is computed from: read while a client watches /tf.
_TF_SOURCES = (contract.JOINT_STATES, contract.BASE_ODOM, contract.ROBOT_DESCRIPTION)
_DISCOVERY_PERIOD_S = 0.5
#: How long a parameter request of a client waits for the nodes (s).
_CALL_TIMEOUT_S = 10.0


class LiveView:
    """The Foxglove server of one running stack, driven from ``node``'s executor thread.

    Args:
        node: an rclpy node of the launcher (its subscriptions feed the channels).
        port: the TCP port on 127.0.0.1 (0: any free one, see :attr:`port`).
        rate_hz: the most messages a second each channel is fed.
    """

    def __init__(self, node: Any, port: int = DEFAULT_PORT, rate_hz: float = 100.0,
                 parameters: Any = None,
                 nodes: tuple[str, ...] = (contract.CONTROLLER_NODE, contract.SIM_NODE)
                 ) -> None:
        import foxglove
        from foxglove.websocket import Capability

        from fftsm_tools.recording.bag import typestore

        self._node = node
        self._store = typestore()
        self._period_ns = int(1e9 / rate_hz)
        self._channels: dict[str, Any] = {}  # topic -> foxglove Channel
        self._types: dict[str, str] = {}
        self._subscriptions: dict[str, Any] = {}
        self._watchers: dict[str, set[int]] = {}
        self._last_ns: dict[str, int] = {}
        self._requests: queue.SimpleQueue[tuple[bool, int, str]] = queue.SimpleQueue()
        self._links: Any = None  # LinkTransforms, once /robot_description is known
        self._fixed: list[Any] = []  # its fixed joints' transforms (constant)
        self._base: Any = None  # the latest base pose
        self._next_discovery = 0.0
        # The Parameters capability: ``parameters`` (commands.param.NodeParameters) reads and
        # sets the nodes' parameters; the server's threads hand each request to poll().
        self._parameters = parameters
        self._nodes = nodes
        self._calls: queue.SimpleQueue[_Call] = queue.SimpleQueue()
        self._server = foxglove.start_server(
            name='fftsm', host='127.0.0.1', port=port,
            capabilities=[Capability.Parameters] if parameters is not None else [],
            server_listener=_listener(self._requests, self._calls))
        self._tf = self._channel(TF, TF_TYPE)

    @property
    def port(self) -> int:
        return int(self._server.port)

    def _channel(self, topic: str, msgtype: str) -> Any:
        import foxglove

        text, _ = self._store.generate_msgdef(msgtype, ros_version=2)
        channel = foxglove.Channel(topic, message_encoding='cdr', schema=foxglove.Schema(
            name=msgtype, encoding='ros2msg', data=text.encode('utf-8')))
        self._channels[topic] = channel
        self._types[topic] = msgtype
        return channel

    def poll(self) -> None:
        """Advertise new topics, answer parameter requests, and (un)subscribe what clients
        asked for (call it from the thread that spins the node). A failure here is logged:
        the view never takes the run down with it."""
        try:
            self._poll()
        except Exception as err:
            self._node.get_logger().error(f'live view: {type(err).__name__}: {err}',
                                          throttle_duration_sec=5.0)

    def _poll(self) -> None:
        now = time.monotonic()
        if now >= self._next_discovery:
            self._next_discovery = now + _DISCOVERY_PERIOD_S
            from fftsm_tools.recording.bag import known_type

            for topic, types in self._node.get_topic_names_and_types():
                if topic not in self._channels and len(types) == 1 and known_type(types[0]):
                    self._channel(topic, types[0])
        while True:
            try:
                call = self._calls.get_nowait()
            except queue.Empty:
                break
            try:
                call.answer(self._parameter_call(call))
            except Exception:
                call.answer([])  # (the client is not left waiting)
                raise
        while True:
            try:
                subscribe, client, topic = self._requests.get_nowait()
            except queue.Empty:
                break
            watchers = self._watchers.setdefault(topic, set())
            (watchers.add if subscribe else watchers.discard)(client)
            self._sync(topic)
            if topic == TF:
                for source in _TF_SOURCES:
                    self._sync(source)

    def _parameter_call(self, call: _Call) -> list[Any]:
        """Answer a get (``call.values`` None) or a set: the parameters ``/node.name`` asked
        for (all when none is named), as the nodes hold them after the set; each refusal goes
        to the clients as an error status with the node's reason."""
        import foxglove
        from foxglove.websocket import StatusLevel

        from fftsm_tools.errors import ToolsError

        wanted: dict[str, dict[str, Any]] = {}  # node -> name -> the value to set (or None)
        for full in (call.names if call.values is None else list(call.values)):
            node, _, name = full.lstrip('/').partition('.')
            if node not in self._nodes or not name:
                self._server.publish_status(f'{full}: not a parameter of the stack (names are '
                                            f'/node.parameter, node one of {list(self._nodes)})',
                                            StatusLevel.Error)
                continue
            wanted.setdefault(node, {})[name] = None if call.values is None else \
                call.values[full]
        if (call.names or call.values) and not wanted:
            return []
        out = []
        for node in self._nodes if not wanted else tuple(wanted):
            try:
                if call.values is not None:
                    changes = wanted[node]
                    for name, reason in self._parameters.set(node, changes).items():
                        self._server.publish_status(f'/{node}.{name} not set: {reason}',
                                                    StatusLevel.Error)
                values = self._parameters.get(node)
            except ToolsError as err:
                self._server.publish_status(str(err), StatusLevel.Error)
                continue
            for name, value in values.items():
                if wanted and name not in wanted[node]:
                    continue
                out.append(foxglove.Parameter(f'/{node}.{name}', value=value,
                                              type=_parameter_type(value)))
        return out

    def _wanted(self, topic: str) -> bool:
        if self._watchers.get(topic):
            return True
        return topic in _TF_SOURCES and bool(self._watchers.get(TF))

    def _sync(self, topic: str) -> None:
        """Give ``topic`` a ROS subscription while it is watched, and none otherwise."""
        wanted = self._wanted(topic) and topic in self._types and topic != TF
        subscription = self._subscriptions.get(topic)
        if wanted and subscription is None:
            self._subscriptions[topic] = self._subscribe(topic)
        elif not wanted and subscription is not None:
            self._node.destroy_subscription(subscription)
            del self._subscriptions[topic]

    def _subscribe(self, topic: str) -> Any:
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from fftsm_tools.live.local_node import destroyable_subscription_options
        from fftsm_tools.recording.recorder import message_class

        publishers = self._node.get_publishers_info_by_topic(topic)
        latched = bool(publishers) and all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                         else DurabilityPolicy.VOLATILE)
        if latched:  # (a best-effort reader gets no late-joiner history: ask reliably)
            qos.reliability = ReliabilityPolicy.RELIABLE
        return self._node.create_subscription(
            message_class(self._types[topic]), topic,
            lambda data, topic=topic: self._on_message(topic, data), qos, raw=True,
            **destroyable_subscription_options())

    def _on_message(self, topic: str, data: bytes) -> None:
        try:
            self._relay(topic, data)
        except Exception as err:  # the view must never take the run down with it
            self._node.get_logger().error(f'live view: {topic}: {type(err).__name__}: {err}',
                                          throttle_duration_sec=5.0)

    def _relay(self, topic: str, data: bytes) -> None:
        now = time.time_ns()
        if topic == contract.ROBOT_DESCRIPTION:
            self._describe(data)
        elif topic == contract.BASE_ODOM:
            self._base = self._store.deserialize_cdr(data, self._types[topic])
        if now - self._last_ns.get(topic, 0) < self._period_ns and \
                topic != contract.ROBOT_DESCRIPTION:
            return
        self._last_ns[topic] = now
        if self._watchers.get(topic):
            self._channels[topic].log(bytes(data), log_time=now)
        if topic == contract.JOINT_STATES and self._watchers.get(TF):
            self._log_tf(data, now)

    def _describe(self, data: bytes) -> None:
        from fftsm_tools.errors import ToolsError
        from fftsm_tools.recording.tf import LinkTransforms

        try:
            urdf: Any = self._store.deserialize_cdr(data,
                                                    self._types[contract.ROBOT_DESCRIPTION])
            self._links = LinkTransforms(urdf.data)
            self._fixed = self._links.fixed_transforms()
        except ToolsError as err:
            self._node.get_logger().warning(f'live view: no /tf ({err})')

    def _log_tf(self, data: bytes, now: int) -> None:
        import numpy as np

        from fftsm_tools.recording.tf import tf_message

        if self._links is None:
            return
        state: Any = self._store.deserialize_cdr(data, self._types[contract.JOINT_STATES])
        transforms = self._links.joint_transforms(dict(zip(state.name, state.position,
                                                           strict=False)))
        transforms += self._fixed
        if self._base is not None:
            p, o = self._base.pose.pose.position, self._base.pose.pose.orientation
            transforms.insert(0, self._links.base_transform(
                np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w])))
        message = tf_message(self._store, state.header.stamp, transforms)
        self._tf.log(bytes(self._store.serialize_cdr(message, TF_TYPE)), log_time=now)

    def close(self) -> None:
        for subscription in self._subscriptions.values():
            self._node.destroy_subscription(subscription)
        self._subscriptions.clear()
        self._server.stop()


class _Call:
    """A get or set of parameters from a server thread, answered by :meth:`LiveView.poll`."""

    def __init__(self, names: list[str], values: dict[str, Any] | None) -> None:
        self.names = names
        self.values = values
        self._done = threading.Event()
        self._result: list[Any] = []

    def answer(self, result: list[Any]) -> None:
        self._result = result
        self._done.set()

    def wait(self, timeout: float) -> list[Any]:
        return self._result if self._done.wait(timeout) else []


def _parameter_type(value: Any) -> Any:
    """Foxglove's type hint for a real (so that 1.0 stays a float on the wire)."""
    from foxglove import ParameterType

    if isinstance(value, float):
        return ParameterType.Float64
    if isinstance(value, list) and value and all(isinstance(x, float) for x in value):
        return ParameterType.Float64Array
    return None


def _listener(requests: queue.SimpleQueue[tuple[bool, int, str]],
              calls: queue.SimpleQueue[_Call]) -> Any:
    """The server's callbacks (they run on its own threads), queued for
    :meth:`LiveView.poll`; a parameter call waits for its answer."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_subscribe(self, client: Any, channel: Any) -> None:
            requests.put((True, int(client.id), str(channel.topic)))

        def on_unsubscribe(self, client: Any, channel: Any) -> None:
            requests.put((False, int(client.id), str(channel.topic)))

        def on_get_parameters(self, client: Any, param_names: list[str],
                              request_id: str | None = None) -> list[Any]:
            call = _Call(list(param_names), None)
            calls.put(call)
            return call.wait(_CALL_TIMEOUT_S)

        def on_set_parameters(self, client: Any, parameters: list[Any],
                              request_id: str | None = None) -> list[Any]:
            call = _Call([], {p.name: p.get_value() for p in parameters})
            calls.put(call)
            return call.wait(_CALL_TIMEOUT_S)

    return Listener()
