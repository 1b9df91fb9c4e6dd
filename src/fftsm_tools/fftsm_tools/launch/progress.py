"""The launcher's own node: the run's progress from the simulator's /diagnostics, the
controller's refusal or divergence, the parameter relay of ``fftsm param``, the live view,
and the controller's deactivation on Ctrl-C."""

from __future__ import annotations

import sys
import time
from typing import Any

from fftsm_tools.errors import ToolsError

PROGRESS_LINE_PERIOD_S = 5.0
#: Wall seconds the launcher gives the controller to deactivate on Ctrl-C.
DEACTIVATE_TIMEOUT_S = 3.0


class Progress:
    """Simulation progress from the simulator's /diagnostics (sim_time_s): a tqdm bar on a
    terminal, a plain line every PROGRESS_LINE_PERIOD_S elsewhere (a pipe, a CI log)."""

    def __init__(self, duration: float, enabled: bool, relay_domain: int | None = None,
                 live_port: int | None = None) -> None:
        self.duration = duration
        self._live_port = live_port  # serve a Foxglove live view on it (--foxglove)
        self._live: Any = None
        self.sim_time = 0.0
        self.sim_counters: dict[str, str] | None = None  # the simulator's latest diagnostics
        self.stepping = False  # the simulator's diagnostics say it has begun stepping
        self.refusal = ''  # the controller's diagnostics say why it refused its robot
        self.divergence: Any = None  # the controller's, once its diagnostics say it diverged
        self.enabled = enabled
        self._relay_domain = relay_domain  # serve fftsm param calls of this domain
        self._relay: Any = None
        self._lines = enabled and not sys.stderr.isatty()
        self._next_line = time.monotonic() + PROGRESS_LINE_PERIOD_S
        self._bar: Any = None
        self._node: Any = None
        self._executor: Any = None

    def start(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray

        from fftsm_msgs_py.contract import CONTROLLER_NODE, DESCRIPTION_REJECTED
        from fftsm_msgs_py.diagnostics import DIAGNOSTICS, counters_from_message

        rclpy.init(args=[], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        from rclpy.experimental import EventsExecutor

        self._node = rclpy.create_node('fftsm_run_progress')

        from fftsm_msgs_py.divergence import Divergence

        def on_diag(msg: DiagnosticArray) -> None:
            controller = counters_from_message(msg, '/controller_node')
            if controller and self.divergence is None:
                self.divergence = Divergence.from_fields(controller)
            counters = counters_from_message(msg, '/sim_node')
            if counters:
                self.sim_counters = counters
            if counters and 'sim_time_s' in counters:
                self.sim_time = float(counters['sim_time_s'])
                self.stepping = self.stepping or 'wall_time_s' in counters
            for status in msg.status:  # (a model it refused: the simulator never starts)
                if status.name == f'/{CONTROLLER_NODE}' and \
                        status.message.startswith(DESCRIPTION_REJECTED):
                    self.refusal = f'{CONTROLLER_NODE}: {status.message}'

        self._node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diag, 10)
        self._executor = EventsExecutor()
        self._executor.add_node(self._node)
        if self._relay_domain is not None:
            from fftsm_tools.live.params import relay_handler
            from fftsm_tools.live.relay import Relay, socket_path

            try:
                self._relay = Relay(socket_path(self._relay_domain),
                                    relay_handler(self._node, self._executor))
            except OSError as err:  # fftsm param then joins the graph itself
                print(f'fftsm run: no parameter relay ({err}); fftsm param will use DDS',
                      file=sys.stderr)
        if self._live_port is not None:
            from fftsm_tools.live.params import NodeParameters
            from fftsm_tools.live.view import LiveView

            try:
                self._live = LiveView(self._node, self._live_port, parameters=NodeParameters(
                    self._node, self._executor))
            except Exception as err:  # (foxglove's own error types) the run goes on without it
                print(f'fftsm run: no live view on port {self._live_port}: {err}',
                      file=sys.stderr)
            else:
                print(f'fftsm run: live view for the Foxglove app on '
                      f'ws://127.0.0.1:{self._live.port}', file=sys.stderr)
        if self.enabled and not self._lines:
            from tqdm import tqdm

            self._bar = tqdm(total=self.duration, unit='sim s', desc='fftsm run',
                             bar_format='{l_bar}{bar}| {n:.2f}/{total:.2f} sim s '
                             '[{elapsed}<{remaining}]')

    def poll(self, seconds: float) -> None:
        from rclpy.task import Future

        if self._executor is None:
            time.sleep(seconds)
            return
        if self._live is not None:
            self._live.poll()
        if self._relay is None:
            self._executor.spin_until_future_complete(Future(), timeout_sec=seconds)
        else:  # slices, so that a relayed fftsm param call waits 20 ms at most
            end = time.monotonic() + seconds
            while (left := end - time.monotonic()) > 0:
                self._executor.spin_until_future_complete(Future(), timeout_sec=min(left, 0.02))
                self._relay.serve()
        if self._bar is not None:
            self._bar.n = min(self.sim_time, self.duration)
            self._bar.refresh()
        elif self._lines and time.monotonic() >= self._next_line:
            self._next_line = time.monotonic() + PROGRESS_LINE_PERIOD_S
            print(f'fftsm run: t = {min(self.sim_time, self.duration):.2f} of '
                  f'{self.duration:g} sim s', file=sys.stderr, flush=True)

    def deactivate_controller(self, timeout: float = DEACTIVATE_TIMEOUT_S) -> str:
        """Deactivate the controller through its lifecycle services (it sends one zero-torque
        command and stops commanding): what came of it, in words ('' when it was not
        active)."""
        if self._node is None:
            return ''
        from fftsm_msgs_py.contract import CONTROLLER_NODE
        from fftsm_tools.live.lifecycle import LifecycleClient

        client = LifecycleClient(self._node, self._executor, f'/{CONTROLLER_NODE}')
        deadline = time.monotonic() + timeout
        try:
            label, _ = client.state(deadline)
            if label != 'active':
                return ''
            if client.change('deactivate', deadline):
                return 'the controller is deactivated (one zero-torque command)'
            return 'the controller refused to deactivate (its log says why)'
        except ToolsError as err:
            return f'the controller was not deactivated: {err}'

    def close(self) -> None:
        import rclpy

        if self._bar is not None:
            self._bar.close()
        if self._relay is not None:
            self._relay.close()
        if self._live is not None:
            self._live.close()
        if self._executor is not None:
            self._executor.shutdown()
            self._node.destroy_node()
            rclpy.try_shutdown()
