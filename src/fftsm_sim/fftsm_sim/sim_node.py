"""The simulator node: the Pinocchio free-floating plant behind ROS 2 topics.

Publishes ``/joint_states`` (stamped with simulation time), ``/clock`` (lockstep),
``/base/odom`` and ``/robot_description`` (the NOMINAL URDF); applies the latest valid command
of ``/effort_controller/commands``: every ``dt`` of wall time (``realtime``), or once the
command answering the state arrives (``lockstep``: results do not depend on machine load), with
zero torque after ``command_timeout`` without one (docs/architecture.md, "Modes of the
simulator"). A plant state that is no longer finite stops the simulation with an error naming
the time and the torque, and the node exits with code 1.

The node wires ROS-free classes, each unit-tested at fixed times, to rclpy and does what they
answer with the bytes and times it reads: the stepping rules and the watchdog
(:class:`~fftsm_sim.stepping.StepProtocol`), the start (:class:`~fftsm_sim.start_gate.StartGate`),
the hold for a recorder (:class:`~fftsm_sim.recorder_hold.RecorderHold`), a state's messages
(:class:`~fftsm_sim.state_messages.StateMessages`), the run's end
(:class:`~fftsm_sim.run_end.RunEnd`), /diagnostics (:mod:`~fftsm_sim.status`) and the
parameters (:mod:`~fftsm_sim.node_params`).
"""

from __future__ import annotations

import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from fftsm_msgs_py import cdr, contract, qos, runtime
from fftsm_msgs_py.diagnostics import DIAGNOSTICS, counters_message
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.loop_timing import LoopTiming
from fftsm_msgs_py.param_spec import real_names
from fftsm_msgs_py.recorder_link import RECORDER_STATUS, RecorderGate, recorders_in_sight
from fftsm_sim import status
from fftsm_sim.core import SimCore
from fftsm_sim.errors import SimError
from fftsm_sim.node_params import apply_timing, make_protocol, read_setup, review
from fftsm_sim.params import SIM_PARAMS, SIM_SPECS
from fftsm_sim.recorder_hold import RecorderHold, gated_topics
from fftsm_sim.run_end import RunEnd, end_step
from fftsm_sim.start_gate import StartGate
from fftsm_sim.state_messages import StateMessages
from fftsm_sim.stepping import Action

_THROTTLE_S = 1.0


#: At most this long (s) the node, about to exit, waits for its last status to be acknowledged.
FINAL_STATUS_WAIT_S = 2.0


