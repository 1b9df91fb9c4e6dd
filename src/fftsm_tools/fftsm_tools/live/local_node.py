"""A node of the tools' own for a short call into the running stack (``fftsm param``,
``fftsm lifecycle``): rclpy on a context of its own, without signal handlers, parameter
services or rosout, spun by an EventsExecutor, and shut down on exit; and the wait for a
service's answer that every such call uses (:func:`await_answer`). Also the environment such
a node starts in (:func:`loopback_defaults`) and the name of the node it calls
(:func:`node_name`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, MutableMapping
from contextlib import contextmanager
from typing import Any

from fftsm_tools.errors import ToolsError


def loopback_defaults(environ: MutableMapping[str, str]) -> None:
    """Loopback discovery unless the user chose otherwise; domain 0 unless set."""
    if not environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'):
        environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if not environ.get('ROS_DOMAIN_ID'):
        environ['ROS_DOMAIN_ID'] = '0'


def node_name(text: str) -> str:
    """``controller_node`` or ``/ns/controller_node`` -> the fully qualified name."""
    name = text.strip()
    if not name.strip('/') or ' ' in name or '//' in name or name.endswith('/'):
        raise ToolsError(f'NODE must be a node name like controller_node, got {text!r}')
    return name if name.startswith('/') else f'/{name}'


@contextmanager
def local_node(name: str) -> Iterator[tuple[Any, Any]]:
    """rclpy on a context of its own (no signal handlers) with one node ``name`` and its
    EventsExecutor, shut down on exit."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    local = executor = None
    try:
        local = Node(name, context=context, start_parameter_services=False,
                     enable_rosout=False)
        executor = EventsExecutor(context=context)
        executor.add_node(local)
        yield local, executor
    finally:
        if executor is not None:
            executor.shutdown()
        if local is not None:
            local.destroy_node()
        rclpy.try_shutdown(context=context)


#: How long a request may go unanswered before :func:`await_answer` sends it again (s); the
#: wait doubles with each resend.
RESEND_AFTER_S = 1.0
#: Longest blocking slice of the executor while an answer is awaited (s).
SPIN_SLICE_S = 0.05


class ResendSchedule:
    """When an unanswered request is due to be sent again: :data:`RESEND_AFTER_S` after it
    was first sent, then twice the previous wait after each re-send (monotonic s)."""

    def __init__(self, sent: float) -> None:
        self.wait = RESEND_AFTER_S
        self.due = sent + self.wait  #: when to send again if still unanswered

    def sent_again(self, now: float) -> None:
        """The request went out again at ``now``: the next wait is twice the last."""
        self.wait *= 2
        self.due = now + self.wait


def await_answer(executor: Any, send: Callable[[], Any], deadline: float, *,
                 on_silence: Callable[[Callable[[], None]], Any] | None = None) -> Any:
    """The result of the request that ``send()`` makes (it returns the rclpy future), spinning
    ``executor`` until an answer or ``deadline`` (``time.monotonic()``); ``NO_ANSWER`` then.

    A request that stays unanswered for :data:`RESEND_AFTER_S` (then twice that, and so on) is
    sent again, and the first answer to any of the copies is the result. A service call
    through Fast DDS can go unanswered for good although the service is ready
    (docs/interfaces.md, "Calls into a running stack"): the server sends its reply only once it
    has matched the client's reply reader, and gives up after 100 ms; and a request goes only
    to the servers matched when it is sent, which may be a node that has just died. A call
    that may not simply be repeated gives ``on_silence(send_again)`` instead, called at those
    moments: a return other than ``NO_ANSWER`` is the result; it may call ``send_again()``.
    """
    futures: list[Any] = []

    def send_again() -> None:
        futures.append(send())

    send_again()
    schedule = ResendSchedule(time.monotonic())
    while True:
        for future in futures:
            if future.done():
                return future.result()
        now = time.monotonic()
        if now >= deadline:
            return NO_ANSWER
        if now >= schedule.due:
            if on_silence is None:
                send_again()
            else:
                settled = on_silence(send_again)
                if settled is not NO_ANSWER:
                    return settled
            schedule.sent_again(time.monotonic())
            continue
        executor.spin_once(timeout_sec=min(SPIN_SLICE_S, deadline - now, schedule.due - now))


class _NoAnswer:
    def __repr__(self) -> str:
        return 'NO_ANSWER'


#: What :func:`await_answer` returns when no answer came by the deadline.
NO_ANSWER: Any = _NoAnswer()


def destroyable_subscription_options() -> dict[str, Any]:
    """``create_subscription`` keywords for a subscription destroyed while an EventsExecutor spins.

    No middleware event handlers: rclpy gives every subscription an incompatible-QoS and an
    incompatible-type handler by default, and an event still queued for a destroyed
    subscription crashes the EventsExecutor (a segfault, or ``InvalidHandle``;
    ``scripts/stress_resubscribe.py`` shows it). The recorder and the live view create and
    destroy subscriptions as they run, and find incompatible publishers themselves.
    """
    from rclpy.event_handler import SubscriptionEventCallbacks

    return {'event_callbacks': SubscriptionEventCallbacks(use_default_callbacks=False)}
