"""How every fftsm node runs: init, EventsExecutor spun with a finite timeout, clean shutdown.

In rclpy 7.1.6 ``spin()`` and ``spin_once()`` without a timeout hang at 100 % CPU and ignore
signals, so the executor is always spun in short slices; SIGINT/SIGTERM end the loop through
``KeyboardInterrupt``/``ExternalShutdownException`` and the process exits 0.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

#: Longest blocking slice of the executor (s): bounds the reaction time to a signal.
SPIN_SLICE_S = 0.1


def run_node(factory: Callable[[], Any], args: Sequence[str] | None = None,
             prog: str = 'node') -> int:
    """``rclpy.init``, build the node, spin until shutdown (or the node's ``done`` future
    completes), destroy, shut down. A ``ValueError`` while building (our packages' errors and
    rejected start-up parameters) is printed as one line and gives exit code 2."""
    import rclpy
    from rclpy.exceptions import InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future

    rclpy.init(args=None if args is None else list(args))
    node = None
    code = 0
    try:
        node = factory()
        executor = EventsExecutor()
        executor.add_node(node)
        done: Future = getattr(node, 'done', None) or Future()
        while rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=SPIN_SLICE_S)
        code = int(done.result() or 0) if done.done() else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, InvalidParameterValueException) as err:
        print(f'{prog}: {err}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
