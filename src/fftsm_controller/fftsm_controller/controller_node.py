"""The NFSMS controller node: joint states in, effort commands out (a thin shell around the core).

Callbacks check and store; :meth:`ControllerNode._update` is the one path that computes and
publishes. The law, the nominal model and the reference live in
:class:`~fftsm_controller.core.ControllerCore`, shared with the headless runner.

A managed lifecycle node (``rclpy.lifecycle``; docs/interfaces.md, Lifecycle): configure reads
the parameters and builds the model and the law, activate commands from the next state on (the
law restarted there), deactivate sends one zero-torque command and stops commanding, cleanup and
shutdown release. Every lifecycle decision is :class:`~fftsm_controller.lifecycle.
ControllerLifecycle`'s; with ``autostart`` (the default) the node configures and activates
itself as soon as it has a robot description.

Faults (docs/faults.md): a command is only ever sent in answer to a valid joint state, so when
the states stop (the simulator died) the commands stop too; a steady-clock watchdog then warns
(``no joint state for X s``) and counts ``state_timeouts`` in /diagnostics. A state whose time
went back (to 0, or to anything earlier after such a gap: a new or reset simulator) resets the
adaptive state and the step clock. A state that trips the divergence check
(``fftsm_msgs_py.divergence``) stops the commands: the node logs why and says it on
/diagnostics (level ERROR, ``diverged_*`` values), until a new run (time back to 0) or ``~/reset``.
Every refused input (joint state, trajectory, robot
description, parameter change) is logged with its reason, counted in /diagnostics and changes
nothing.

Run: ``ros2 run fftsm_controller controller_node --ros-args --params-file
config/controller.yaml -p scenario:=paper_case1`` (or the ``controller_node`` entry point of a
pip install).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ParamSpec

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from fftsm_controller.core import ControllerConfig, ControllerCore, parse_controller_config
from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import GAIN_SPECS, SPECS_BY_NAME, Gains, GainsError, make_gains
from fftsm_controller.lifecycle import ControllerLifecycle, Outcome, Phase, StateAction
from fftsm_controller.params import (
    CONTROLLER_PARAMS,
    GAIN_PARAMS,
    NODE_PARAMS,
    TRAJECTORY_PARAMS,
    check_node_value,
    parse_c_hat0,
    propose_gains,
    real_parameters,
    trajectory_spec,
)
from fftsm_controller.trajectory import PiecewiseQuintic, TrajectoryError
from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import Float64ArrayWriter, JointStateReader, JointStateWriter
from fftsm_msgs_py.codecs import TrajectoryArrays, joint_trajectory_to_arrays
from fftsm_msgs_py.diagnostics import DIAGNOSTICS, counters_message
from fftsm_msgs_py.divergence import (
    Divergence,
    DivergenceBounds,
    DivergenceCheck,
    effort_limits,
    parse_bounds,
)
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.loop_timing import LoopTiming
from fftsm_msgs_py.qos import (
    INTROSPECTION_QOS,
    LATEST_STATE_QOS,
    RECORDER_STATUS_QOS,
    ROBOT_DESCRIPTION_QOS,
    STREAM_QOS,
)
from fftsm_msgs_py.recorder_link import RECORDER_STATUS, RecorderGate
from fftsm_msgs_py.runtime import (
    freeze_heap,
    keep_reals_real,
    run_node,
    tune_process,
    unknown_overrides,
)
from fftsm_msgs_py.scenario_files import read_scenario
from fftsm_msgs_py.watchdog import Watchdog

_THROTTLE_S = 1.0
#: A command computed slower than this (s) counts as an overrun of the 1 kHz step.
_OVERRUN_S = 1e-3
_WATCHDOG_PERIOD_S = 0.1
_SUCCESS, _FAILURE, _ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                              TransitionCallbackReturn.ERROR)
_P = ParamSpec('_P')


class ControllerNode(LifecycleNode):  # type: ignore[misc]  # (rclpy is read as Any: pyproject)
    """Subscribes /joint_states, publishes /effort_controller/commands and introspection."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(contract.CONTROLLER_NODE, **kwargs)
        self.counters = {'states': 0, 'commands': 0, 'rejected_states': 0, 'not_ready': 0,
                         'rejected_trajectories': 0, 'rejected_descriptions': 0,
                         'rejected_parameter_changes': 0, 'state_timeouts': 0,
                         'time_resets': 0, 'overruns': 0, 'recorder_holds': 0,
                         'recorder_stalls': 0, 'inactive_states': 0, 'long_steps': 0}
        self._declaring = True
        self._schema = set(CONTROLLER_PARAMS)
        self._pending_gains: Gains | None = None
        self._pending_trajectory: TrajectoryArrays | None = None
        # The state watchdog (fftsm_msgs_py.watchdog), on monotonic s; its timeout is set below.
        self._state_watchdog = Watchdog(math.inf, expired_unfed=False)
        self._resumed_after_gap = False  # the first state after such a gap is not used yet
        self._core: ControllerCore | None = None
        self._config: ControllerConfig | None = None  # (read at configure)
        self._refusal = ''  # why the last configure was refused
        self._description: str | None = None  # the latest /robot_description
        self._autostarting = False
        self._command_pub: Any = None
        self._trajectory_sub: Any = None
        self._bounds = DivergenceBounds()  # (the scenario's, once read)
        self._check: DivergenceCheck | None = None  # made with the core
        self._divergence: Divergence | None = None  # set: no command until a new run
        #: The state period and the update's execution time, on /diagnostics.
        self.timing = LoopTiming()
        # Registered before anything is declared, so YAML and -p values are validated too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        keep_reals_real(self, *real_parameters())
        self._scenario_config = self._declare_parameters()
        unknown = unknown_overrides(self)
        if unknown:
            raise FftsmControllerError(f'unknown parameter(s) {unknown} (not declared by '
                                       f'{contract.CONTROLLER_NODE}; see docs/parameters.md)')
        self._lifecycle = ControllerLifecycle(bool(self.get_parameter('autostart').value))
        if self._lifecycle.autostart_pending:
            self._read_config()  # refused at once, as a node without a lifecycle would
        # The controlled joints: the parameter, else the scenario's robot.joints, else (None
        # until configured) every movable joint of the robot description, in its tree order.
        self._named_joints = \
            tuple(self.get_parameter('joints').value or ()) or self._scenario_joints
        self.joints: tuple[str, ...] | None = self._named_joints
        try:
            tune_process(self, self.get_parameter('cpu_affinity').value,
                         self.get_parameter('thread_priority').value)
        except InterfaceError as err:
            raise FftsmControllerError(str(err)) from err
        self._publish_introspection = bool(self.get_parameter('publish_introspection').value)
        # (Every declared value has passed check_node_value in _on_set_parameters.)
        self._state_watchdog.timeout = float(self.get_parameter('state_timeout').value)
        self._introspection_every = int(self.get_parameter('introspection_every').value)

        # Lockstep with a recorder: answer no new state while the recorder is behind on the
        # commands or the introspection (fftsm_msgs_py.recorder_link).
        window = int(self.get_parameter('recorder_window').value)
        lockstep = bool(self.get_parameter('use_sim_time').value)
        self._intro_topics = {name: self.resolve_topic_name(name)
                              for name in contract.INTROSPECTION}
        self._recorder = RecorderGate((contract.COMMANDS, *self._intro_topics.values()),
                                      window if lockstep else 0)
        self._held_state: tuple[bytes, float] | None = None
        # Only a lockstep controller waits, so only it reads the recorder's status (200 Hz):
        # in real time the callbacks would only interrupt the 1 kHz loop.
        self._status_sub = self.create_subscription(
            DiagnosticStatus, RECORDER_STATUS, self._guarded(self._on_recorder_status),
            RECORDER_STATUS_QOS, raw=True) if self._recorder.window else None

        # The 1 kHz topics travel as CDR bytes (fftsm_msgs_py.cdr): no message objects per step.
        # Their readers and writers are made with the nominal model (_build_core). The node
        # listens to the states in every state (unconfigured: not_ready, inactive:
        # inactive_states); only an active node answers them.
        self._state_reader: JointStateReader | None = None
        self._state_sub = self.create_subscription(JointState, contract.JOINT_STATES,
                                                   self._guarded(self._on_joint_state),
                                                   LATEST_STATE_QOS, raw=True)
        self.create_service(Trigger, contract.RESET, self._on_reset)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        # Steady clock: with use_sim_time a dead simulator stops /clock, and these must not stop.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.5, self._guarded(self._publish_diagnostics), clock=steady)
        self.create_timer(_WATCHDOG_PERIOD_S, self._guarded(self._watch_states), clock=steady)
        self._intro = {name: self.create_publisher(
            Float64MultiArray if name in (contract.C_HAT, contract.TIMING) else JointState,
            name, INTROSPECTION_QOS) for name in contract.INTROSPECTION}
        for name, publisher in self._intro.items():
            self._recorder.watch(self._intro_topics[name], publisher.get_subscription_count)
        self._command_writer: Float64ArrayWriter | None = None
        self._intro_writers: dict[str, JointStateWriter | Float64ArrayWriter] = {}

        self._urdf_path = str(self.get_parameter('urdf_path').value)
        self._description_sub = None
        if not self._urdf_path:
            self._description_sub = self.create_subscription(
                String, contract.ROBOT_DESCRIPTION, self._guarded(self._on_robot_description),
                ROBOT_DESCRIPTION_QOS)
            self.get_logger().info(f'waiting for the nominal model on '
                                   f'{contract.ROBOT_DESCRIPTION}')
        if self._lifecycle.autostart(bool(self._urdf_path)):
            refusal = self._autostart()
            if refusal:
                raise FftsmControllerError(refusal)

    # --- the lifecycle (fftsm_controller.lifecycle decides, these callbacks do) -------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('configure', self._configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('activate', self._activate)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('deactivate', lambda: self.get_logger().info(
            'inactive: no command until activated'))

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('cleanup', self._release)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('shutdown', lambda: self._release(inputs=True))

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        reason = self._lifecycle.error or 'a transition failed'
        try:
            if self._lifecycle.error_processed():
                self._send_zero()
            self._release()
        except Exception as err:  # (rclpy would swallow it: say it, and finalize)
            self.get_logger().error(f'error processing failed ({type(err).__name__}: {err})')
            return _ERROR
        self.get_logger().error(f'error processing after {reason}: model and law released, '
                                'unconfigured (configure to start again)')
        return _SUCCESS

    def _transition(self, name: str, body: Callable[[], None]) -> TransitionCallbackReturn:
        """One transition (ControllerLifecycle.run): a refusal leaves the state as it was (a
        refused configure releases what it made), a defect goes to error processing; both
        are logged with their reason (rclpy would swallow the exception)."""
        outcome, why = self._lifecycle.run(name, body, self._send_zero)
        if outcome is Outcome.REFUSED:
            if name == 'configure':
                self._release()
            self._refusal = why
            if not self._autostarting:
                self.get_logger().error(f'{name} refused, still {self._lifecycle.phase.value}: '
                                        f'{why}')
            return _FAILURE
        if outcome is Outcome.ERROR:
            if why:
                self.get_logger().error(f'{why}: to error processing')
            return _ERROR
        self.get_logger().info(f'{name}: {self._lifecycle.phase.value}')
        return _SUCCESS

    def _autostart(self) -> str:
        """Configure and activate; '' or why configure refused."""
        self._autostarting = True
        try:
            if self.trigger_configure() != _SUCCESS:
                return self._refusal or self._lifecycle.error or 'configure failed'
        finally:
            self._autostarting = False
        if self.trigger_activate() != _SUCCESS:
            return self._lifecycle.error or 'activate failed'
        return ''

    def _configure(self) -> None:
        """Read and validate the parameters; build the nominal model and the law."""
        config = self._read_config()
        if self._urdf_path:
            try:
                urdf = Path(self._urdf_path).read_text(encoding='utf-8')
            except OSError as err:
                raise FftsmControllerError(f'urdf_path {self._urdf_path!r}: {err}') from err
            self._build_core(config, urdf, f'file {self._urdf_path}')
            return
        if self._description is None:
            raise FftsmControllerError(f'no robot description on {contract.ROBOT_DESCRIPTION} '
                                       'yet (the nominal model is built from it)')
        try:
            self._build_core(config, self._description, contract.ROBOT_DESCRIPTION)
        except FftsmControllerError as err:
            self.counters['rejected_descriptions'] += 1
            raise FftsmControllerError(f'{contract.DESCRIPTION_REJECTED}: {err}') from err

    def _activate(self) -> None:
        self._divergence = None  # (a new start: the law restarts at the next state)
        if self._command_pub is None:
            # The command publisher appears once the controller answers: a simulator waits
            # for it, so it does not step while the controller is configured but inactive
            # (its states would go unanswered and be re-sent into the recording).
            self._command_pub = self.create_publisher(Float64MultiArray, contract.COMMANDS,
                                                      STREAM_QOS)
            self._recorder.watch(contract.COMMANDS, self._command_pub.get_subscription_count)
        self.get_logger().info('active: the law restarts from the next state it measures')

    def _send_zero(self) -> None:
        """One zero-torque command (the node stops commanding)."""
        if self._command_pub is None or self._command_writer is None or self.joints is None:
            return
        self._command_pub.publish(self._command_writer.encode(np.zeros(len(self.joints))))
        self._recorder.published(contract.COMMANDS)
        self.get_logger().info(f'one zero-torque command on {contract.COMMANDS}')

    def _release(self, inputs: bool = False) -> None:
        """Forget the model, the law and what configure made (with ``inputs``: the state and
        robot description subscriptions too)."""
        if self._command_pub is not None:
            self.destroy_publisher(self._command_pub)
        if self._trajectory_sub is not None:
            self.destroy_subscription(self._trajectory_sub)
        self._command_pub = self._trajectory_sub = None
        self._core = self._config = self._check = self._divergence = None
        self._state_reader = self._command_writer = None
        self._intro_writers = {}
        self._pending_gains = self._pending_trajectory = None
        self.joints = self._named_joints
        if inputs:
            for sub in (self._state_sub, self._description_sub, self._status_sub):
                if sub is not None:
                    self.destroy_subscription(sub)
            self._state_sub = self._description_sub = self._status_sub = None

    def _guarded(self, callback: Callable[_P, None]) -> Callable[_P, None]:
        """``callback`` whose unexpected errors go to error processing (:meth:`_fail`)."""
        def guarded(*args: _P.args, **kwargs: _P.kwargs) -> None:
            try:
                callback(*args, **kwargs)
            except Exception as err:
                if not self.context.ok():
                    raise  # (the process is stopping: run_node's business)
                self._fail(getattr(callback, '__name__', 'a callback'), err)
        return guarded

    def _fail(self, where: str, err: Exception) -> None:
        reason = f'an error in {where} ({type(err).__name__}: {err})'
        self.get_logger().error(f'{reason}: to error processing')
        transition = self._lifecycle.fail(reason)
        if transition is not None:
            {'deactivate': self.trigger_deactivate, 'cleanup': self.trigger_cleanup,
             'configure': self.trigger_configure}[transition]()

    # --- parameters -----------------------------------------------------------------------

    def _declare_parameters(self) -> ControllerConfig:
        """Declare the schema; the scenario (if any) gives the defaults, overrides win."""
        spec = CONTROLLER_PARAMS['scenario']
        self.declare_parameter(spec.name, spec.default, spec.descriptor())
        scenario = str(self.get_parameter('scenario').value)
        base = Gains.paper()
        self._scenario_joints: tuple[str, ...] | None = None
        self._scenario_dt = 0.0  # (max_dt is never below it)
        if scenario:
            try:
                path, doc = read_scenario(scenario)
                self._scenario_joints = _robot_joints(doc)
                dt = doc.get('dt')
                if isinstance(dt, (int, float)) and not isinstance(dt, bool):
                    self._scenario_dt = float(dt)
                # Without the joints (the description gives them), the vectors' length is
                # checked once the nominal model is built.
                config = parse_controller_config(
                    doc['controller'], base,
                    n=None if self._scenario_joints is None else len(self._scenario_joints))
                self._bounds = parse_bounds(doc.get('divergence'))
            except (InterfaceError, FftsmControllerError, KeyError, TypeError) as err:
                raise FftsmControllerError(f'scenario {scenario!r}: {err}') from err
            self.get_logger().info(f'scenario {path}')
        else:
            config = ControllerConfig(base, {})
        # The scenario's values are the defaults of the gains, the law and c_hat0.
        defaults: dict[str, Any] = {
            name: list(value) if isinstance(value, tuple) else value
            for name, value in config.gains.as_dict().items()}
        defaults.update({'law': config.law, 'c_hat0': list(config.c_hat0)})
        params = GAIN_PARAMS + tuple(p for p in NODE_PARAMS if p.name != 'scenario')
        if not scenario:
            params += TRAJECTORY_PARAMS
        for p in params:
            self.declare_parameter(p.name, defaults.get(p.name, p.default), p.descriptor())
        self._declaring = False
        return config

    def _read_config(self) -> ControllerConfig:
        """The controller configuration of the parameters' values now (configure)."""
        values = {spec.name: self.get_parameter(spec.name).value for spec in GAIN_SPECS}
        try:
            gains = make_gains(values)  # the cross-field rules, on the whole declared set
        except GainsError as err:
            raise FftsmControllerError(f'invalid start-up gains: {err}') from err
        config = self._scenario_config
        traj = config.trajectory_spec if self.get_parameter('scenario').value else \
            trajectory_spec({p.name: self.get_parameter(p.name).value
                             for p in TRAJECTORY_PARAMS})
        return ControllerConfig(gains, traj, parse_c_hat0(self.get_parameter('c_hat0').value),
                                str(self.get_parameter('law').value), config.law_options)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a proposed change as a whole set; accepted gains apply at the next step."""
        changes = {p.name: p.value for p in params if p.name in SPECS_BY_NAME}
        # Each value on its own (params.check_node_value, the rules fftsm run --set applies
        # too); rcl's own parameters (use_sim_time, ...) are rclpy's business.
        for p in params:
            reason = check_node_value(p.name, p.value) if p.name in self._schema else None
            if reason:
                if self._declaring:
                    return SetParametersResult(successful=False, reason=reason)
                return self._reject_parameters(reason)
        if self._declaring:  # cross-field rules run once all are declared
            return SetParametersResult(successful=True)
        if self._core is not None:
            gains, reason = propose_gains(self._pending_gains or self._core.gains, changes)
        else:  # unconfigured: the parameters' values are the set configure will read
            gains, reason = _propose_declared(self, changes)
        if reason:
            return self._reject_parameters(reason)
        for p in params:
            if p.name == 'publish_introspection':
                self._publish_introspection = bool(p.value)
            if p.name == 'introspection_every':
                self._introspection_every = int(p.value)
            if p.name == 'state_timeout':
                self._state_watchdog.timeout = float(p.value)
        if changes and self._core is not None:
            self._pending_gains = gains
            self.get_logger().info('accepted gains ' + ', '.join(
                f'{k}={v!r}' for k, v in changes.items()) + ' (from the next control step)')
        return SetParametersResult(successful=True)

    def _reject_parameters(self, reason: str) -> SetParametersResult:
        self.counters['rejected_parameter_changes'] += 1
        self.get_logger().warning(f'rejected parameter change: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    @property
    def active_gains(self) -> Gains:
        """The gains the law uses now (an accepted change shows here from the next step);
        unconfigured, those configure would read."""
        if self._core is not None:
            gains: Gains = self._core.gains
            return gains
        return self._read_config().gains

    # --- callbacks: check and store ---------------------------------------------------------

    def _on_robot_description(self, msg: String) -> None:
        self._description = msg.data  # (the latest: what a later configure builds from)
        if self._lifecycle.autostart(True):
            refusal = self._autostart()
            if refusal:
                why = refusal.removeprefix(f'{contract.DESCRIPTION_REJECTED}: ')
                self.get_logger().error(f'{contract.DESCRIPTION_REJECTED}, still waiting for a '
                                        f'usable one: {why}')

    def _build_core(self, config: ControllerConfig, urdf: str, source: str) -> None:
        from fftsm_controller.nominal import NominalModel

        nominal = NominalModel.from_urdf_string(urdf, self._named_joints)
        joints = nominal.joint_names
        n = len(joints)
        try:
            core = ControllerCore(nominal, config.make_law(n), config.trajectory(n),
                                  max_dt=max(float(self.get_parameter('max_dt').value),
                                             self._scenario_dt))
        except (LawError, TrajectoryError) as err:
            raise FftsmControllerError(f'the scenario does not fit the {n} joints {list(joints)}'
                                       f' of the robot description: {err}') from err
        self.joints = joints
        self._check = DivergenceCheck(joints, effort_limits(nominal.model, joints), self._bounds)
        self._make_codecs(joints)
        self._core, self._config, self._refusal = core, config, ''
        self._trajectory_sub = self.create_subscription(
            JointTrajectory, '~/joint_trajectory', self._guarded(self._on_trajectory),
            STREAM_QOS)
        self.get_logger().info(f'nominal model from {source}; law {config.law}; '
                               f'commanding {contract.COMMANDS} once active')
        freeze_heap()  # set up: no full collection of these objects while answering

    def _make_codecs(self, joints: tuple[str, ...]) -> None:
        """The byte readers and writers of the joint topics, for the controlled joints."""
        c = contract
        self._state_reader = JointStateReader(joints)
        self._command_writer = Float64ArrayWriter(len(joints))
        # The contract says which field of each per-joint topic carries which vector.
        self._intro_writers = {
            name: JointStateWriter(joints, tuple(field for _, field in series))
            for name, series in c.JOINT_VECTOR_TOPICS.items()}
        self._intro_writers[c.C_HAT] = Float64ArrayWriter(3, 'c_hat')
        self._intro_writers[c.TIMING] = Float64ArrayWriter(4, 'timing')
        #: For each per-joint topic, the series in its (position, velocity, effort) slots.
        self._intro_slots = {
            name: tuple(dict((field, key) for key, field in series).get(f)
                        for f in ('position', 'velocity', 'effort'))
            for name, series in c.JOINT_VECTOR_TOPICS.items()}
        if set(self._intro_writers) != set(contract.INTROSPECTION):
            raise FftsmControllerError('introspection writers do not match the contract: '
                                       f'{sorted(self._intro_writers)!r}')

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        assert self.joints is not None  # (the subscription is made with the model)
        try:
            points = joint_trajectory_to_arrays(msg, self.joints)
        except InterfaceError as err:
            self._reject_trajectory(str(err))
            return
        self._pending_trajectory = points

    def _reject_trajectory(self, reason: str) -> None:
        self.counters['rejected_trajectories'] += 1
        self.get_logger().warning(f'joint trajectory rejected, the reference is unchanged: '
                                  f'{reason}')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        if self._core is None:
            response.success, response.message = False, 'no nominal model yet'
            return response
        self._core.reset()
        self._divergence = None
        response.success, response.message = True, 'adaptive state and time reset'
        return response

    def _on_recorder_status(self, data: bytes) -> None:
        progress = self._recorder.on_status_bytes(data, time.monotonic())
        if isinstance(progress, str):
            self.get_logger().warning(f'recorder status ignored: {progress}',
                                      throttle_duration_sec=_THROTTLE_S)
            return
        if self._held_state is not None:
            self._answer_held_state()

    def _answer_held_state(self) -> None:
        if self._recorder.blocked(time.monotonic()):
            return
        if warning := self._recorder.stall_warning():
            self.counters['recorder_stalls'] = self._recorder.stalls
            self.get_logger().warning(warning)
        assert self._held_state is not None
        data, received = self._held_state
        self._held_state = None
        self._take_state(data, received)

    def _on_joint_state(self, data: bytes) -> None:
        received = time.perf_counter()
        self.counters['states'] += 1
        if self._recorder.blocked(time.monotonic()):
            if self._held_state is None:
                self.counters['recorder_holds'] += 1
            self._held_state = (data, received)  # the newest state waits for the recorder
            return
        self._take_state(data, received)

    def _take_state(self, data: bytes, received: float) -> None:
        gap = self._state_watchdog.feed(time.monotonic())
        if gap is not None:
            self._resumed_after_gap = True
            self.get_logger().info(f'joint states resumed after {gap:.2f} s without any')
        core = self._core
        if core is None:
            self.counters['not_ready'] += 1
            self.get_logger().warning('joint state before the nominal model: no command',
                                      throttle_duration_sec=_THROTTLE_S)
            return
        assert self._state_reader is not None  # (made with the core, just checked)
        try:
            stamp_ns, state = self._state_reader.decode(data)
        except InterfaceError as err:
            self._reject_state(str(err))
            return
        action = self._lifecycle.on_state(stamp_ns / 1e9)
        if action in (StateAction.INACTIVE, StateAction.STALE):
            self.counters['inactive_states'] += 1
            return
        if action is StateAction.RESTART:  # bumpless: the law starts from this state
            core.reset()
            self.timing.restart()  # (the pause is not a period of the loop)
        self._update(stamp_ns, state.q, state.qdot, received)

    def _reject_state(self, reason: str) -> None:
        self.counters['rejected_states'] += 1
        self.get_logger().warning(f'joint state rejected ({self.counters["rejected_states"]} '
                                  f'so far), no command: {reason}',
                                  throttle_duration_sec=_THROTTLE_S)

    # --- the one update path ------------------------------------------------------------------

    def _update(self, stamp_ns: int, q: np.ndarray, qdot: np.ndarray, received: float) -> None:
        started = time.perf_counter()  # (the update's execution time runs from here)
        core = self._core
        assert core is not None
        t = stamp_ns / 1e9
        if self._pending_gains is not None:
            core.set_gains(self._pending_gains)
            self._pending_gains = None
        last = core.last_time
        if last is not None and t < last and (t == 0.0 or self._resumed_after_gap):
            self.get_logger().info(f'state time went back from {last!r} s to {t!r} s (a new or '
                                   'reset simulator): resetting the adaptive state')
            self.counters['time_resets'] += 1
            core.reset()
            self._divergence = None
            last = None
        if self._resumed_after_gap:
            self.timing.restart()  # (a gap is not a period of the loop)
        self.timing.tick(received)
        self._resumed_after_gap = False
        if self._pending_trajectory is not None:
            self._apply_trajectory(self._pending_trajectory, t)
            self._pending_trajectory = None
        if self._divergence is not None:
            return  # (the run diverged: no command until a new run)
        check = self._check
        assert check is not None  # (made with the core)
        long_steps = core.long_steps
        try:
            ref, out = core.update(t, q, qdot)
        except (FftsmControllerError, LawError) as err:
            divergence = check.state(t, q, qdot, core.reference(t).q_d)
            if divergence is not None:
                self._diverged(divergence)
            else:
                self._reject_state(str(err))
            return
        except ArithmeticError as err:  # a law-core defect must not take the node down
            self._reject_state(f'the law failed at t = {t!r} s with the gains in use '
                               f'({type(err).__name__}: {err})')
            return
        if core.long_steps > long_steps:
            assert last is not None  # (a long step follows an earlier one)
            self.counters['long_steps'] += 1
            self.get_logger().warning(
                f'{t - last:.3f} s between the states at t = {last:.3f} s and {t:.3f} s: the '
                f'law integrated over max_dt = {core.max_dt:g} s', throttle_duration_sec=5.0)
        divergence = check.sample(t, out.e1, out.tau)
        if divergence is not None:
            self._diverged(divergence)
            return
        assert self._command_writer is not None  # (made with the core)
        try:
            command = self._command_writer.encode(out.tau)
        except InterfaceError as err:  # the law checks tau; this is the last line of defence
            self._reject_state(f'no command: {err}')
            return
        assert self._command_pub is not None
        self._command_pub.publish(command)
        self._recorder.published(contract.COMMANDS)
        self.counters['commands'] += 1
        self.timing.execution_time.add(time.perf_counter() - started)
        if last is None:
            assert self._config is not None  # (read with the core)
            self.get_logger().info(f'first state, t = {t!r} s: the law starts from c_hat = '
                                   f'{self._config.c_hat0!r} with dt = 0')
        compute = time.perf_counter() - received
        if compute > _OVERRUN_S:
            self.counters['overruns'] += 1
        if self._publish_introspection:
            dt = 0.0 if last is None else t - last
            self._introspect(stamp_ns, ref, out, (compute, dt, t,
                                                  float(self.counters['overruns'])),
                             (self.counters['commands'] - 1) % self._introspection_every == 0)

    def _diverged(self, divergence: Divergence) -> None:
        """Stop commanding (the simulator's command timeout then applies zero torque); say
        why on the log and, at once, on /diagnostics."""
        self._divergence = divergence
        self.get_logger().error(f'{divergence.line()}: no command from now on (the '
                                "simulator's command timeout then applies zero torque)")
        self._publish_diagnostics()

    def _apply_trajectory(self, points: TrajectoryArrays, t: float) -> None:
        """Follow ``points`` from the current reference (ros2_control JTC semantics: times from
        the state time at which it is taken up)."""
        core = self._core
        assert core is not None
        now = core.reference(t)
        try:
            trajectory = PiecewiseQuintic.through(
                [t, *(t + points.times)], [now.q_d, *points.positions],
                [now.qdot_d, *points.velocities], [now.qddot_d, *points.accelerations])
            if not np.isfinite(trajectory.coefficients).all():
                raise TrajectoryError('its quintic segments overflow (points too far apart for '
                                      'their times)')
        except TrajectoryError as err:
            self._reject_trajectory(str(err))
            return
        core.follow(trajectory)
        self.get_logger().info(f'following a joint trajectory of {points.times.size} point(s) '
                               f'from t = {t:.3f} s')

    # --- watchdog and diagnostics -----------------------------------------------------------

    def _watch_states(self) -> None:
        """Warn (throttled) and count once when joint states stop for ``state_timeout``.
        Also: a state held for a recorder that has gone, or stalled, is answered now."""
        if self._held_state is not None:
            if self._status_sub is None or self._status_sub.get_publisher_count() == 0:
                self._recorder.lost()
            self._answer_held_state()
        watchdog = self._state_watchdog
        now = time.monotonic()
        if not watchdog.check(now):  # (nothing has arrived yet: nothing has stopped)
            return
        self.counters['state_timeouts'] = watchdog.trips
        self.get_logger().warning(f'no joint state for {watchdog.silence(now):.1f} s: no '
                                  'command is sent until states resume',
                                  throttle_duration_sec=_THROTTLE_S)

    def _publish_diagnostics(self) -> None:
        divergence = self._divergence
        if divergence is not None:
            self._diag_pub.publish(counters_message(
                self.get_fully_qualified_name(), 'fftsm_controller',
                {**self.counters, **divergence.fields()}, divergence.line(),
                self.get_clock().now().to_msg(), error=True))
            return
        phase = self._lifecycle.phase
        if self._core is None:
            warn = self._refusal or ('waiting for the nominal model'
                                     if self._lifecycle.autostart_pending else
                                     f'{phase.value}: no command until configured and '
                                     'activated')
        elif phase is not Phase.ACTIVE:
            warn = f'{phase.value}: no command until activated'
        elif self._state_watchdog.tripped:
            warn = f'no joint state for {self._state_watchdog.silence(time.monotonic()):.1f} s'
        else:
            warn = ''
        self._diag_pub.publish(counters_message(self.get_fully_qualified_name(),
                                                'fftsm_controller',
                                                {**self.counters, **self.timing.fields()},
                                                warn, self.get_clock().now().to_msg()))

    def _introspect(self, stamp_ns: int, ref: Any, out: Any,
                    timing: tuple[float, float, float, float], every_topic: bool) -> None:
        """The reference with every command (so e1 and e2 are known at every answered state);
        the other introspection topics only when ``every_topic`` (introspection_every)."""
        w, pub, c = self._intro_writers, self._intro, contract
        for name, slots in self._intro_slots.items():
            if name != c.REFERENCE and not every_topic:
                continue
            source = ref if name == c.REFERENCE else out  # the Reference or the LawOutput
            writer = w[name]
            assert isinstance(writer, JointStateWriter)
            pos, vel, eff = (None if key is None else getattr(source, key) for key in slots)
            pub[name].publish(writer.encode(stamp_ns, pos, vel, eff))
            self._recorder.published(self._intro_topics[name])
        if not every_topic:
            return
        for name, values in ((c.C_HAT, out.c_hat), (c.TIMING, np.array(timing))):
            vector_writer = w[name]
            assert isinstance(vector_writer, Float64ArrayWriter)
            pub[name].publish(vector_writer.encode(values))
            self._recorder.published(self._intro_topics[name])


def _robot_joints(doc: Any) -> tuple[str, ...] | None:
    """A scenario's controlled joints as far as it names them: ``robot.joints``, the shipped
    arm's without a robot section, None when the robot section leaves them to the URDF."""
    robot = doc.get('robot') if isinstance(doc, dict) else None
    if robot is None:
        return contract.JOINT_NAMES
    joints = robot.get('joints') if isinstance(robot, dict) else None
    if joints is None:
        return None
    if isinstance(joints, str) or not isinstance(joints, list) or \
            not all(isinstance(j, str) for j in joints):
        raise FftsmControllerError(f'robot.joints: expected a list of joint names, got '
                                   f'{joints!r}')
    return tuple(joints)


def _propose_declared(node: Any, changes: dict[str, Any]) -> tuple[Gains | None, str]:
    """``changes`` over the gains the node's parameters hold (validated as one set), or the
    reason; (None, '') without a gain in ``changes``."""
    if not changes:
        return None, ''
    values = {spec.name: node.get_parameter(spec.name).value for spec in GAIN_SPECS}
    try:
        return make_gains({**values, **changes}), ''
    except GainsError as err:
        return None, '; '.join(err.problems)


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args, 'controller_node')


if __name__ == '__main__':
    sys.exit(main())
