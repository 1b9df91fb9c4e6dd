"""A silence watchdog, ROS-free: both nodes' timeouts (docs/faults.md).

The simulator's command watchdog (zero torque once ``command_timeout`` has passed since the
latest valid command) and the controller's state watchdog (a warning once ``state_timeout``
has passed without a joint state) are the same rule on different clocks: this class holds
it, with the time passed in, so that tests drive it at fixed times.

Times are numbers on one clock of the caller's choosing (integer nanoseconds of sim time in
the simulator, so that a lockstep hold lasts exactly ``round(timeout / dt)`` steps; monotonic
seconds in the controller). The watchdog is *expired* at ``now`` once ``now - last_feed >=
timeout``.
"""

from __future__ import annotations


class Watchdog:
    """Expires ``timeout`` after the latest :meth:`feed`; counts each expiry once.

    Args:
        timeout: the allowed silence, in the caller's time unit (> 0).
        expired_unfed: whether a watchdog never fed (or :meth:`unfeed`-ed) counts as expired.
            The simulator's command watchdog is (no command: zero torque); the controller's
            state watchdog is not (nothing has arrived, so nothing has stopped).
    """

    def __init__(self, timeout: float, expired_unfed: bool) -> None:
        self.timeout = timeout
        self._expired_unfed = expired_unfed
        self._last: float | None = None
        self.tripped = False  #: the latest check found it expired, and no feed since
        self.trips = 0  #: how many times a check found it newly expired

    @property
    def last_feed(self) -> float | None:
        """The time of the latest feed (None: never fed, or unfed since)."""
        return self._last

    def feed(self, now: float) -> float | None:
        """Something arrived at ``now``. Returns the silence it ended if the watchdog had
        tripped (``now`` minus the previous feed, None if there was none), else None."""
        gap = None
        if self.tripped and self._last is not None:
            gap = now - self._last
        self.tripped = False
        self._last = now
        return gap

    def unfeed(self) -> None:
        """Forget the latest feed (a reset): expired or not as ``expired_unfed`` says."""
        self._last = None

    def silence(self, now: float) -> float | None:
        """``now`` minus the latest feed (None if unfed)."""
        return None if self._last is None else now - self._last

    def expired(self, now: float) -> bool:
        """Whether ``timeout`` has passed at ``now`` since the latest feed (no side effect)."""
        if self._last is None:
            return self._expired_unfed
        return now - self._last >= self.timeout

    def check(self, now: float) -> bool:
        """:meth:`expired`, recording the trip: counted once per silence."""
        if not self.expired(now):
            self.tripped = False
            return False
        if not self.tripped:
            self.tripped = True
            self.trips += 1
        return True
