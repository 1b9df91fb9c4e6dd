"""``fftsm lifecycle``: the state of a managed node, and its transitions, over the standard
lifecycle services (``fftsm_tools.live.lifecycle``), as ``ros2 lifecycle`` does, for
machines without ros2cli.

Network as ``fftsm param``: loopback discovery unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` says
otherwise, ``ROS_DOMAIN_ID`` as set (0 if unset).

Exit codes: 0 done; 1 the node refused the transition (its log says why); 2 bad arguments, a
transition the node's state has not, or a node that does not answer within ``--timeout``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from fftsm_tools.errors import ToolsError

DEFAULT_TIMEOUT_S = 5.0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from fftsm_tools.live.lifecycle import TRANSITION_LABELS

    parser = sub.add_parser(
        'lifecycle', help='get the state of a managed node or take one of its transitions',
        description="A managed node's lifecycle over the standard lifecycle_msgs services, "
        'like ros2 lifecycle (no ros2cli needed). The controller node is one '
        '(docs/interfaces.md, Lifecycle). Discovery and ROS_DOMAIN_ID as fftsm param.')
    parser.add_argument('node', metavar='NODE', help='node name, with or without leading /')
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S,
                        help=f'seconds to wait for the node (default {DEFAULT_TIMEOUT_S:g})')
    verbs = parser.add_subparsers(title='verbs', metavar='VERB', required=True)
    verb = verbs.add_parser('get', parents=[common],
                            help='the current state, as "active [3]", and its transitions')
    verb.set_defaults(func=run, verb='get', transition='')
    verb = verbs.add_parser('set', parents=[common], help='take one transition')
    verb.add_argument('transition', metavar='TRANSITION', choices=TRANSITION_LABELS,
                      help=f'one of {", ".join(TRANSITION_LABELS)}')
    verb.set_defaults(func=run, verb='set')


def run(args: argparse.Namespace) -> int:
    from fftsm_tools.live.local_node import loopback_defaults, node_name

    try:
        node = node_name(args.node)
        if not args.timeout > 0:
            raise ToolsError(f'--timeout must be > 0 s, got {args.timeout!r}')
        loopback_defaults(os.environ)
        from fftsm_tools.live.lifecycle import LifecycleClient
        from fftsm_tools.live.local_node import local_node

        with local_node(f'fftsm_lifecycle_{os.getpid()}') as (local, executor):
            client = LifecycleClient(local, executor, node)
            return _VERBS[args.verb](client, args.transition,
                                     time.monotonic() + args.timeout)
    except ToolsError as err:
        print(f'fftsm lifecycle: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _get(client: Any, _transition: str, deadline: float) -> int:
    label, state_id = client.state(deadline)
    print(f'{label} [{state_id}]')
    print(f'transitions: {", ".join(client.transitions(deadline)) or "none"}')
    return 0


def _set(client: Any, transition: str, deadline: float) -> int:
    succeeded = client.change(transition, deadline)
    label, state_id = client.state(deadline)
    if succeeded:
        print(f'Transitioning successful: {label} [{state_id}]')
        return 0
    print(f'Transitioning failed: {client.node} refused {transition}, it is {label} '
          f'[{state_id}] (its log says why)')
    return 1


_VERBS = {'get': _get, 'set': _set}
