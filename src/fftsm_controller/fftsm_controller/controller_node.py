"""The NFSMS controller node: joint states in, effort commands out (a thin shell around the core).

The node wires ROS-free classes to rclpy and does what they answer, with the bytes and times it
reads (docs/architecture.md): :class:`~fftsm_controller.control_step.ControlStep` answers a state
with :class:`~fftsm_controller.core.ControllerCore`, the headless runner's core;
:class:`~fftsm_controller.state_hold.StateHold` holds one for a lagging recorder;
:mod:`~fftsm_controller.node_params` reads and reviews the parameters; the managed lifecycle is
:class:`~fftsm_controller.managed_node.ManagedNode`'s (docs/interfaces.md). Faults:
docs/faults.md. Run: ``ros2 run fftsm_controller controller_node --ros-args --params-file
config/controller.yaml -p scenario:=paper_case1`` (or the pip install's ``controller_node``).
"""

from __future__ import annotations

import sys
import time
from functools import partial
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from fftsm_controller.control_step import ControlStep, StepEvents
from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.lifecycle import ControllerLifecycle
from fftsm_controller.managed_node import ManagedNode
from fftsm_controller.node_params import NodeScenario, review
from fftsm_controller.params import real_parameters
from fftsm_controller.state_hold import StateHold
from fftsm_msgs_py import contract, qos, runtime
from fftsm_msgs_py.codecs import joint_trajectory_to_arrays
from fftsm_msgs_py.diagnostics import DIAGNOSTICS, counters_message
from fftsm_msgs_py.divergence import Divergence
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.recorder_link import RECORDER_STATUS, RecorderGate

_THROTTLE_S = 1.0
#: Wall s the zero-torque command of a deactivation waits to be acknowledged by every reliable
#: reader (the simulator, the recorder) before the transition ends.
ZERO_COMMAND_WAIT_S = 1.0
_WATCHDOG_PERIOD_S = 0.1


