"""The lockstep hold, ROS-free: the newest joint state waits while the recorder is behind on the
controller's topics (docs/recording.md, "Lockstep flow control").

:class:`StateHold` wraps the node's :class:`~fftsm_msgs_py.recorder_link.RecorderGate` (which
counts what the node published and what the recorder wrote); the node calls it with the
monotonic times it reads and answers what it returns:

- :meth:`~StateHold.offer`: a joint state arrived; it is answered now, or held (the newest
  state replaces an older held one: a lockstep simulator re-sends the state it waits for, and
  only the newest needs an answer). Each hold that begins is counted (``recorder_holds``).
- :meth:`~StateHold.release`: the recorder reported progress, or the node's watchdog timer
  ticked; the held state is released once the gate opens (the recorder caught up, stalled,
  or has gone), with the gate's stall warning if it gave up waiting.
"""

from __future__ import annotations

from typing import Generic, NamedTuple, TypeVar

from fftsm_msgs_py.recorder_link import RecorderGate

State = TypeVar('State')


class Released(NamedTuple, Generic[State]):
    """A held state released for its answer."""

    state: State
    #: The gate's warning that it stopped waiting for a stalled recorder, else None.
    stall_warning: str | None
    stalls: int  #: the gate's stalls so far


class StateHold(Generic[State]):
    """At most one joint state (any payload: the node's raw bytes and receive time) held for
    the recorder.

    Args:
        gate: the node's recorder gate (window 0: never blocked, nothing is ever held).
    """

    def __init__(self, gate: RecorderGate) -> None:
        self.gate = gate
        self.holds = 0  #: holds begun (a state held while none was)
        self._held: State | None = None

    @property
    def held(self) -> State | None:
        """The state waiting for the recorder, None when none is."""
        return self._held

    def offer(self, state: State, now_s: float) -> State | None:
        """``state`` arrived at ``now_s`` (monotonic s): the state to answer now, or None
        when it is held for the recorder."""
        if self.gate.blocked(now_s):
            if self._held is None:
                self.holds += 1
            self._held = state  # (the newest state waits for the recorder)
            return None
        return state

    def release(self, now_s: float, recorder_gone: bool = False) -> Released[State] | None:
        """The held state if the gate is open at ``now_s``, else None (also when nothing is
        held). ``recorder_gone``: no recorder publishes its status any more (the gate then
        stops waiting for it)."""
        if self._held is None:
            return None
        if recorder_gone:
            self.gate.lost()
        if self.gate.blocked(now_s):
            return None
        warning = self.gate.stall_warning()
        state, self._held = self._held, None
        return Released(state, warning, self.gate.stalls)
