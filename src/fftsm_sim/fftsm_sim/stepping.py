"""The simulator's stepping protocol, ROS-free: which command a step applies, and when.

:class:`StepProtocol` holds every decision the simulator node makes per step (docs/faults.md,
docs/recording.md); the node only moves bytes and calls it with the times it reads:

- :meth:`~StepProtocol.on_command`: a valid command arrived; in lockstep, whether it answers
  the state awaiting one (then the node steps), or is the late repeat of an answer already
  used (dropped, ``stale_commands``).
- :meth:`~StepProtocol.torque_for_step`: the torque the next step applies: the latest
  command, or zero once the command watchdog has expired (``watchdog_trips``).
- :meth:`~StepProtocol.lockstep_tick`: the periodic check while a state awaits its answer:
  wait, re-send the state (``state_resends``), or give the step up and hold the previous
  command (``missed_commands``).
- :meth:`~StepProtocol.realtime_tick`: a real-time step without a fresh command is a counted
  miss; the timer's deviation from ``dt`` is kept.

Lockstep rules: the first state (t = 0) is re-sent until it is answered, however long
discovery takes. A late answer to a re-sent state repeats bit for bit the answer already used
(the controller sees the same state again, with dt = 0): one such repeat per re-sent state is
dropped, any other command is an answer. While the watchdog holds zero torque the controller
is taken to be gone and no repeat is expected. While the recorder is writing the controller's
topics (the controller may be holding its answer for it) the wait is extended instead.
"""

from __future__ import annotations

import enum

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.watchdog import Watchdog

Vector = NDArray[np.float64]

#: Samples kept by the timing statistics (10 s at 1 kHz).
STATS_WINDOW = 10000


class RingBuffer:
    """The last ``size`` samples of a scalar (allocated once, with a scratch copy for the
    statistics: they run on the simulator's step thread, every diagnostics period)."""

    def __init__(self, size: int) -> None:
        self._data = np.zeros(size)
        self._scratch = np.empty(size)
        self._count = 0

    def append(self, value: float) -> None:
        self._data[self._count % self._data.size] = value
        self._count += 1

    def percentile(self, pct: float, absolute: bool = False) -> float | None:
        """One percentile of the window (of its magnitudes if ``absolute``); None if empty."""
        values = self.percentiles((pct,), absolute=absolute)
        if values is None:
            return None
        (value,) = values
        return value

    def percentiles(self, pcts: tuple[float, ...], *, absolute: bool
                    ) -> tuple[float, ...] | None:
        """Percentiles of the window, interpolated linearly between the ranks as numpy's
        default method does, from one in-place sort of a scratch copy: ``np.percentile``
        took 0.2 ms a window of 10 000 samples, the sort 0.04 ms, and the statistics run
        on the simulator's step thread (docs/performance.md). None if empty."""
        n = min(self._count, self._data.size)
        if n == 0:
            return None
        window = self._scratch[:n]
        if absolute:
            np.abs(self._data[:n], out=window)
        else:
            window[:] = self._data[:n]
        window.sort()
        out = []
        for pct in pcts:  # (0 <= pct <= 100: rank <= n - 1)
            rank = (n - 1) * pct / 100.0
            low = int(rank)
            high = min(low + 1, n - 1)
            out.append(float(window[low] + (rank - low) * (window[high] - window[low])))
        return tuple(out)


class Action(enum.Enum):
    """What the node does after a protocol call."""

    WAIT = 'wait'  #: nothing now
    ADVANCE = 'advance'  #: step the plant with torque_for_step() and publish the next state
    RESEND = 'resend'  #: publish the current state again


