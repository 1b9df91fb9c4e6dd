"""The simulator node: the Pinocchio free-floating plant behind ROS 2 topics.

Publishes ``/joint_states`` (stamped with simulation time), ``/clock`` (lockstep),
``/base/odom`` and ``/robot_description`` (the NOMINAL URDF); applies the latest valid command
of ``/effort_controller/commands``. Modes (parameter ``mode``):

- ``realtime``: a wall-clock timer steps the plant every ``dt``; a step whose command has not
  arrived is a counted miss and the previous command is held.
- ``lockstep``: publish state k and /clock, wait for the command answering it (re-sending the
  state after ``lockstep_timeout`` of wall time; a controller that has been answering is
  waited for ``lockstep_patience``, then after ``lockstep_retries`` re-sends the step is a
  counted miss), then step. Results do not depend on machine load.

Watchdog (both modes): once ``command_timeout`` of the node's clock (sim time in lockstep) has
passed since the latest valid command, the plant gets zero torque, with a throttled warning and
a counter. The clock is integer nanoseconds, so in lockstep a command is held for exactly
``round(command_timeout / dt)`` steps whatever the rounding of ``k * dt``.

Those rules live in the ROS-free :class:`fftsm_sim.stepping.StepProtocol` (unit-tested at fixed
times); this node moves the bytes and calls it with the times it reads.

A plant state that is no longer finite (the closed loop diverged) stops the simulation with an
error naming the time and the torque, and the node exits with code 1.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import (
    JointStateWriter,
    OdometryWriter,
    clock_bytes,
    float64_array_from_bytes,
)
from fftsm_msgs_py.diagnostics import DIAGNOSTICS, counters_message
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.loop_timing import LoopTiming
from fftsm_msgs_py.param_spec import real_names
from fftsm_msgs_py.qos import (
    CLOCK_QOS,
    RECORDER_STATUS_QOS,
    ROBOT_DESCRIPTION_QOS,
    STREAM_QOS,
)
from fftsm_msgs_py.recorder_link import (
    RECORDER_STATUS,
    RecorderGate,
    TopicProgress,
    unmatched_topics,
)
from fftsm_msgs_py.runtime import (
    freeze_heap,
    keep_reals_real,
    run_node,
    tune_process,
    unknown_overrides,
)
from fftsm_msgs_py.scenario_files import read_scenario
from fftsm_sim.core import SimCore
from fftsm_sim.errors import SimError
from fftsm_sim.params import SIM_PARAMS, SIM_SPECS, check_sim_value
from fftsm_sim.plant_config import parse_plant_config
from fftsm_sim.robot import Robot, compose, parse_robot, resolve_urdf
from fftsm_sim.stepping import Action, StepProtocol

_THROTTLE_S = 1.0
#: A recorder silent this long (wall s) is taken to be descheduled: the step is not given up.
_RECORDER_QUIET_S = 0.1
#: The simulator's own topics and the rcl ones: what the recorder writes of the others tells
#: whether it is catching up with the controller.
_OWN_TOPICS = frozenset({*contract.published_by(contract.SIM_NODE), DIAGNOSTICS,
                         contract.PARAMETER_EVENTS, '/rosout'})
#: The order of the counters in /diagnostics and the final log line.
_COUNTER_ORDER = ('steps', 'missed_commands', 'rejected_commands', 'watchdog_trips',
                  'state_resends', 'stale_commands', 'recorder_holds', 'recorder_stalls',
                  'skipped_periods')
#: How long (wall s) to wait at start for a recorder to match every publisher it records.
_RECORDER_START_TIMEOUT_S = 10.0


class SimNode(Node):  # type: ignore[misc]  # (rclpy is read as Any: pyproject.toml)
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(contract.SIM_NODE, **kwargs)
        self._p: dict[str, Any] = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        keep_reals_real(self, *real_names(SIM_SPECS))  # (``-p duration:=2`` is a real)
        for spec in SIM_SPECS:
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        unknown = unknown_overrides(self)
        if unknown:
            raise SimError(f'unknown parameter(s) {unknown} (not declared by '
                           f'{contract.SIM_NODE}; see docs/sim_parameters.md)')
        p = {name: self.get_parameter(name).value for name in SIM_PARAMS}
        try:
            tune_process(self, p['cpu_affinity'], p['thread_priority'])
        except InterfaceError as err:
            raise SimError(str(err)) from err
        try:
            path, document = read_scenario(p['scenario'])
            doc: Any = document  # (unvalidated YAML: what is not a scenario is refused below)
            if p['urdf_path'] and doc.get('robot') is not None:
                raise SimError('the scenario names its robot (robot.urdf): leave urdf_path '
                               f"empty, got {p['urdf_path']!r}")
            robot = parse_robot(doc.get('robot'), path.parent)
            if p['urdf_path']:  # the URDF as it is, every movable joint controlled
                file = resolve_urdf(p['urdf_path'], None, 'urdf_path')
                urdf, joints = compose(file.read_text(encoding='utf-8'), {}, None, None,
                                       f'urdf_path ({file.name})')
                robot = Robot(urdf, joints, str(file))
            config = parse_plant_config(doc['plant'], n=robot.n)
            dt = float(p['dt'] or doc['dt'])
            duration = float(doc['duration'] if p['duration'] < 0 else p['duration'])
        except (InterfaceError, SimError, KeyError, TypeError) as err:
            raise SimError(f"scenario {p['scenario']!r}: {err}") from err
        urdf = robot.urdf
        self.robot = robot
        self.core = SimCore(urdf, config, dt, robot.joints)
        self.lockstep = p['mode'] == 'lockstep'
        self.end_step = round(duration / dt) if duration > 0 else None
        self._p = p
        self.done = Future()
        self.protocol = StepProtocol(
            len(self.core.plant.joint_names), self.lockstep,
            round(p['command_timeout'] * 1e9), p['lockstep_timeout'], p['lockstep_retries'],
            p['lockstep_patience'])
        self._counters = {'steps': 0, 'rejected_commands': 0, 'recorder_holds': 0,
                          'recorder_stalls': 0}
        #: The step period and the step's execution time (wall s), on /diagnostics.
        self.timing = LoopTiming()
        self._failure = ''  # why the simulation stopped early (diverged), '' while it runs
        self._started = False
        self._ready_since: float | None = None
        self._t0_wall_ns = time.monotonic_ns()
        self._stepping_wall: list[float] = []  # monotonic s of the first step [, of the end]
        # Lockstep with a recorder: hold the next state while the recorder is behind
        # (fftsm_msgs_py.recorder_link); the gate counts what this node publishes.
        # The true state goes out beside the measured one only for a plant that is not ideal
        # between the law and the joints (paper cases: not at all).
        self._truth = not self.core.config.ideal_io
        self._recorder = RecorderGate(
            tuple(t for t in contract.published_by(contract.SIM_NODE, per_step=True)
                  if self._truth or t != contract.TRUE_JOINT_STATES),
            p['recorder_window'] if self.lockstep else 0)
        self._recorder_progress: dict[str, TopicProgress] | None = None
        self._held = False  # the next state waits for the recorder
        # The recorder's count of the topics that are not the simulator's own, and when it
        # last changed (wall s): while it does, the controller may be waiting for it.
        self._others_recorded = 0
        self._others_written_wall = -math.inf
        self._recorder_wait_since: float | None = None

        self._state_pub = self.create_publisher(JointState, contract.JOINT_STATES, STREAM_QOS)
        self._clock_pub = self.create_publisher(Clock, contract.CLOCK, CLOCK_QOS)
        self._odom_pub = self.create_publisher(Odometry, contract.BASE_ODOM, STREAM_QOS)
        self._truth_pub = None if not self._truth else \
            self.create_publisher(JointState, contract.TRUE_JOINT_STATES, STREAM_QOS)
        for topic, publisher in ((contract.JOINT_STATES, self._state_pub),
                                 (contract.CLOCK, self._clock_pub),
                                 (contract.BASE_ODOM, self._odom_pub),
                                 (contract.TRUE_JOINT_STATES, self._truth_pub)):
            if publisher is not None:
                self._recorder.watch(topic, publisher.get_subscription_count)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        description = self.create_publisher(String, contract.ROBOT_DESCRIPTION,
                                            ROBOT_DESCRIPTION_QOS)
        description.publish(String(data=urdf))
        # The 1 kHz topics travel as CDR bytes (fftsm_msgs_py.cdr): no message objects per step.
        self._command_sub = self.create_subscription(Float64MultiArray, contract.COMMANDS,
                                                     self._on_command, STREAM_QOS, raw=True)
        self._state_writer = JointStateWriter(self.core.plant.joint_names)
        self._status_sub = self.create_subscription(
            DiagnosticStatus, RECORDER_STATUS, self._on_recorder_status, RECORDER_STATUS_QOS,
            raw=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self._odom_writer = OdometryWriter()
        self._gate_timer = self.create_timer(0.01, self._gate)
        self.create_timer(0.5, self._publish_diagnostics)
        self._step_timer: Any = None
        self.get_logger().info(
            f'{p["mode"]} simulation of {path.name}, dt = {dt} s, duration = '
            f'{duration if duration > 0 else "unbounded"} s; waiting for '
            f'{p["min_subscribers"]} subscriber(s) and a command publisher')

    # --- parameters and callbacks: check and store -------------------------------------------

    @property
    def counters(self) -> dict[str, int]:
        """The node's counters and the stepping protocol's, as /diagnostics reports them."""
        merged = {**self._counters, **self.protocol.counters}
        return {name: merged[name] for name in _COUNTER_ORDER}

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            reason = check_sim_value(param.name, param.value) if param.name in SIM_PARAMS \
                else None  # use_sim_time and the other rcl parameters
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        for param in params:
            self._p[param.name] = param.value
        protocol = getattr(self, 'protocol', None)  # None while the node declares them
        if protocol is not None:
            protocol.command_timeout_ns = round(self._p['command_timeout'] * 1e9)
            protocol.lockstep_timeout = self._p['lockstep_timeout']
            protocol.lockstep_retries = self._p['lockstep_retries']
            protocol.lockstep_patience = self._p['lockstep_patience']
        return SetParametersResult(successful=True)

    def _on_command(self, data: bytes) -> None:
        protocol = self.protocol
        try:
            tau = float64_array_from_bytes(data, protocol.tau.size)
        except InterfaceError as err:
            self._counters['rejected_commands'] += 1
            self.get_logger().warning(f'command rejected, not applied '
                                      f'({self._counters["rejected_commands"]} so far): {err}',
                                      throttle_duration_sec=_THROTTLE_S)
            return
        if protocol.on_command(tau, self._now_ns(), time.monotonic()) is Action.ADVANCE:
            self._advance()

    def _on_recorder_status(self, data: bytes) -> None:
        progress = self._recorder.on_status_bytes(data, time.monotonic())
        if isinstance(progress, str):
            self.get_logger().warning(f'recorder status ignored: {progress}',
                                      throttle_duration_sec=_THROTTLE_S)
            return
        self._recorder_progress = progress
        others = sum(p.recorded for topic, p in progress.items() if topic not in _OWN_TOPICS)
        if others != self._others_recorded:  # the recorder is writing the controller's topics
            self._others_recorded = others
            self._others_written_wall = time.monotonic()
        if self._held:
            self._publish_next()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.core.reset()
        self.protocol.reset()
        if self._started:
            self._publish_state()
        response.success, response.message = True, 'plant back to the initial state at t = 0'
        return response

    # --- time and start-up ----------------------------------------------------------------------

    def _now_ns(self) -> int:
        """The node clock (ns): sim time in lockstep, wall time since start in realtime."""
        return self.core.time_ns if self.lockstep else time.monotonic_ns() - self._t0_wall_ns

    def _gate(self) -> None:
        """Start once the consumers are matched (so no early state is lost); then, in lockstep,
        watch for a missing answer."""
        if not self._started:
            ready = (self._state_pub.get_subscription_count() >= self._p['min_subscribers']
                     and self._command_sub.get_publisher_count() >= 1
                     and self._recorder_ready())
            if not ready:
                self._ready_since = None
                return
            now = time.monotonic()
            if self._ready_since is None:
                self._ready_since = now
            if now - self._ready_since < self._p['start_delay']:
                return
            self._started = True
            if not self._recorder.window:  # real time: the status served the start only
                self.destroy_subscription(self._status_sub)
                self._status_sub = None
            freeze_heap()  # no full collection of the set-up's objects while stepping
            self._stepping_wall = [time.monotonic()]
            self.get_logger().info(contract.SIM_STEPPING_LOG)
            # The watchdog counts from the start, and in real time the timer's grid.
            self.protocol.start(self._now_ns(),
                                None if self.lockstep else self._stepping_wall[0])
            self._publish_state()
            if not self.lockstep:
                self._step_timer = self.create_timer(self.core.dt, self._advance)
            return
        if self._held:
            if self._status_sub is None or self._status_sub.get_publisher_count() == 0:
                self._recorder.lost()  # the recorder is gone: nothing to wait for
            self._publish_next()
            return
        if not self.lockstep:
            return
        now = time.monotonic()
        action = self.protocol.lockstep_tick(
            now, recorder_quiet=self._recorder.quiet_for(now) > _RECORDER_QUIET_S,
            # The recorder still writing the controller's topics: the controller may be
            # holding its answer until it catches up (its window).
            recorder_writing=self._recorder.engaged
            and now - self._others_written_wall < self.protocol.lockstep_timeout)
        if action is Action.RESEND:
            self._publish_state(resend=True)
        elif action is Action.ADVANCE:
            self.get_logger().warning('no command for this step: holding the previous one',
                                      throttle_duration_sec=_THROTTLE_S)
            self._advance()

    def _recorder_ready(self) -> bool:
        """No recorder, or one that has matched every publisher (that this node can see) of
        the topics it records: so it records them from their first message. Gives up, with a
        warning, after _RECORDER_START_TIMEOUT_S."""
        if not self._p['recorder_window'] or self._status_sub is None or \
                self._status_sub.get_publisher_count() == 0:
            return True
        now = time.monotonic()
        if self._recorder_wait_since is None:
            self._recorder_wait_since = now
        progress = self._recorder_progress
        missing = ['(no status yet)'] if progress is None else \
            unmatched_topics(progress, self.count_publishers)
        if not missing:
            return True
        if now - self._recorder_wait_since > _RECORDER_START_TIMEOUT_S:
            self.get_logger().warning(
                f'the recorder has not matched every publisher of {missing} after '
                f'{_RECORDER_START_TIMEOUT_S:.0f} s; starting anyway (the bag may miss their '
                'first messages)', once=True)
            return True
        return False

    # --- the one step path ----------------------------------------------------------------------

    def _advance(self) -> None:
        """Apply the command for the current state, step the plant, publish the next state."""
        if self._failure:
            return
        if self.end_step is not None and self.core.step_index >= self.end_step:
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

    def _publish_next(self) -> None:
        """Publish the state just reached, unless the recorder is too far behind: then hold
        it until the recorder's status says it has caught up."""
        if self._recorder.blocked(time.monotonic()):
            if not self._held:
                self._held = True
                self.protocol.hold()
                self._counters['recorder_holds'] += 1
            return
        if warning := self._recorder.stall_warning():
            self._counters['recorder_stalls'] = self._recorder.stalls
            self.get_logger().warning(warning)
        self._held = False
        try:
            self._publish_state()
        except InterfaceError as err:  # the codecs refuse a non-finite state
            self._diverged(err)

    def _publish_state(self, resend: bool = False) -> None:
        core = self.core
        t_ns = core.time_ns
        plant = core.plant
        if self.lockstep:
            # Before the state, so a recorder on sim time logs state k at k * dt (its stamp).
            self._clock_pub.publish(clock_bytes(t_ns))
            self._recorder.published(contract.CLOCK)
        # What the sensors give of the state, and what the joints got over the last step (the
        # command held, without an actuator section).
        q, qdot = (plant.q, plant.qdot) if core.sensor is None else core.measured()
        effort = self.protocol.applied if core.actuator is None else core.last_applied
        self._state_pub.publish(self._state_writer.encode(t_ns, q, qdot, effort))
        self._recorder.published(contract.JOINT_STATES)
        if self._truth_pub is not None:
            self._truth_pub.publish(self._state_writer.encode(t_ns, plant.q, plant.qdot, effort))
            self._recorder.published(contract.TRUE_JOINT_STATES)
        if not resend:
            if core.step_index % self._p['odom_every'] == 0:
                x = plant.configuration
                v = plant.base_twist
                self._odom_pub.publish(self._odom_writer.encode(t_ns, x[:3], x[3:7], v[:3],
                                                                v[3:6]))
                self._recorder.published(contract.BASE_ODOM)
        self.protocol.published(time.monotonic(), resend)

    def _diverged(self, err: InterfaceError) -> None:
        self._stop_stepping()
        self._failure = f'diverged at t = {self.core.time:.3f} s'
        self.get_logger().error(
            f'the simulation diverged: the plant state at t = {self.core.time:.3f} s is not '
            f'finite ({err}) after the torque {self.protocol.applied.tolist()!r} N*m; stopping')
        self._publish_diagnostics()
        if not self.done.done():
            self.done.set_result(1)

    def _stop_stepping(self) -> None:
        if self._step_timer is not None:
            self._step_timer.cancel()
        self.protocol.hold()

    def _finish(self) -> None:
        self._stop_stepping()
        self._stepping_wall.append(time.monotonic())
        self._publish_diagnostics()
        self.get_logger().info(f'duration reached at t = {self.core.time:.3f} s: ' + ', '.join(
            f'{k} {v}' for k, v in self.counters.items()))
        if self._p['exit_at_end'] and not self.done.done():
            self.done.set_result(0)

    def _publish_diagnostics(self) -> None:
        # The run's own facts, for reports of its bag: the step, the planned end (steps, 0:
        # unbounded) and whether it was reached.
        counters: dict[str, object] = {
            **self.counters, 'sim_time_s': repr(self.core.time), 'dt_s': repr(self.core.dt),
            'end_step': self.end_step or 0,
            'finished': int(len(self._stepping_wall) > 1)}
        if self._stepping_wall:  # wall time since stepping began (until the end, once reached)
            end = self._stepping_wall[-1] if len(self._stepping_wall) > 1 else time.monotonic()
            counters['wall_time_s'] = f'{end - self._stepping_wall[0]:.6f}'
        protocol = self.protocol
        for name, ring in (('latency', protocol.latency), ('jitter', protocol.jitter)):
            values = ring.percentiles((50, 99), absolute=name == 'jitter')
            for pct, value in zip((50, 99), values or (None, None), strict=True):
                counters[f'{name}_p{pct}_us'] = 'nan' if value is None else f'{value * 1e6:.1f}'
        counters.update(self.timing.fields())
        self._diag_pub.publish(counters_message(
            self.get_fully_qualified_name(), 'fftsm_sim', counters,
            self._failure or ('watchdog: zero torque' if self.protocol.zero_torque else ''),
            self.get_clock().now().to_msg()))


def main(args: list[str] | None = None) -> int:
    return run_node(SimNode, args, 'sim_node')


if __name__ == '__main__':
    sys.exit(main())
