"""A node of the tools' own for a short call into the running stack (``fftsm param``,
``fftsm lifecycle``): rclpy on a context of its own, without signal handlers, parameter
services or rosout, spun by an EventsExecutor, and shut down on exit.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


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
