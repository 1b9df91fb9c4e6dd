"""The simulator's lockstep hold, ROS-free: the next state waits while the recorder is behind on
the simulator's topics, and what the recorder's status says of the controller (docs/recording.md,
"Lockstep flow control").

:class:`RecorderHold` wraps the node's :class:`~fftsm_msgs_py.recorder_link.RecorderGate` (over
the topics of :func:`gated_topics`, which counts what the node published and what the recorder
wrote) and the :class:`~fftsm_sim.stepping.StepProtocol`; the node calls it with the monotonic
times it reads:

- :meth:`~RecorderHold.on_status`: a recorder status arrived: the gate's progress, and whether
  the recorder is still writing the controller's topics (the topics that are not the
  simulator's own: :data:`OWN_TOPICS`);
- :meth:`~RecorderHold.offer`: the state just reached is published now, or held (the protocol
  then awaits no answer; each hold that begins counts in ``recorder_holds``) until the gate
  opens: the recorder caught up, stalled (the gate's warning, ``recorder_stalls``) or has gone;
- :meth:`~RecorderHold.lockstep_tick`: the protocol's periodic lockstep check
  (:meth:`~fftsm_sim.stepping.StepProtocol.lockstep_tick`), told what the recorder does: quiet
  (:meth:`~RecorderHold.quiet`), writing the controller's topics (:meth:`~RecorderHold.writing`)
  or a window behind on the simulator's own (no re-send then: it would overflow a history).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from fftsm_msgs_py import contract
from fftsm_msgs_py.recorder_link import RecorderGate, TopicProgress
from fftsm_sim.stepping import Action, StepProtocol

#: A recorder silent this long (wall s) is taken to be descheduled: the step is not given up.
RECORDER_QUIET_S = 0.1
#: The simulator's own topics and the rcl ones: what the recorder writes of the others tells
#: whether it is catching up with the controller.
OWN_TOPICS = frozenset({*contract.published_by(contract.SIM_NODE), contract.DIAGNOSTICS,
                        contract.PARAMETER_EVENTS, '/rosout'})


def gated_topics(truth: bool) -> tuple[str, ...]:
    """The simulator's per-step topics (the contract's ``published_by``) that its gate counts:
    ``/sim/true_joint_states`` only when ``truth`` (the node publishes it)."""
    return tuple(t for t in contract.published_by(contract.SIM_NODE, per_step=True)
                 if truth or t != contract.TRUE_JOINT_STATES)


class Released(NamedTuple):
    """The state may go out."""

    #: The gate's warning that it stopped waiting for a stalled recorder, else None.
    stall_warning: str | None = None


class RecorderHold:
    """The next state of one simulator held for its recorder.

    Args:
        gate: the node's recorder gate (window 0: never blocked, nothing is ever held).
        protocol: the node's stepping protocol (told when a state is held back).
    """

    def __init__(self, gate: RecorderGate, protocol: StepProtocol) -> None:
        self.gate = gate
        self.protocol = protocol
        self.held = False  #: the next state waits for the recorder
        self.holds = 0  #: holds begun (``recorder_holds``)
        self.stalls = 0  #: the gate's stalls told so far (``recorder_stalls``)
        #: The recorder's latest progress per topic, None before its first status.
        self.progress: dict[str, TopicProgress] | None = None
        # The recorder's count of the topics that are not the simulator's own, and when it
        # last changed (monotonic s): while it does, the controller may be waiting for it.
        self._others_recorded = 0
        self._others_written = -math.inf

    @property
    def counters(self) -> dict[str, int]:
        """``recorder_holds`` and ``recorder_stalls``, as /diagnostics reports them."""
        return {'recorder_holds': self.holds, 'recorder_stalls': self.stalls}

    def on_status(self, data: bytes, now: float) -> str | None:
        """A recorder status's CDR bytes arrived at ``now`` (monotonic s): None, or why it was
        ignored (malformed)."""
        progress = self.gate.on_status_bytes(data, now)
        if isinstance(progress, str):
            return progress
        self.progress = progress
        others = sum(p.recorded for topic, p in progress.items() if topic not in OWN_TOPICS)
        if others != self._others_recorded:  # the recorder is writing the controller's topics
            self._others_recorded = others
            self._others_written = now
        return None

    def offer(self, now: float, recorder_gone: bool = False) -> Released | None:
        """The state just reached (or the one held) at ``now`` (monotonic s): Released when it
        goes out now, None when it is held. ``recorder_gone``: no recorder publishes its
        status any more (the gate stops waiting for it)."""
        if recorder_gone:
            self.gate.lost()
        if self.gate.blocked(now):
            if not self.held:
                self.held = True
                self.protocol.hold()
                self.holds += 1
            return None
        warning = self.gate.stall_warning()
        if warning:
            self.stalls = self.gate.stalls
        self.held = False
        return Released(warning)

    def quiet(self, now: float) -> bool:
        """The recorder has been silent longer than :data:`RECORDER_QUIET_S` (monotonic s) at
        ``now``: it is taken to be descheduled (never when it is not engaged)."""
        return self.gate.quiet_for(now) > RECORDER_QUIET_S

    def writing(self, now: float, timeout: float) -> bool:
        """The engaged recorder wrote more of the controller's topics within ``timeout`` s
        before ``now`` (monotonic s): the controller may be holding its answer until the
        recorder catches up (its own window)."""
        return self.gate.engaged and now - self._others_written < timeout

    def lockstep_tick(self, now: float) -> Action:
        """The protocol's lockstep check at ``now`` (monotonic s) with what the recorder does
        (:meth:`quiet`; :meth:`writing` within the protocol's ``lockstep_timeout``).

        While the gate is closed (the recorder a window behind on the simulator's topics) the
        wait is extended as for a writing recorder: a re-send is one more message on those
        topics, and three of them past the window overflow a depth-10 writer, whose oldest
        states the recorder has not yet received are then dropped (the gate gives a stalled
        recorder up after its ``stall_timeout_s``, and re-sends resume)."""
        behind = self.gate.blocked(now)
        return self.protocol.lockstep_tick(
            now, recorder_quiet=self.quiet(now),
            recorder_writing=behind or self.writing(now, self.protocol.lockstep_timeout))