class ControllerNode(ManagedNode):
    """Subscribes /joint_states, publishes /effort_controller/commands and introspection."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(contract.CONTROLLER_NODE, **kwargs)
        log = self.get_logger()
        warn, throttled = log.warning, partial(log.warning, throttle_duration_sec=_THROTTLE_S)
        self._step = ControlStep(StepEvents(  # (rclpy throttles per call site: ControlStep's)
            info=log.info, not_ready=throttled, rejected=throttled, trajectory_rejected=warn,
            long_step=partial(warn, throttle_duration_sec=5.0), diverged=self._diverged))
        self.counters, self.timing = self._step.counters, self._step.timing
        self._state_watchdog = self._step.times.watchdog  # (the state watchdog, monotonic s)
        self._declaring = True
        self._description: str | None = None  # the latest /robot_description
        self._command_pub: Any = None
        self._trajectory_sub: Any = None
        self._answered = False  # (a state answered: runtime.demote_event_threads once)
        # Registered before anything is declared, so YAML and -p values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        runtime.keep_reals_real(self, *real_parameters())
        self._scenario = NodeScenario.declare(self.declare_parameter, self._value, log.info)
        self._declaring = False
        if unknown := runtime.unknown_overrides(self):
            raise FftsmControllerError(f'unknown parameter(s) {unknown} (not declared by '
                                       f'{contract.CONTROLLER_NODE}; see docs/parameters.md)')
        self._lifecycle = ControllerLifecycle(bool(self._value('autostart')))
        if self._lifecycle.autostart_pending:  # (bad start-up gains: refused at start)
            self._scenario.read_config(self._value)
        # The controlled joints: the parameter, else the scenario's robot.joints, else (None
        # until configured) every movable joint of the robot description, in its tree order.
        self._named_joints = tuple(self._value('joints') or ()) or self._scenario.joints
        self.joints: tuple[str, ...] | None = self._named_joints
        try:
            runtime.tune_process(self, self._value('cpu_affinity'),
                                 self._value('thread_priority'))
        except InterfaceError as err:
            raise FftsmControllerError(str(err)) from err
        # (Every declared value has passed check_node_value in _on_set_parameters.)
        self._step.apply({name: self._value(name) for name in
                          ('publish_introspection', 'state_timeout', 'introspection_every')})
        # Lockstep with a recorder: answer no new state while the recorder is behind on the
        # commands or the introspection; only then does it read the recorder's status (200 Hz).
        window = int(self._value('recorder_window')) if self._value('use_sim_time') else 0
        self._intro_topics = {name: self.resolve_topic_name(name)
                              for name in contract.INTROSPECTION}
        gated = contract.published_by(contract.CONTROLLER_NODE, per_step=True)
        self._recorder = RecorderGate(tuple(map(self.resolve_topic_name, gated)), window)
        self._hold: StateHold[tuple[bytes, float]] = StateHold(self._recorder)
        self._status_sub = self.create_subscription(
            DiagnosticStatus, RECORDER_STATUS, self._guarded(self._on_recorder_status),
            qos.RECORDER_STATUS_QOS, raw=True) if window else None
        # The 1 kHz topics travel as CDR bytes. The node listens to the states in every state
        # (unconfigured: not_ready, inactive: inactive_states); only an active node answers.
        self._state_sub = self.create_subscription(JointState, contract.JOINT_STATES,
                                                   self._guarded(self._on_joint_state),
                                                   qos.LATEST_STATE_QOS, raw=True)
        self.create_service(Trigger, contract.RESET, self._on_reset)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        # Steady clock: with use_sim_time a dead simulator stops /clock, and these must not stop.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.5, self._guarded(self._publish_diagnostics), clock=steady)
        self.create_timer(_WATCHDOG_PERIOD_S, self._guarded(self._watch_states), clock=steady)
        self._intro = {name: self.create_publisher(
            Float64MultiArray if name in (contract.C_HAT, contract.TIMING) else JointState,
            name, qos.INTROSPECTION_QOS) for name in contract.INTROSPECTION}
        for name, publisher in self._intro.items():
            self._recorder.watch(self._intro_topics[name], publisher.get_subscription_count)
        self._urdf_path = str(self._value('urdf_path'))
        self._description_sub = None
        if not self._urdf_path:
            self._description_sub = self.create_subscription(
                String, contract.ROBOT_DESCRIPTION, self._guarded(self._on_robot_description),
                qos.ROBOT_DESCRIPTION_QOS)
            log.info(f'waiting for the nominal model on {contract.ROBOT_DESCRIPTION}')
        if self._lifecycle.autostart(bool(self._urdf_path)) and (refusal := self._autostart()):
            raise FftsmControllerError(refusal)

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    # --- the work of the transitions (ManagedNode runs them; ControllerLifecycle decides) ---

    def _configure(self) -> None:
        """Read and validate the parameters; build the nominal model and the law."""
        config = self._scenario.read_config(self._value)
        self.joints, source = self._step.configure(
            config, self._urdf_path, self._description, self._named_joints,
            max(float(self._value('max_dt')), self._scenario.dt), self._scenario.bounds)
        self._refusal = ''
        self._trajectory_sub = self.create_subscription(
            JointTrajectory, '~/joint_trajectory', self._guarded(self._on_trajectory),
            qos.STREAM_QOS)
        self.get_logger().info(f'nominal model from {source}; law {config.law}; '
                               f'commanding {contract.COMMANDS} once active')
        runtime.freeze_heap()  # set up: no full collection of these objects while answering

    def _deactivate(self) -> None:
        self.get_logger().info('inactive: no command until activated')

    def _activate(self) -> None:
        self._step.divergence = None  # (a new start: the law restarts at the next state)
        if self._command_pub is None:
            # The command publisher appears once the controller answers: a simulator waits
            # for it, so it does not step while the controller is configured but inactive
            # (its states would go unanswered and be re-sent into the recording).
            self._command_pub = self.create_publisher(Float64MultiArray, contract.COMMANDS,
                                                      qos.STREAM_QOS)
            self._recorder.watch(contract.COMMANDS, self._command_pub.get_subscription_count)
        self.get_logger().info('active: the law restarts from the next state it measures')

    def _send_zero(self) -> None:
        """One zero-torque command (the node stops commanding)."""
        if self._command_pub is None or self._step.codecs is None:
            return
        self._command_pub.publish(self._step.codecs.zero_command())
        self._recorder.published(contract.COMMANDS)
        # Acknowledged before the transition ends: fftsm run stops the nodes once the
        # deactivation is answered, and a loop of ROS tests found a bag without that command
        # (its last command not zero): the process went before a starved recorder had it, as
        # the simulator's last status once did (docs/testing.md).
        from rclpy.duration import Duration

        self._command_pub.wait_for_all_acked(Duration(seconds=ZERO_COMMAND_WAIT_S))
        self.get_logger().info(f'one zero-torque command on {contract.COMMANDS}')

    def _release(self, inputs: bool = False) -> None:
        """Forget the model, the law and what configure made (with ``inputs``: the state and
        robot description subscriptions too)."""
        if self._command_pub is not None:
            self.destroy_publisher(self._command_pub)
        if self._trajectory_sub is not None:
            self.destroy_subscription(self._trajectory_sub)
        self._command_pub = self._trajectory_sub = None
        self._step.release()
        self.joints = self._named_joints
        if inputs:
            for sub in (self._state_sub, self._description_sub, self._status_sub):
                if sub is not None:
                    self.destroy_subscription(sub)
            self._state_sub = self._description_sub = self._status_sub = None

    # --- parameters (fftsm_controller.node_params) --------------------------------------------

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a proposed change as a whole set; accepted gains apply at the next step."""
        step = self._step
        n_joints = None if step.core is None or self.joints is None else len(self.joints)
        result = review([(p.name, p.value) for p in params],
                        None if n_joints is None else step.next_gains, self._value,
                        self._declaring, n_joints)
        if result.reason and not self._declaring:
            self.counters['rejected_parameter_changes'] += 1
            self.get_logger().warning(f'rejected parameter change: {result.reason}')
        if result.reason or self._declaring:
            return SetParametersResult(successful=not result.reason, reason=result.reason)
        step.apply(result.settings)
        if result.changes and step.core is not None:
            step.stage_gains(result.gains)
            self.get_logger().info(result.line())
        return SetParametersResult(successful=True)

    @property
    def active_gains(self) -> object:
        """The gains the law uses now (an accepted change shows here from the next step), a
        record of the law's own type; unconfigured, the
        :class:`~fftsm_controller.law.gains.Gains` configure would read."""
        core = self._step.core
        return core.gains if core is not None else \
            self._scenario.read_config(self._value).gains

    # --- callbacks: check and store, and the one update path (ControlStep) ------------------

    def _on_robot_description(self, msg: String) -> None:
        self._description = msg.data  # (the latest: what a later configure builds from)
        if self._lifecycle.autostart(True) and (refusal := self._autostart()):
            why = refusal.removeprefix(f'{contract.DESCRIPTION_REJECTED}: ')
            self.get_logger().error(f'{contract.DESCRIPTION_REJECTED}, still waiting for a '
                                    f'usable one: {why}')

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        assert self.joints is not None  # (the subscription is made with the model)
        try:
            self._step.splice.offer(joint_trajectory_to_arrays(msg, self.joints))
        except InterfaceError as err:
            self._step.reject_trajectory(str(err))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        response.success, response.message = self._step.reset()
        return response

    def _on_recorder_status(self, data: bytes) -> None:
        progress = self._recorder.on_status_bytes(data, time.monotonic())
        if isinstance(progress, str):
            self.get_logger().warning(f'recorder status ignored: {progress}',
                                      throttle_duration_sec=_THROTTLE_S)
            return
        self._log_gate_news()
        self._release_held()

    def _log_gate_news(self) -> None:
        for line in self._recorder.news():
            self.get_logger().warning(line)

    def _release_held(self, recorder_gone: bool = False) -> None:
        released = self._hold.release(time.monotonic(), recorder_gone)
        if recorder_gone:
            self._log_gate_news()
        if released is None:
            return
        if released.stall_warning:
            self.counters['recorder_stalls'] = released.stalls
            self.get_logger().warning(released.stall_warning)
        self._take_state(*released.state)

    def _on_joint_state(self, data: bytes) -> None:
        received = time.perf_counter()
        self.counters['states'] += 1
        state = self._hold.offer((data, received), time.monotonic())
        self.counters['recorder_holds'] = self._hold.holds
        if state is not None:
            self._take_state(*state)

    def _take_state(self, data: bytes, received: float) -> None:
        reply = self._step.on_state(data, received, time.monotonic(), self._lifecycle.on_state)
        if reply is None:
            return
        if not self._answered:  # the loop begins (discovery is done): it comes first now
            self._answered = True
            if self.get_parameter('use_sim_time').value:  # (lockstep only: see the function)
                runtime.demote_event_threads()
        self._command_pub.publish(reply.command)
        self._recorder.published(contract.COMMANDS)
        for name, message in self._step.sent(reply):
            self._intro[name].publish(message)
            self._recorder.published(self._intro_topics[name])

    def _diverged(self, divergence: Divergence) -> None:
        """Stop commanding (the simulator's command timeout then applies zero torque); say
        why on the log and, at once, on /diagnostics."""
        self.get_logger().error(f'{divergence.line()}: no command from now on (the '
                                "simulator's command timeout then applies zero torque)")
        self._publish_diagnostics()

    # --- watchdog and diagnostics -----------------------------------------------------------

    def _watch_states(self) -> None:
        """Warn (throttled) and count once when joint states stop for ``state_timeout``.
        Also: a state held for a recorder that has gone, or stalled, is answered now."""
        if self._hold.held is not None:
            self._release_held(self._status_sub is None
                               or self._status_sub.get_publisher_count() == 0)
        silence = self._step.times.silent(time.monotonic())
        if silence is None:  # (also before any state: nothing has stopped)
            return
        self.counters['state_timeouts'] = self._state_watchdog.trips
        self.get_logger().warning(f'no joint state for {silence:.1f} s: no command is sent '
                                  'until states resume', throttle_duration_sec=_THROTTLE_S)

    def _publish_diagnostics(self) -> None:
        values, warn, error = self._step.status(self._lifecycle, self.refusal, time.monotonic())
        self._diag_pub.publish(counters_message(self.get_fully_qualified_name(),
                                                'fftsm_controller', values, warn,
                                                self.get_clock().now().to_msg(), error=error))


def main(args: list[str] | None = None) -> int:
    return runtime.run_node(ControllerNode, args, 'controller_node')


if __name__ == '__main__':
    sys.exit(main())
