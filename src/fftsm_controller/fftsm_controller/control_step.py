"""The controller's answer to a joint state, ROS-free: what a state the node receives does,
from its bytes to the command's and the introspection's (docs/faults.md, docs/interfaces.md).

:class:`ControlStep` holds everything between the node's callbacks and
:class:`~fftsm_controller.core.ControllerCore`, as ``fftsm_sim.stepping.StepProtocol`` does
for the simulator: the core and the byte codecs made at configure, the gains accepted since
the last step, the trajectory waiting to be spliced in
(:class:`~fftsm_controller.splice.TrajectorySplice`), the state watchdog and the time rules
(:class:`~fftsm_controller.state_times.StateTimes`), the loop timing, the divergence that stops
the commands, and the node's counters. The node calls it with the bytes and the times it reads
and publishes what it returns; what happens on the way is told as it happens
(:class:`StepEvents`: the node logs it). A state, in this order:

1. its arrival feeds the watchdog (after a silence: ``joint states resumed``);
2. without a model, no command (``not_ready``); bytes that do not decode are refused
   (``rejected_states``); the lifecycle says whether it is answered (inactive:
   ``inactive_states``) and whether the law restarts there (bumpless, ``restart``);
3. accepted gains take effect (never mid-step);
4. a time gone back resets the adaptive state and the step clock (``StateTimes.step``,
   ``time_resets``) and forgets a divergence (a new run);
5. the loop timing ticks (restarted first after a silence);
6. a waiting trajectory is spliced in at this state's time;
7. after a divergence, nothing more (no command until a new run, ``~/reset`` or activation);
8. the law steps (``ControllerCore.update``). A state the core or the law refuses is a
   divergence when the divergence check says so (not finite, position error beyond the
   bound), otherwise a rejected state; so is an arithmetic failure of the law. A step over a
   longer interval than ``max_dt`` is told (``long_steps``); a command past the divergence
   bounds is a divergence; the command's bytes are the answer (:meth:`~ControlStep.on_state`).

Once the node has published it, :meth:`~ControlStep.sent` counts it (``commands``, the
execution time, ``overruns``) and gives the introspection messages.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from fftsm_controller.core import ControllerConfig, ControllerCore
from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.joint_codecs import JointCodecs
from fftsm_controller.law.control import LawOutput
from fftsm_controller.law.errors import LawError
from fftsm_controller.lifecycle import ControllerLifecycle, Phase, StateAction
from fftsm_controller.splice import TrajectorySplice
from fftsm_controller.state_times import StateTimes
from fftsm_controller.trajectory import Reference, TrajectoryError
from fftsm_msgs_py import contract
from fftsm_msgs_py.divergence import Divergence, DivergenceBounds, DivergenceCheck, effort_limits
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.loop_timing import LoopTiming

if TYPE_CHECKING:
    from fftsm_controller.nominal import NominalModel

#: The controller's counters on /diagnostics, in their order there.
COUNTERS = ('states', 'commands', 'rejected_states', 'not_ready', 'rejected_trajectories',
            'rejected_descriptions', 'rejected_parameter_changes', 'state_timeouts',
            'time_resets', 'overruns', 'recorder_holds', 'recorder_stalls', 'inactive_states',
            'long_steps')
#: A command computed slower than this (s, from the state's arrival) counts as an overrun.
OVERRUN_S = 1e-3


class StepEvents(NamedTuple):
    """Where the node says what happens (each a log line, but ``diverged``). Each is called
    from one place per kind of event, so that a throttled log keeps one throttle per kind."""

    info: Callable[[str], None]  #: states resumed, time reset, trajectory taken, first state
    not_ready: Callable[[str], None]  #: a state before the model (a warning, throttled)
    rejected: Callable[[str], None]  #: a state refused (a warning, throttled)
    trajectory_rejected: Callable[[str], None]  #: a trajectory refused (a warning)
    long_step: Callable[[str], None]  #: an interval clamped to max_dt (a warning, throttled)
    diverged: Callable[[Divergence], None]  #: the run diverged: no command from now on


class Answer(NamedTuple):
    """The law's answer to a state."""

    ref: Reference
    out: LawOutput
    #: The time (s) of the previous state the law used; None: the law started at this one.
    last: float | None