class SimNode(Node):  # type: ignore[misc]  # (rclpy is read as Any: pyproject.toml)
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(contract.SIM_NODE, **kwargs)
        self._p: dict[str, Any] = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        runtime.keep_reals_real(self, *real_names(SIM_SPECS))  # (``-p duration:=2`` is a real)
        for spec in SIM_SPECS:
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        if unknown := runtime.unknown_overrides(self):
            raise SimError(f'unknown parameter(s) {unknown} (not declared by '
                           f'{contract.SIM_NODE}; see docs/sim_parameters.md)')
        p = {name: self.get_parameter(name).value for name in SIM_PARAMS}
        try:
            runtime.tune_process(self, p['cpu_affinity'], p['thread_priority'])
        except InterfaceError as err:
            raise SimError(str(err)) from err
        setup = read_setup(p)
        urdf, dt, duration = setup.robot.urdf, setup.dt, setup.duration
        self.robot = setup.robot
        self.core = SimCore(urdf, setup.config, dt, setup.robot.joints)
        self.lockstep = p['mode'] == 'lockstep'
        self._p = p
        self.done = Future()
        self.protocol = make_protocol(len(self.core.plant.joint_names), self.lockstep, p)
        self._counters = {'steps': 0, 'rejected_commands': 0}
        #: The step period and the step's execution time (wall s), on /diagnostics.
        self.timing = LoopTiming()
        self._end = RunEnd(end_step(duration, dt), p['exit_at_end'])
        self._start = StartGate(p['min_subscribers'], p['start_delay'], p['recorder_window'],
                                min_recorders=p['min_recorders'])
        self._t0_wall_ns = time.monotonic_ns()
        # The true state goes out beside the measured one only for a plant that is not ideal
        # between the law and the joints (paper cases: not at all). In lockstep, the next state
        # waits while the recorder is behind: the gate counts what this node publishes.
        self._truth = not self.core.config.ideal_io
        self._recorder = RecorderGate(gated_topics(self._truth),
                                      p['recorder_window'] if self.lockstep else 0)
        self._hold = RecorderHold(self._recorder, self.protocol)
        # The 1 kHz topics travel as CDR bytes (fftsm_msgs_py.cdr): no message objects per step.
        self._messages = StateMessages(self.core, self.lockstep, self._truth, p['odom_every'])
        self._pubs: dict[str, Any] = {}  # the per-step topics' publishers, each gated
        for topic, msg_type, profile in ((contract.JOINT_STATES, JointState, qos.STREAM_QOS),
                                         (contract.CLOCK, Clock, qos.CLOCK_QOS),
                                         (contract.BASE_ODOM, Odometry, qos.STREAM_QOS),
                                         (contract.TRUE_JOINT_STATES, JointState, qos.STREAM_QOS)):
            if self._truth or topic != contract.TRUE_JOINT_STATES:
                self._pubs[topic] = self.create_publisher(msg_type, topic, profile)
                self._recorder.watch(topic, self._pubs[topic].get_subscription_count)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        description = self.create_publisher(String, contract.ROBOT_DESCRIPTION,
                                            qos.ROBOT_DESCRIPTION_QOS)
        description.publish(String(data=urdf))
        self._command_sub = self.create_subscription(Float64MultiArray, contract.COMMANDS,
                                                     self._on_command, qos.STREAM_QOS, raw=True)
        self._status_sub = self.create_subscription(
            DiagnosticStatus, RECORDER_STATUS, self._on_recorder_status, qos.RECORDER_STATUS_QOS,
            raw=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_timer(0.01, self._gate)
        self.create_timer(0.5, self._publish_diagnostics)
        self._step_timer: Any = None
        self.get_logger().info(
            f'{p["mode"]} simulation of {setup.path.name}, dt = {dt} s, duration = '
            f'{duration if duration > 0 else "unbounded"} s; waiting for '
            f'{p["min_subscribers"]} subscriber(s) and a command publisher')

    # --- parameters and callbacks: check and store -------------------------------------------

    @property
    def counters(self) -> dict[str, int]:
        """The node's counters and the stepping protocol's, as /diagnostics reports them."""
        return status.counters({**self._counters, **self._hold.counters}, self.protocol.counters)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        reason = review((param.name, param.value) for param in params)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        for param in params:
            self._p[param.name] = param.value
        protocol = getattr(self, 'protocol', None)  # None while the node declares them
        if protocol is not None:
            apply_timing(protocol, self._p)
        return SetParametersResult(successful=True)

    def _on_command(self, data: bytes) -> None:
        protocol = self.protocol
        try:
            tau = cdr.float64_array_from_bytes(data, protocol.tau.size)
        except InterfaceError as err:
            self._counters['rejected_commands'] += 1
            self.get_logger().warning(f'command rejected, not applied '
                                      f'({self._counters["rejected_commands"]} so far): {err}',
                                      throttle_duration_sec=_THROTTLE_S)
            return
        if protocol.on_command(tau, self._now_ns(), time.monotonic()) is Action.ADVANCE:
            self._advance()

    def _on_recorder_status(self, data: bytes) -> None:
        ignored = self._hold.on_status(data, time.monotonic())
        if ignored is not None:
            self.get_logger().warning(f'recorder status ignored: {ignored}',
                                      throttle_duration_sec=_THROTTLE_S)
            return
        self._log_gate_news()
        if self._hold.held:
            self._publish_next()

    def _log_gate_news(self) -> None:
        for line in self._recorder.news():
            self.get_logger().warning(line)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.core.reset()
        self.protocol.reset()
        if self._start.started:
            self._publish_state()
        response.success, response.message = True, 'plant back to the initial state at t = 0'
        return response

    # --- time and start-up ----------------------------------------------------------------------

    def _now_ns(self) -> int:
        """The node clock (ns): sim time in lockstep, wall time since start in realtime."""
        return self.core.time_ns if self.lockstep else time.monotonic_ns() - self._t0_wall_ns

    def _gate(self) -> None:
        """Start once StartGate says so; then release a held state, and in lockstep watch for
        a missing answer."""
        if not self._start.started:
            check = self._start.check(
                time.monotonic(), self._pubs[contract.JOINT_STATES].get_subscription_count(),
                self._command_sub.get_publisher_count(), self._recorders(),
                self._hold.progress, self.count_publishers)
            if check.warning:
                self.get_logger().warning(check.warning)
            if check.start:
                self._begin()
            return
        if self._hold.held:  # (the recorder gone: nothing to wait for)
            self._publish_next(recorder_gone=self._status_sub is None
                               or self._status_sub.get_publisher_count() == 0)
            return
        if not self.lockstep:
            return
        action = self._hold.lockstep_tick(time.monotonic())
        if action is Action.RESEND:
            self._publish_state(resend=True)
        elif action is Action.ADVANCE:
            self.get_logger().warning('no command for this step: holding the previous one',
                                      throttle_duration_sec=_THROTTLE_S)
            self._advance()

    def _recorders(self) -> int:
        """The recorders in sight before the start: their status publishers, or their readers
        of /joint_states (recorders_in_sight)."""
        if self._status_sub is None:
            return 0
        readers = self.get_subscriptions_info_by_topic(contract.JOINT_STATES)
        return recorders_in_sight(self._status_sub.get_publisher_count(),
                                  (info.node_name for info in readers))

    def _begin(self) -> None:
        """Stepping begins: the first state goes out (and in real time the step timer)."""
        if not self._recorder.window:  # real time: the status served the start only
            self.destroy_subscription(self._status_sub)
            self._status_sub = None
        runtime.freeze_heap()  # no full collection of the set-up's objects while stepping
        if self.lockstep:  # (discovery is done: the loop comes first now)
            runtime.demote_event_threads()
        wall = time.monotonic()
        self._end.began(wall)
        self.get_logger().info(contract.SIM_STEPPING_LOG)
        # The watchdog counts from the start, and in real time the timer's grid.
        self.protocol.start(self._now_ns(), None if self.lockstep else wall)
        self._publish_state()
        if not self.lockstep:
            self._step_timer = self.create_timer(self.core.dt, self._advance)

    # --- the one step path ----------------------------------------------------------------------

    def _advance(self) -> None:
        """Apply the command for the current state, step the plant, publish the next state."""
        if self._end.failure:
            return
        if self._end.due(self.core.step_index):
            if not self.lockstep:  # (the end's tick on the grid: a stall before it counts)
                self.protocol.realtime_tick(time.monotonic(), self.core.dt, step=False)
            self._finish()
            return
        started = time.perf_counter()
        self.timing.tick(started)
        protocol = self.protocol
        if not self.lockstep:
            protocol.realtime_tick(time.monotonic(), self.core.dt)
        applied = protocol.torque_for_step(self._now_ns())
        if protocol.zero_torque:
            self.get_logger().warning('no valid command within command_timeout: zero torque',
                                      throttle_duration_sec=_THROTTLE_S)
        self.core.step(applied)
        self._counters['steps'] += 1
        self._publish_next()
        self.timing.execution_time.add(time.perf_counter() - started)

    def _publish_next(self, recorder_gone: bool = False) -> None:
        """Publish the state just reached, unless RecorderHold holds it for the recorder."""
        released = self._hold.offer(time.monotonic(), recorder_gone)
        if recorder_gone:
            self._log_gate_news()
        if released is None:
            return
        if released.stall_warning:
            self.get_logger().warning(released.stall_warning)
        try:
            self._publish_state()
        except InterfaceError as err:  # the codecs refuse a non-finite state
            self._diverged(err)

    def _publish_state(self, resend: bool = False) -> None:
        """The current state on its topics (StateMessages), each counted for the recorder."""
        for topic, data in self._messages.messages(self.protocol.applied, resend):
            self._pubs[topic].publish(data)
            self._recorder.published(topic)
        self.protocol.published(time.monotonic(), resend)

    def _diverged(self, err: InterfaceError) -> None:
        self._stop_stepping()
        line, code = self._end.diverge(self.core.time, str(err), self.protocol.applied.tolist())
        self.get_logger().error(line)
        self._publish_diagnostics()
        self._exit(code)

    def _stop_stepping(self) -> None:
        if self._step_timer is not None:
            self._step_timer.cancel()
        self.protocol.hold()

    def _finish(self) -> None:
        self._stop_stepping()
        line, code = self._end.finish(time.monotonic(), self.core.time, self.counters)
        self._publish_diagnostics()
        self.get_logger().info(line)
        self._exit(code)

    def _exit(self, code: int | None) -> None:
        if code is not None and not self.done.done():
            # The last status says how the run ended (finished, or diverged), which the report
            # of the bag reads: it reaches every reliable reader (the recorder's) before the
            # node exits. A recorder slowed by a loaded machine lost it when the process went,
            # and the report of a finished run said it was interrupted.
            self._diag_pub.wait_for_all_acked(Duration(seconds=FINAL_STATUS_WAIT_S))
            self.done.set_result(code)

    def _publish_diagnostics(self) -> None:
        values = status.status_values(self.counters, self.core.time, self.core.dt, self._end,
                                      self.protocol, self.timing, time.monotonic())
        self._diag_pub.publish(counters_message(
            self.get_fully_qualified_name(), 'fftsm_sim', values,
            status.status_message(self._end, self.protocol.zero_torque),
            self.get_clock().now().to_msg()))


def main(args: list[str] | None = None) -> int:
    return runtime.run_node(SimNode, args, 'sim_node')


if __name__ == '__main__':
    sys.exit(main())