class StepProtocol:
    """The lockstep/real-time stepping rules and the command watchdog of one simulator.

    Args:
        n: joints (the command length).
        lockstep: lockstep (True) or real-time (False) stepping.
        command_timeout_ns: the command watchdog's timeout, node-clock ns.
        lockstep_timeout: wall s a published state waits for its answer before a re-send.
        lockstep_retries: re-sends of a state before its step is given up (once the run has
            been answered at least once).
        lockstep_patience: wall s the first unanswered state after an answered one is waited
            for (re-sent every ``lockstep_timeout``) before its step may be given up. A
            controller that has been answering and stalls (a loaded machine) is waited for; a
            step given up would make the run depend on the load. After a step given up, each
            state waits only ``lockstep_timeout`` x (1 + ``lockstep_retries``) until an answer
            comes again (a dead or inactive controller).

    The four timing settings are attributes, changed at run time by the node's parameters.
    Wall times are monotonic seconds; node-clock times integer nanoseconds (sim time in
    lockstep).
    """

    def __init__(self, n: int, lockstep: bool, command_timeout_ns: int,
                 lockstep_timeout: float, lockstep_retries: int,
                 lockstep_patience: float = 0.0) -> None:
        self.lockstep = lockstep
        self.lockstep_timeout = lockstep_timeout
        self.lockstep_retries = lockstep_retries
        self.lockstep_patience = lockstep_patience
        self.watchdog = Watchdog(command_timeout_ns, expired_unfed=True)
        self.tau = np.zeros(n)  #: the latest valid command (N*m)
        self.applied = np.zeros(n)  #: the torque applied over the last step (N*m)
        self.counters = {'missed_commands': 0, 'watchdog_trips': 0, 'state_resends': 0,
                         'stale_commands': 0, 'skipped_periods': 0}
        #: State-to-command latency (wall s) and, in real time, the step timer's deviation
        #: from dt (wall s), over the last STATS_WINDOW steps.
        self.latency = RingBuffer(STATS_WINDOW)
        self.jitter = RingBuffer(STATS_WINDOW)
        self.awaiting = False  #: a published state awaits its answer
        self._fresh = False  # a command arrived since the last state was published
        self._sent_wall: float | None = None  # None: no state published yet
        self._resends = 0  # re-sends of the current state
        self._first_sent_wall = 0.0  # when the current state first went out
        self._gave_up = False  # a step has been given up since the last answer
        self._stale_expected = 0  # late repeats still to drop
        self._answered = False  # a command has been used since the start (or a reset)
        self._last_tick: float | None = None
        self._first_tick: float | None = None  # the grid of the real-time timer
        self._ticks = 0  # ticks since the first

    @property
    def command_timeout_ns(self) -> int:
        return int(self.watchdog.timeout)

    @command_timeout_ns.setter
    def command_timeout_ns(self, value: int) -> None:
        self.watchdog.timeout = value

    @property
    def zero_torque(self) -> bool:
        """The watchdog held zero torque over the last step."""
        return self.watchdog.tripped

    def start(self, now_ns: int, wall: float | None = None) -> None:
        """Stepping begins: the watchdog counts from now; in real time the timer's grid from
        ``wall`` (monotonic s; its first tick is due a period later), so that a first tick that
        comes late counts its skipped periods as any other."""
        self.watchdog.feed(now_ns)
        if wall is not None:
            self._first_tick = self._last_tick = wall
            self._ticks = 0

    def reset(self) -> None:
        """The plant went back to t = 0: no command until the next one arrives."""
        self.tau[:] = 0.0
        self.applied[:] = 0.0
        self.watchdog.unfeed()
        self._answered = False
        self._gave_up = False

    def on_command(self, tau: Vector, now_ns: int, wall: float) -> Action:
        """A valid command ``tau`` arrived at ``now_ns`` (node clock), ``wall`` (monotonic s).

        Returns ADVANCE when it answers the state awaiting one in lockstep, else WAIT (a late
        repeat is dropped, counted in ``stale_commands``; in real time the next tick uses it).
        """
        if self._stale_expected > 0 and np.array_equal(tau, self.tau):
            self._stale_expected -= 1  # a late answer to a re-sent state: already used
            self.counters['stale_commands'] += 1
            return Action.WAIT
        self.tau = tau
        self._answered = True
        self._gave_up = False
        self.watchdog.feed(now_ns)
        if not self._fresh and self._sent_wall is not None:  # the first answer to a state
            self.latency.append(wall - self._sent_wall)
        self._fresh = True
        return Action.ADVANCE if self.lockstep and self.awaiting else Action.WAIT

    def realtime_tick(self, wall: float, dt: float, step: bool = True) -> None:
        """The real-time timer fired at ``wall`` (period ``dt`` s): count a step without a
        fresh command as missed, keep the timer's deviation, and count the periods the timer
        skipped (it fires once for a late period, so simulation time falls behind wall time
        by one step for each: ``skipped_periods``).

        The timer keeps to its grid (each period from the last scheduled time, the past ones
        skipped), so the periods skipped are the grid's periods since the first tick less the
        ticks that came. Counted tick by tick from each interval instead, a step that takes
        longer than the period undercounted them: ticks 1.16 ms apart each looked like one
        period while every sixth or seventh period was skipped (the timer at "863 Hz").
        ``step=False``: the tick that ends the run (no step, so no miss), counted on the grid
        so that a stall before it is counted too."""
        if self._last_tick is not None:
            self.jitter.append(wall - self._last_tick - dt)
            self._ticks += 1
            assert self._first_tick is not None
            behind = round((wall - self._first_tick) / dt) - self._ticks
            self.counters['skipped_periods'] = max(self.counters['skipped_periods'], behind)
        else:
            self._first_tick = wall
        self._last_tick = wall
        if step and not self._fresh:
            self.counters['missed_commands'] += 1

    def torque_for_step(self, now_ns: int) -> Vector:
        """The torque the step starting at ``now_ns`` applies (the :attr:`applied` buffer):
        the latest command, or zero once ``command_timeout_ns`` has passed without one."""
        if self.watchdog.check(now_ns):
            self.counters['watchdog_trips'] = self.watchdog.trips
            self._stale_expected = 0  # no controller: the next answer is a fresh one
            self.applied[:] = 0.0
        else:
            self.applied[:] = self.tau
        return self.applied

    def published(self, wall: float, resend: bool) -> None:
        """A state went out at ``wall`` (a re-send of the current one if ``resend``)."""
        if not resend:
            self._fresh = False
            self._resends = 0
            self._first_sent_wall = wall
        self.awaiting = True
        self._sent_wall = wall

    def hold(self) -> None:
        """The next state is held back (for the recorder, or at the end): nothing awaits."""
        self.awaiting = False

    def lockstep_tick(self, wall: float, recorder_quiet: bool, recorder_writing: bool
                      ) -> Action:
        """The periodic lockstep check at ``wall`` (monotonic s).

        Args:
            recorder_quiet: the recorder has been silent long enough to be descheduled: wait
                for it, give nothing up.
            recorder_writing: the recorder is still writing the controller's topics (which
                the controller may be holding its answer for): extend the wait.

        Returns RESEND (re-send the current state), ADVANCE (the step is given up: step with
        the previous command) or WAIT.
        """
        if not self.lockstep or not self.awaiting or recorder_quiet or \
                self._sent_wall is None or wall - self._sent_wall <= self.lockstep_timeout:
            return Action.WAIT
        if recorder_writing:
            # A missed step would make the run depend on the load, a re-send is noise.
            self._sent_wall = wall
            return Action.WAIT
        patient = not self._gave_up and wall - self._first_sent_wall <= self.lockstep_patience
        if self._resends < self.lockstep_retries or not self._answered or patient:
            self._resends += 1
            if not self.watchdog.tripped:
                self._stale_expected += 1
            self.counters['state_resends'] += 1
            return Action.RESEND
        self.counters['missed_commands'] += 1
        self._gave_up = True
        return Action.ADVANCE
