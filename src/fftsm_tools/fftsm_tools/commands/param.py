"""``fftsm param``: list, get, set and dump the parameters of a running node over the standard
parameter services (``rclpy.parameter_client.AsyncParameterClient``), as ``ros2 param`` does,
for machines without ros2cli.

Network: before rclpy starts, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set to ``LOCALHOST`` if the
user has not set it (an explicit setting is kept), and ``ROS_DOMAIN_ID`` is kept as set, 0 (the
ROS default) if unset. So by default the command talks to the nodes of this machine only.

Exit codes: 0 done; 1 the node refused the change, or has no such parameter; 2 bad arguments or
a node that does not answer within ``--timeout``. The verbs and the parameter client are
:mod:`fftsm_tools.live.params`; this module is the command line around them.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any

import yaml

from fftsm_tools.errors import ToolsError
from fftsm_tools.live.local_node import loopback_defaults, node_name
from fftsm_tools.live.params import DEFAULT_TIMEOUT_S, VERBS, with_client


def parse_value(text: str) -> Any:
    """VALUE as YAML: ``1`` int, ``1.5`` / ``1e-3`` float, ``true`` bool, ``text`` str, or a
    list of one of these (integers in a list with floats become floats)."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if isinstance(value, str):
        return _number_or_text(value)
    if isinstance(value, bool | int | float):
        return value
    if isinstance(value, list):
        items = [_number_or_text(v) if isinstance(v, str) else v for v in value]
        if not items:
            raise ToolsError(f'VALUE {text!r} is an empty list: its type is unknown')
        if all(isinstance(v, bool) for v in items) or all(isinstance(v, str) for v in items):
            return items
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in items):
            return items if all(isinstance(v, int) for v in items) else [float(v)
                                                                          for v in items]
        raise ToolsError(f'VALUE {text!r} mixes types; a list must hold only booleans, '
                         'only numbers or only strings')
    if value is None or isinstance(value, dict):
        raise ToolsError(f'VALUE must be a number, boolean, string or list, got {text!r}')
    return text  # dates and other YAML types: the text as written


def _number_or_text(text: str) -> Any:
    """PyYAML reads ``1e-3`` (no dot) as text; take it as the number it is."""
    try:
        number = float(text)
    except ValueError:
        return text
    return number if math.isfinite(number) else text


def register(sub: Any) -> None:
    parser = sub.add_parser(
        'param', help='list, get, set or dump the parameters of a running node',
        description="A running node's parameters over the standard parameter services, like "
        "ros2 param (no ros2cli needed). Discovery stays on this machine unless "
        'ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise; ROS_DOMAIN_ID as set (default 0). '
        'See docs/reports.md.')
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('node', metavar='NODE', help='node name, with or without leading /')
    common.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S,
                        help=f'seconds to wait for the node (default {DEFAULT_TIMEOUT_S:g})')
    common.add_argument('--dds', action='store_true',
                        help='always join the DDS graph; by default a running fftsm run of '
                        'this ROS_DOMAIN_ID makes the call for you (faster, and no discovery '
                        'burst on its nodes; see docs/reports.md)')
    verbs = parser.add_subparsers(title='verbs', metavar='VERB', required=True)
    verb = verbs.add_parser('list', parents=[common], help='parameter names, sorted')
    verb.set_defaults(func=run, verb='list')
    verb = verbs.add_parser('get', parents=[common], help='one value with its type')
    verb.add_argument('name', metavar='NAME')
    verb.set_defaults(func=run, verb='get')
    verb = verbs.add_parser('set', parents=[common], help='set one value (VALUE is YAML)')
    verb.add_argument('name', metavar='NAME')
    verb.add_argument('value', metavar='VALUE',
                      help='YAML: 2, 1.5, true, text, [0.8, 0.3, 2.0]; integers stay integers')
    verb.set_defaults(func=run, verb='set')
    verb = verbs.add_parser('dump', parents=[common],
                            help='every parameter as a ROS params YAML file')
    verb.set_defaults(func=run, verb='dump')


def run(args: argparse.Namespace) -> int:
    try:
        node = node_name(args.node)
        if not args.timeout > 0:
            raise ToolsError(f'--timeout must be > 0 s, got {args.timeout!r}')
        value = parse_value(args.value) if args.verb == 'set' else None
        name = getattr(args, 'name', '')
        if not args.dds:
            loopback_defaults(os.environ)
            from fftsm_tools.live.relay import request, socket_path

            answer = request(socket_path(os.environ['ROS_DOMAIN_ID']), {
                'verb': args.verb, 'node': node, 'name': name, 'value': value,
                'timeout': args.timeout})
            if answer is not None:  # a running fftsm run of this domain made the call
                print(answer.get('stdout', ''), end='')
                if answer.get('stderr'):
                    print(answer['stderr'], file=sys.stderr)
                return int(answer.get('code', 2))
        return with_client(node, args.timeout, lambda call: VERBS[args.verb](
            call, node, name, value))
    except ToolsError as err:
        print(f'fftsm param: {err}', file=sys.stderr)
        return 2

