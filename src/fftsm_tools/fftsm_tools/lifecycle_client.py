"""A client of a managed node's standard lifecycle services (``lifecycle_msgs``), as
``ros2 lifecycle`` uses them, for ``fftsm lifecycle`` and ``fftsm run`` (docs/interfaces.md,
Lifecycle).

``NODE/get_state``, ``NODE/get_available_transitions`` and ``NODE/change_state`` (by the
transition's label: configure, activate, deactivate, cleanup, shutdown), each answer awaited
through the caller's own node and executor within a deadline.
"""

from __future__ import annotations

import time
from typing import Any

from fftsm_tools.errors import ToolsError

#: Longest blocking slice of the executor (s).
SPIN_SLICE_S = 0.05
#: The transitions' labels, as ``lifecycle_msgs/Transition`` and the node's log name them.
TRANSITION_LABELS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')


class LifecycleClient:
    """The lifecycle services of the node ``node`` (fully qualified), called through
    ``local`` (an rclpy node) spun by ``executor``."""

    def __init__(self, local: Any, executor: Any, node: str) -> None:
        from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

        self.node = node
        self._executor = executor
        self._get = local.create_client(GetState, f'{node}/get_state')
        self._available = local.create_client(GetAvailableTransitions,
                                              f'{node}/get_available_transitions')
        self._change = local.create_client(ChangeState, f'{node}/change_state')

    def _call(self, client: Any, request: Any, deadline: float) -> Any:
        while not client.service_is_ready():
            if time.monotonic() >= deadline:
                raise ToolsError(f'node {self.node!r} has no lifecycle service '
                                 f'{client.srv_name} (is it running, and a managed node?)')
            self._executor.spin_once(timeout_sec=SPIN_SLICE_S)
        future = client.call_async(request)
        while not future.done():
            left = deadline - time.monotonic()
            if left <= 0:
                raise ToolsError(f'node {self.node!r} did not answer {client.srv_name} in time')
            self._executor.spin_until_future_complete(future, timeout_sec=min(left, 0.1))
        return future.result()

    def state(self, deadline: float) -> tuple[str, int]:
        """The node's current state: its label and id (``lifecycle_msgs/State``)."""
        from lifecycle_msgs.srv import GetState

        answer = self._call(self._get, GetState.Request(), deadline)
        return str(answer.current_state.label), int(answer.current_state.id)

    def transitions(self, deadline: float) -> list[str]:
        """The labels of the transitions the node's current state has."""
        from lifecycle_msgs.srv import GetAvailableTransitions

        answer = self._call(self._available, GetAvailableTransitions.Request(), deadline)
        return sorted({str(t.transition.label) for t in answer.available_transitions})

    def change(self, transition: str, deadline: float) -> bool:
        """Take ``transition`` (a label); whether the node reports success.

        Raises:
            ToolsError: an unknown label, or one the node's current state has not (with the
                state and the transitions it has), or no answer by ``deadline``.
        """
        from lifecycle_msgs.srv import ChangeState

        if transition not in TRANSITION_LABELS:
            raise ToolsError(f'unknown transition {transition!r}; expected one of '
                             f'{list(TRANSITION_LABELS)}')
        available = self.transitions(deadline)
        if transition not in available:
            label, _ = self.state(deadline)
            raise ToolsError(f'{self.node} is {label}: it has no transition {transition!r} '
                             f'(it has {", ".join(available) or "none"})')
        request = ChangeState.Request()
        request.transition.label = transition
        return bool(self._call(self._change, request, deadline).success)
