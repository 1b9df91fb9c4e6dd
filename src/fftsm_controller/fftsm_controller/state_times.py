"""The time-reset and gap policy of the controller, ROS-free: when joint states have stopped,
when they resume, and when a state's time going back starts a new run (docs/faults.md).

:class:`StateTimes` holds the state watchdog (``state_timeout``, on monotonic seconds) and what
a silence means for the next state the law uses; the node calls it with the times it reads:

- :meth:`~StateTimes.arrived`: a joint state arrived at ``now``; after a silence that tripped
  the watchdog, the silence it ended (the node logs ``joint states resumed after ...``).
- :meth:`~StateTimes.silent`: the watchdog timer's check: the silence once it has lasted
  ``state_timeout`` (counted once per silence: ``state_timeouts``), else None.
- :meth:`~StateTimes.step`: the law is about to use the state measured at ``t``, the previous
  one it used at ``last``. The time went back to 0 (a new simulator), or to anything earlier
  after a silence (a new or reset simulator that does not start at 0): reset the adaptive
  state and the step clock. Any other state earlier than the last is refused by the core.
  The first state used after a silence also restarts the loop timing (a silence is not a
  period of the loop).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from fftsm_msgs_py.watchdog import Watchdog


class TimeStep(NamedTuple):
    """What the time of the state about to be used means."""

    #: The time went back: reset the adaptive state and the step clock (``time_resets``).
    reset: bool
    #: The first state used since states resumed after a silence: restart the loop timing.
    resumed: bool


class StateTimes:
    """The state watchdog and the time rules of the states the law uses.

    Args:
        timeout: the watchdog's ``state_timeout`` (s, > 0); an attribute, changed at run time.
    """

    def __init__(self, timeout: float = math.inf) -> None:
        #: Silence watchdog on monotonic s; never fed: not expired (nothing has stopped).
        self.watchdog = Watchdog(timeout, expired_unfed=False)
        self._resumed = False  # states resumed after a silence; no state used since

    @property
    def timeout(self) -> float:
        return self.watchdog.timeout

    @timeout.setter
    def timeout(self, value: float) -> None:
        self.watchdog.timeout = value

    def arrived(self, now: float) -> float | None:
        """A joint state arrived at ``now`` (monotonic s): the silence (s) it ended if that
        had tripped the watchdog, else None."""
        gap = self.watchdog.feed(now)
        if gap is not None:
            self._resumed = True
        return gap

    def silent(self, now: float) -> float | None:
        """The silence (s) at ``now`` once it has lasted the timeout, else None (also before
        any state arrived)."""
        if not self.watchdog.check(now):
            return None
        return self.watchdog.silence(now)

    def step(self, t: float, last: float | None) -> TimeStep:
        """The law is about to use the state measured at ``t`` (s); ``last``: the time of the
        previous state it used (None: none since the start or the last reset)."""
        resumed, self._resumed = self._resumed, False
        reset = last is not None and t < last and (t == 0.0 or resumed)
        return TimeStep(reset, resumed)
