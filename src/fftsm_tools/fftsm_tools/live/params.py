"""A running node's parameters over the standard parameter services
(``rclpy.parameter_client.AsyncParameterClient``), as ``ros2 param`` reads and writes them, for
``fftsm param`` and ``fftsm run`` (docs/reports.md).

:data:`VERBS` are ``fftsm param``'s list, get, set and dump on a call into one node: each
prints what ``ros2 param`` prints and returns the command's exit code. :func:`with_client`
runs one on a node of the tools' own (:mod:`fftsm_tools.live.local_node`); :func:`relay_handler` is
what ``fftsm run`` answers a relayed ``fftsm param`` with (:mod:`fftsm_tools.live.relay`),
through its own node; :class:`NodeParameters` reads and sets the parameters for the live view.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import yaml

from fftsm_tools.errors import ToolsError
from fftsm_tools.live.local_node import (
    NO_ANSWER,
    SPIN_SLICE_S,
    await_answer,
    local_node,
    loopback_defaults,
    node_name,
)

DEFAULT_TIMEOUT_S = 5.0

#: ``rcl_interfaces/ParameterType`` -> how ``ros2 param get`` names its value.
TYPE_LABELS: Mapping[int, str] = {
    1: 'Boolean value is:', 2: 'Integer value is:', 3: 'Double value is:',
    4: 'String value is:', 5: 'Byte values are:', 6: 'Boolean values are:',
    7: 'Integer values are:', 8: 'Double values are:', 9: 'String values are:',
}


def yaml_data(value: Any) -> Any:
    """A parameter value as plain YAML data (arrays as lists)."""
    if isinstance(value, bytes | bytearray):
        return list(value)
    if isinstance(value, str | bool | int | float) or value is None:
        return value
    return [yaml_data(v) for v in value]


def dump_document(node: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """``{node: {ros__parameters: {...}}}``; dotted names nest as in ``ros2 param dump``."""
    params: dict[str, Any] = {}
    for name in sorted(values):
        *parents, leaf = name.split('.')
        where = params
        for part in parents:
            where = where.setdefault(part, {})
        where[leaf] = yaml_data(values[name])
    return {node: {'ros__parameters': params}}


#: ``call(method, argument)``: an ``AsyncParameterClient`` method's answer.
Call = Callable[[str, Any], Any]


def relay_handler(local: Any, executor: Any) -> Callable[[dict[str, Any]], dict[str, Any]]:
    """What ``fftsm run`` answers a relayed ``fftsm param`` request with: the same verbs,
    through its own node ``local`` and ``executor`` (fftsm_tools.live.relay)."""
    import contextlib
    import io

    from rclpy.parameter_client import AsyncParameterClient

    clients: dict[str, Any] = {}

    def handle(message: dict[str, Any]) -> dict[str, Any]:
        out = io.StringIO()
        try:
            verb = str(message['verb'])
            node = node_name(str(message['node']))
            timeout = float(message.get('timeout', DEFAULT_TIMEOUT_S))
            if verb not in VERBS:
                raise ToolsError(f'unknown verb {verb!r}')
            client = clients.get(node)
            if client is None:
                client = clients[node] = AsyncParameterClient(local, node)
            call = _caller(client, executor, node, time.monotonic() + timeout, timeout)
            with contextlib.redirect_stdout(out):
                code = VERBS[verb](call, node, str(message.get('name', '')),
                                   message.get('value'))
        except (ToolsError, KeyError, TypeError, ValueError) as err:
            return {'code': 2, 'stdout': out.getvalue(), 'stderr': f'fftsm param: {err}'}
        return {'code': code, 'stdout': out.getvalue(), 'stderr': ''}

    return handle


def _caller(client: Any, executor: Any, node: str, deadline: float, timeout: float) -> Call:
    """Wait for ``node``'s parameter services, then ``call(method, arg)`` on ``client``,
    each answer awaited within what is left of ``timeout`` (the request sent again while it
    goes unanswered: fftsm_tools.live.local_node.await_answer)."""
    while not client.services_are_ready():
        if time.monotonic() >= deadline:
            raise ToolsError(f'node {node!r} did not answer within {timeout:g} s (is it '
                             f'running, on ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID")}?)')
        executor.spin_once(timeout_sec=SPIN_SLICE_S)

    def call(method: str, argument: Any) -> Any:
        # (every parameter call may be repeated: setting a value twice leaves it set)
        answer = await_answer(executor, lambda: getattr(client, method)(argument), deadline)
        if answer is NO_ANSWER:
            raise ToolsError(f'node {node!r} did not answer {method} within {timeout:g} s')
        return answer

    return call


def with_client(node: str, timeout: float, body: Callable[[Call], int]) -> int:
    """Start rclpy, wait for ``node``'s parameter services, run ``body(call)``, shut down.

    ``call(method, *args)`` calls an ``AsyncParameterClient`` method and waits for the answer
    within what is left of ``timeout``.
    """
    loopback_defaults(os.environ)
    from rclpy.parameter_client import AsyncParameterClient

    deadline = time.monotonic() + timeout
    try:
        with local_node(f'fftsm_param_{os.getpid()}') as (local, executor):
            client = AsyncParameterClient(local, node)
            return body(_caller(client, executor, node, deadline, timeout))
    except KeyboardInterrupt:
        return 130


def _names(call: Call) -> list[str]:
    return sorted(call('list_parameters', None).result.names)


def _values(call: Call, names: Sequence[str]) -> list[Any]:
    return list(call('get_parameters', list(names)).values)


def _python(value_msg: Any) -> Any:
    from rclpy.parameter import parameter_value_to_python

    return yaml_data(parameter_value_to_python(value_msg))


def _list(call: Call, node: str, _name: str, _value: Any) -> int:
    for name in _names(call):
        print(name)
    return 0


def _get(call: Call, node: str, name: str, _value: Any) -> int:
    values = _values(call, [name])  # empty for an undeclared name
    label = TYPE_LABELS.get(int(values[0].type)) if values else None
    if label is None:
        print(f'Parameter not set: node {node} has no parameter {name!r}')
        return 1
    print(f'{label} {_python(values[0])}')
    return 0


def _set_value(call: Call, name: str, value: Any) -> str | None:
    """Set the declared parameter ``name``; the node's reason if it refuses, else None."""
    from rclpy.parameter import Parameter

    (result,) = call('set_parameters', [Parameter(name, value=value)]).results
    return None if result.successful else str(result.reason)