class Reply(NamedTuple):
    """A command to publish, in answer to the state stamped ``stamp_ns``."""

    command: bytes  #: the command message
    stamp_ns: int
    answer: Answer
    started: float  #: when the update began (the clock's s)
    received: float  #: when the state arrived (the clock's s)


class ControlStep:
    """The controller's state-to-command path and what it keeps between states.

    Args:
        events: the node's handlers of what happens.
        clock: the execution-time clock, in s (the node's: ``time.perf_counter``); the
            ``received`` times the node passes are on it too.
    """

    def __init__(self, events: StepEvents,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.events = events
        self.clock = clock
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.times = StateTimes(math.inf)
        self.timing = LoopTiming()  #: the state period and the update's execution time
        self.splice = TrajectorySplice()
        self.publish_introspection = True
        self.introspection_every = 1
        #: (made at configure, with the codecs)
        self.core: ControllerCore[NominalModel] | None = None
        self.config: ControllerConfig | None = None
        self.check: DivergenceCheck | None = None
        self.codecs: JointCodecs | None = None
        self.divergence: Divergence | None = None  #: set: no command until a new run
        self._pending_gains: Any = None

    # --- configure and release ----------------------------------------------------------

    def build(self, config: ControllerConfig, urdf: str, joints: Sequence[str] | None,
              max_dt: float, bounds: DivergenceBounds) -> tuple[str, ...]:
        """The nominal model of ``urdf`` for ``joints`` (None: every movable joint), the law
        and the reference of ``config``, the divergence check and the codecs; the controlled
        joints.

        Raises:
            FftsmControllerError: the model cannot be built, or ``config`` does not fit it.
        """
        from fftsm_controller.nominal import NominalModel

        nominal = NominalModel.from_urdf_string(urdf, joints)
        names = nominal.joint_names
        n = len(names)
        try:
            core = ControllerCore(nominal, config.make_law(n), config.trajectory(n),
                                  max_dt=max_dt)
        except (LawError, TrajectoryError) as err:
            raise FftsmControllerError(f'the scenario does not fit the {n} joints {list(names)}'
                                       f' of the robot description: {err}') from err
        self.check = DivergenceCheck(names, effort_limits(nominal.model, names), bounds)
        self.codecs = JointCodecs(names)
        self.core, self.config = core, config
        return tuple(names)

    def configure(self, config: ControllerConfig, urdf_path: str, description: str | None,
                  joints: Sequence[str] | None, max_dt: float, bounds: DivergenceBounds
                  ) -> tuple[tuple[str, ...], str]:
        """:meth:`build` from the URDF file ``urdf_path``, else from ``description`` (the
        latest /robot_description): the controlled joints and the model's source, named.

        Raises:
            FftsmControllerError: the file cannot be read, there is no description yet, or
                the model cannot be built (a description so refused is counted:
                ``rejected_descriptions``).
        """
        if urdf_path:
            try:
                urdf = Path(urdf_path).read_text(encoding='utf-8')
            except OSError as err:
                raise FftsmControllerError(f'urdf_path {urdf_path!r}: {err}') from err
            return self.build(config, urdf, joints, max_dt, bounds), f'file {urdf_path}'
        if description is None:
            raise FftsmControllerError(f'no robot description on {contract.ROBOT_DESCRIPTION} '
                                       'yet (the nominal model is built from it)')
        try:
            return (self.build(config, description, joints, max_dt, bounds),
                    contract.ROBOT_DESCRIPTION)
        except FftsmControllerError as err:
            self.counters['rejected_descriptions'] += 1
            raise FftsmControllerError(f'{contract.DESCRIPTION_REJECTED}: {err}') from err

    def release(self) -> None:
        """Forget the core, the codecs and everything that waits for the core's next step."""
        self.core = self.config = self.check = self.codecs = self.divergence = None
        self._pending_gains = None
        self.splice.clear()

    # --- what the node's other callbacks change -------------------------------------------

    @property
    def next_gains(self) -> Any:
        """The gains the next step uses: those accepted since the last step, else the law's.
        (A core is there.)"""
        assert self.core is not None
        return self._pending_gains or self.core.gains

    def stage_gains(self, gains: Any) -> None:
        """Use ``gains`` from the next step on."""
        self._pending_gains = gains

    def apply(self, settings: Mapping[str, Any]) -> None:
        """The node's dynamic settings (``publish_introspection``, ``introspection_every``,
        ``state_timeout``), as far as ``settings`` has them."""
        if 'publish_introspection' in settings:
            self.publish_introspection = bool(settings['publish_introspection'])
        if 'introspection_every' in settings:
            self.introspection_every = int(settings['introspection_every'])
        if 'state_timeout' in settings:
            self.times.timeout = float(settings['state_timeout'])

    def reject_trajectory(self, reason: str) -> None:
        """A trajectory refused: the reference stays as it is."""
        self.counters['rejected_trajectories'] += 1
        self.events.trajectory_rejected(f'joint trajectory rejected, the reference is '
                                        f'unchanged: {reason}')

    def restart(self) -> None:
        """The lifecycle's bumpless restart: the law starts from the next state (dt = 0,
        c_hat from c_hat0); the pause is not a period of the loop."""
        assert self.core is not None
        self.core.reset()
        self.timing.restart()

    def reset(self) -> tuple[bool, str]:
        """``~/reset``: the adaptive state and the step clock from the start, no divergence;
        whether it was done (not without a model) and the service's message."""
        if self.core is None:
            return False, 'no nominal model yet'
        self.core.reset()
        self.divergence = None
        return True, 'adaptive state and time reset'

    # --- a state ----------------------------------------------------------------------------

    def on_state(self, data: bytes, received: float, now: float,
                 action: Callable[[float], StateAction]) -> Reply | None:
        """The state ``data`` (CDR bytes) received at ``received`` (the clock's s) and
        ``now`` (the watchdog's monotonic s); ``action``: the lifecycle's answer to a state
        time (``ControllerLifecycle.on_state``). The command to publish, or None."""
        gap = self.times.arrived(now)
        if gap is not None:
            self.events.info(f'joint states resumed after {gap:.2f} s without any')
        codecs = self.codecs
        if self.core is None or codecs is None:
            self.counters['not_ready'] += 1
            self.events.not_ready('joint state before the nominal model: no command')
            return None
        try:
            stamp_ns, state = codecs.state.decode(data)
        except InterfaceError as err:
            self.reject_state(str(err))
            return None
        step = action(stamp_ns / 1e9)
        if step in (StateAction.INACTIVE, StateAction.STALE):
            self.counters['inactive_states'] += 1
            return None
        if step is StateAction.RESTART:  # bumpless: the law starts from this state
            self.restart()
        started = self.clock()  # (the update's execution time runs from here)
        answer = self.answer(stamp_ns / 1e9, state.q, state.qdot, received)
        if answer is None:
            return None
        try:
            command = codecs.command.encode(answer.out.tau)
        except InterfaceError as err:  # the law checks tau; this is the last line of defence
            self.reject_state(f'no command: {err}')
            return None
        return Reply(command, stamp_ns, answer, started, received)

    def answer(self, t: float, q: Any, qdot: Any, received: float) -> Answer | None:
        """The law's answer to the state ``(q, qdot)`` measured at ``t`` (s), received at
        ``received``, or None: no command (told through :attr:`events`, or diverged)."""
        core, check, events = self.core, self.check, self.events
        assert core is not None and check is not None  # (built)
        if self._pending_gains is not None:
            core.set_gains(self._pending_gains)
            self._pending_gains = None
        last = core.last_time
        times = self.times.step(t, last)
        if times.reset:
            events.info(f'state time went back from {last!r} s to {t!r} s (a new or reset '
                        'simulator): resetting the adaptive state')
            self.counters['time_resets'] += 1
            core.reset()
            self.divergence = None
            last = None
        if times.resumed:
            self.timing.restart()  # (a silence is not a period of the loop)
        self.timing.tick(received)
        splice = self.splice.take(t, core.reference)
        if splice is not None and splice.trajectory is None:
            self.reject_trajectory(splice.reason)
        elif splice is not None and splice.trajectory is not None:
            core.follow(splice.trajectory)
            events.info(splice.line())
        if self.divergence is not None:
            return None  # (the run diverged: no command until a new run)
        long_steps = core.long_steps
        try:
            ref, out = core.update(t, q, qdot)
        except (FftsmControllerError, LawError) as err:
            divergence = check.state(t, q, qdot, core.reference(t).q_d)
            if divergence is not None:
                self._diverged(divergence)
            else:
                self.reject_state(str(err))
            return None
        except ArithmeticError as err:  # a law-core defect must not take the node down
            self.reject_state(f'the law failed at t = {t!r} s with the gains in use '
                              f'({type(err).__name__}: {err})')
            return None
        if core.long_steps > long_steps:
            assert last is not None  # (a long step follows an earlier one)
            self.counters['long_steps'] += 1
            events.long_step(f'{t - last:.3f} s between the states at t = {last:.3f} s and '
                             f'{t:.3f} s: the law integrated over max_dt = {core.max_dt:g} s')
        divergence = check.sample(t, out.e1, out.tau)
        if divergence is not None:
            self._diverged(divergence)
            return None
        return Answer(ref, out, last)

    def sent(self, reply: Reply) -> Iterable[tuple[str, bytes]]:
        """``reply``'s command is published: counted, with its execution time; the
        introspection messages to publish with it ((topic, bytes), each encoded when asked
        for; none without ``publish_introspection``)."""
        self.counters['commands'] += 1
        self.timing.execution_time.add(self.clock() - reply.started)
        answer, stamp_ns = reply.answer, reply.stamp_ns
        t = stamp_ns / 1e9
        if answer.last is None:
            assert self.config is not None  # (built with the core)
            self.events.info(f'first state, t = {t!r} s: the law starts from c_hat = '
                             f'{self.config.c_hat0!r} with dt = 0')
        compute = self.clock() - reply.received
        if compute > OVERRUN_S:
            self.counters['overruns'] += 1
        if not self.publish_introspection:
            return ()
        assert self.codecs is not None  # (built with the core)
        dt = 0.0 if answer.last is None else t - answer.last
        every = (self.counters['commands'] - 1) % self.introspection_every == 0
        return self.codecs.introspection(stamp_ns, answer.ref, answer.out, (
            compute, dt, t, float(self.counters['overruns'])), every)

    def reject_state(self, reason: str) -> None:
        """A state refused: no command."""
        self.counters['rejected_states'] += 1
        self.events.rejected(f'joint state rejected ({self.counters["rejected_states"]} so '
                             f'far), no command: {reason}')

    def _diverged(self, divergence: Divergence) -> None:
        self.divergence = divergence
        self.events.diverged(divergence)

    # --- health -------------------------------------------------------------------------------

    def status(self, lifecycle: ControllerLifecycle, refusal: str, now: float
               ) -> tuple[dict[str, Any], str, bool]:
        """The node's /diagnostics status at ``now`` (monotonic s): its values, its warning
        ('' when it is commanding) and whether it is an error (the run diverged). ``refusal``:
        why the last configure was refused ('' when it was not)."""
        divergence, phase, watchdog = self.divergence, lifecycle.phase, self.times.watchdog
        if divergence is not None:
            return {**self.counters, **divergence.fields()}, divergence.line(), True
        if self.core is None:
            warn = refusal or ('waiting for the nominal model' if lifecycle.autostart_pending
                               else f'{phase.value}: no command until configured and activated')
        elif phase is not Phase.ACTIVE:
            warn = f'{phase.value}: no command until activated'
        elif watchdog.tripped:
            warn = f'no joint state for {watchdog.silence(now):.1f} s'
        else:
            warn = ''
        return {**self.counters, **self.timing.fields()}, warn, False
