"""A client of a managed node's standard lifecycle services (``lifecycle_msgs``), as
``ros2 lifecycle`` uses them, for ``fftsm lifecycle`` and ``fftsm run`` (docs/interfaces.md,
Lifecycle).

``NODE/get_state``, ``NODE/get_available_transitions`` and ``NODE/change_state`` (by the
transition's label: configure, activate, deactivate, cleanup, shutdown), each answer awaited
through the caller's own node and executor within a deadline. The two queries are sent again
while they go unanswered (fftsm_tools.live.local_node.await_answer); a transition is not sent twice
blindly: the node's state tells first whether it has been taken.
"""

from __future__ import annotations

import time
from typing import Any

from fftsm_tools.errors import ToolsError
from fftsm_tools.live.local_node import NO_ANSWER, SPIN_SLICE_S, await_answer

#: The transitions' labels, as ``lifecycle_msgs/Transition`` and the node's log name them.
TRANSITION_LABELS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')
#: The state each transition ends in when it succeeds (the lifecycle's primary states).
GOAL_STATES = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
               'cleanup': 'unconfigured', 'shutdown': 'finalized'}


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

    def _ready(self, client: Any, deadline: float) -> None:
        while not client.service_is_ready():
            if time.monotonic() >= deadline:
                raise ToolsError(f'node {self.node!r} has no lifecycle service '
                                 f'{client.srv_name} (is it running, and a managed node?)')
            self._executor.spin_once(timeout_sec=SPIN_SLICE_S)

    def _unanswered(self, client: Any) -> ToolsError:
        return ToolsError(f'node {self.node!r} did not answer {client.srv_name} in time')

    def _call(self, client: Any, request: Any, deadline: float) -> Any:
        """A query's answer (sent again while unanswered)."""
        self._ready(client, deadline)
        answer = await_answer(self._executor, lambda: client.call_async(request), deadline)
        if answer is NO_ANSWER:
            raise self._unanswered(client)
        return answer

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
        goal = GOAL_STATES[transition]
        self._ready(self._change, deadline)

        def taken(send_again: Any) -> Any:  # unanswered: has the node taken it? else resend
            if self.state(deadline)[0] == goal:
                return True
            send_again()
            return NO_ANSWER

        answer = await_answer(self._executor, lambda: self._change.call_async(request),
                              deadline, on_silence=taken)
        if answer is NO_ANSWER:
            raise self._unanswered(self._change)
        if answer is True:
            return True
        # A copy sent again after the node had taken the first one is refused: the state says.
        return bool(answer.success) or self.state(deadline)[0] == goal
