"""The benchmarks' view of the stack: the latest /diagnostics counters of each node.

A node of its own in the benchmark process, on the EventsExecutor, spun in slices. It
subscribes to /diagnostics only: a reader of the 1 kHz topics would cost the simulator a
delivery per state and take CPU from the nodes being measured.
"""

from __future__ import annotations

import os
import time
from pathlib import Path


def steal_seconds() -> float:
    """CPU time the hypervisor gave to other guests so far, summed over this VM's CPUs (s): the
    ``steal`` column of /proc/stat. A real-time step cannot be met while its CPU is stolen, so
    the benchmarks print this over each real-time run beside the missed steps."""
    fields = Path('/proc/stat').read_text().split('\n', 1)[0].split()
    return int(fields[8]) / os.sysconf('SC_CLK_TCK') if len(fields) > 8 else 0.0


class DiagnosticsWatch:
    """``latest[name]``: the counters of the node whose fully qualified name is ``name``."""

    def __init__(self, node_name: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor

        rclpy.init()
        self.node = rclpy.create_node(node_name)
        self.latest: dict[str, dict[str, str]] = {}

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                self.latest[status.name] = {kv.key: kv.value for kv in status.values}

        self.node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)

    def counters(self, node: str) -> dict[str, str]:
        """The latest counters of ``node`` (e.g. 'sim_node'); empty before the first."""
        return self.latest.get(f'/{node}', {})

    def get(self, node: str, key: str, default: str = 'nan') -> str:
        return self.counters(node).get(key, default)

    def spin(self, seconds: float) -> None:
        from rclpy.task import Future

        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_until_future_complete(Future(), timeout_sec=min(0.1, left))

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()
