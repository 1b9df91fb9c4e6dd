"""The simulator's start gate, ROS-free: when the first state may go out (docs/recording.md).

:class:`StartGate` holds the rule; the simulator node calls :meth:`~StartGate.check` every
gate period with the monotonic time and what it reads of the graph, until it answers start:

- ``/joint_states`` has ``min_subscribers`` subscribers and ``/effort_controller/commands``
  a publisher (the controller creates it only once it has a model), so no early state is lost;
- with a ``recorder_window``, ``min_recorders`` recorders are in sight (``fftsm run`` asks for
  its one: the subscriber count alone can be met by a subscriber a killed process left in the
  graph, or by the recorder's reader before its node is named);
- with a ``recorder_window`` and a recorder publishing its status, the recorder has matched
  every publisher (that the node can see) of the topics it records, so it records them from
  their first message; a recorder that has not after :data:`RECORDER_START_TIMEOUT_S` is not
  waited for any longer (a warning, once);
- all of that has held for ``start_delay`` without a break.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

from fftsm_msgs_py.recorder_link import TopicProgress, unmatched_topics

#: How long (wall s) to wait at start for a recorder to match every publisher it records.
RECORDER_START_TIMEOUT_S = 10.0


class StartCheck(NamedTuple):
    """The gate's answer to one check."""

    start: bool  #: begin stepping now (answered once)
    #: The warning that the recorder is not waited for any longer (once), else None.
    warning: str | None = None


class StartGate:
    """When the simulator begins stepping.

    Args:
        min_subscribers: ``/joint_states`` subscribers to wait for.
        start_delay: wall s every condition must have held before the start.
        recorder_window: the node's ``recorder_window`` parameter (0: no recorder is waited
            for).
        recorder_timeout_s: wall s a recorder is waited for to match every publisher.
        min_recorders: the recorders in sight to wait for (with a ``recorder_window`` only).
    """

    def __init__(self, min_subscribers: int, start_delay: float, recorder_window: int,
                 recorder_timeout_s: float = RECORDER_START_TIMEOUT_S,
                 min_recorders: int = 0) -> None:
        self.min_subscribers = min_subscribers
        self.min_recorders = min_recorders if recorder_window else 0
        self.start_delay = start_delay
        self.recorder_window = recorder_window
        self.recorder_timeout_s = recorder_timeout_s
        self.started = False  #: the gate has answered start
        self._ready_since: float | None = None  # every condition holds since (wall s)
        self._recorder_since: float | None = None  # the recorder is waited for since
        self._warned = False

    def recorder_ready(self, now: float, recorders: int,
                       progress: Mapping[str, TopicProgress] | None,
                       publishers: Callable[[str], int]) -> StartCheck:
        """Whether the recorder lets the run start at ``now`` (monotonic s): no window, no
        recorder (``recorders``: the publishers of its status), or one whose latest
        ``progress`` (None: no status yet) shows every publisher that ``publishers(topic)``
        counts matched; or the timeout is over (with the warning, the first time)."""
        if not self.recorder_window or recorders == 0:
            return StartCheck(True)
        if self._recorder_since is None:
            self._recorder_since = now
        missing = ['(no status yet)'] if progress is None else \
            unmatched_topics(progress, publishers)
        if not missing:
            return StartCheck(True)
        if now - self._recorder_since > self.recorder_timeout_s:
            warning = None
            if not self._warned:
                self._warned = True
                warning = (f'the recorder has not matched every publisher of {missing} after '
                           f'{self.recorder_timeout_s:.0f} s; starting anyway (the bag may '
                           'miss their first messages)')
            return StartCheck(True, warning)
        return StartCheck(False)

    def check(self, now: float, subscribers: int, command_publishers: int, recorders: int,
              progress: Mapping[str, TopicProgress] | None,
              publishers: Callable[[str], int]) -> StartCheck:
        """The check at ``now`` (monotonic s): ``subscribers`` of ``/joint_states``,
        ``command_publishers`` of the commands, the recorder as :meth:`recorder_ready` takes
        it (asked only once both counts are reached). ``start`` is True once, when every
        condition has held for ``start_delay`` s; never again after."""
        if self.started:
            return StartCheck(False)
        recorder = StartCheck(False)
        if subscribers >= self.min_subscribers and command_publishers >= 1 \
                and recorders >= self.min_recorders:
            recorder = self.recorder_ready(now, recorders, progress, publishers)
        if not recorder.start:
            self._ready_since = None
            return recorder
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < self.start_delay:
            return StartCheck(False, recorder.warning)
        self.started = True
        return StartCheck(True, recorder.warning)