def _set(call: Call, node: str, name: str, value: Any) -> int:
    if not _values(call, [name]):  # rclpy's own answer names nothing ("...(s): []")
        print(f'Setting parameter failed: node {node} has no parameter {name!r} '
              f'(fftsm param list {node} lists them)')
        return 1
    reason = _set_value(call, name, value)
    if reason is None:
        print('Set parameter successful')
        return 0
    print(f'Setting parameter failed: {reason}')
    return 1


def _dump(call: Call, node: str, _name: str, _value: Any) -> int:
    names = _names(call)
    values = {n: _python(v) for n, v in zip(names, _values(call, names), strict=True)}
    print(yaml.safe_dump(dump_document(node, values), default_flow_style=None,
                         sort_keys=False), end='')
    return 0


#: ``fftsm param``'s verbs, ``(call, node, name, value) -> exit code``, each printing what
#: ``ros2 param`` prints.
VERBS: Mapping[str, Callable[[Call, str, str, Any], int]] = {
    'list': _list, 'get': _get, 'set': _set, 'dump': _dump,
}


class NodeParameters:
    """The parameters of running nodes, read and set through the launcher's own node
    ``local`` and ``executor`` (the live view's Parameters capability; call from the thread
    that spins ``executor``)."""

    def __init__(self, local: Any, executor: Any, timeout: float = DEFAULT_TIMEOUT_S) -> None:
        self._local = local
        self._executor = executor
        self._timeout = timeout
        self._clients: dict[str, Any] = {}

    def _call(self, node: str) -> Call:
        from rclpy.parameter_client import AsyncParameterClient

        client = self._clients.get(node)
        if client is None:
            client = self._clients[node] = AsyncParameterClient(self._local, node)
        return _caller(client, self._executor, node, time.monotonic() + self._timeout,
                       self._timeout)

    def get(self, node: str) -> dict[str, Any]:
        """Every parameter of ``node``, name -> value (Python types)."""
        call = self._call(node)
        names = _names(call)
        return {name: _python(value) for name, value in zip(names, _values(call, names),
                                                             strict=True)}

    def set(self, node: str, values: Mapping[str, Any]) -> dict[str, str]:
        """Set ``values`` on ``node``, one at a time as ``ros2 param set`` does; the reasons of
        those the node refused (an unknown name is refused by name)."""
        call = self._call(node)
        known = set(_names(call))
        refused = {}
        for name, value in values.items():
            reason = _set_value(call, name, value) if name in known else \
                f'node {node} has no parameter {name!r}'
            if reason is not None:
                refused[name] = reason
        return refused
