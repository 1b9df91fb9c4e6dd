"""How a simulation run ends, ROS-free: at its duration or at a divergence, with which exit code
(docs/faults.md), and the wall time it stepped.

:class:`RunEnd` holds the policy; the simulator node asks it before each step and tells it what
happened:

- :meth:`~RunEnd.due`: the step index has reached the planned end (``duration`` / ``dt``
  steps; an unbounded run never ends so);
- :meth:`~RunEnd.finish`: the duration was reached: the final log line, and exit code 0 if
  ``exit_at_end`` (the first code decided is the node's: a later end does not change it);
- :meth:`~RunEnd.diverge`: the plant state is no longer finite: the reason (``diverged at t =
  ...``, on /diagnostics), the error line, exit code 1; no step after it;
- :meth:`~RunEnd.began` and :meth:`~RunEnd.wall_time`: the wall time since stepping began,
  until the end once it is reached.
"""

from __future__ import annotations

from collections.abc import Mapping


def end_step(duration: float, dt: float) -> int | None:
    """The step index at which a run of ``duration`` s ends with steps of ``dt`` s, None for an
    unbounded one (``duration`` <= 0)."""
    return round(duration / dt) if duration > 0 else None


class RunEnd:
    """When and how one simulation run ends.

    Args:
        end_step: the step index of the planned end (:func:`end_step`), None: unbounded.
        exit_at_end: the node exits (code 0) once the duration is reached.
    """

    def __init__(self, end_step: int | None, exit_at_end: bool) -> None:
        self.end_step = end_step
        self.exit_at_end = exit_at_end
        self.failure = ''  #: why the run stopped early (diverged), '' while it runs
        self.exit_code: int | None = None  #: the code the node exits with, once decided
        #: Monotonic s of the first step, then of each end reached (a reset may run it again).
        self.stepping_wall: list[float] = []

    @property
    def finished(self) -> bool:
        """The duration has been reached (at least once)."""
        return len(self.stepping_wall) > 1

    def began(self, wall: float) -> None:
        """Stepping began at ``wall`` (monotonic s)."""
        self.stepping_wall = [wall]

    def wall_time(self, now: float) -> float | None:
        """Wall s since stepping began, until ``now`` (monotonic s) or the latest end once one
        is reached; None before the start."""
        if not self.stepping_wall:
            return None
        end = self.stepping_wall[-1] if self.finished else now
        return end - self.stepping_wall[0]

    def due(self, step_index: int) -> bool:
        """The state at ``step_index`` is the planned end's: no step from it."""
        return self.end_step is not None and step_index >= self.end_step

    def _decide(self, code: int) -> int | None:
        if self.exit_code is not None:
            return None
        self.exit_code = code
        return code

    def finish(self, wall: float, sim_time: float, counters: Mapping[str, int]
               ) -> tuple[str, int | None]:
        """The duration was reached at ``wall`` (monotonic s), simulation time ``sim_time``
        (s): the log line with the ``counters``, and the exit code if it is decided now (0
        with ``exit_at_end``, else None)."""
        self.stepping_wall.append(wall)
        line = f'duration reached at t = {sim_time:.3f} s: ' + ', '.join(
            f'{k} {v}' for k, v in counters.items())
        return line, self._decide(0) if self.exit_at_end else None

    def diverge(self, sim_time: float, reason: str, torque: list[float]
                ) -> tuple[str, int | None]:
        """The plant state at ``sim_time`` (s) is not finite (``reason``, the codec's) after
        ``torque`` (N*m): the error line, and exit code 1 if none was decided before."""
        self.failure = f'diverged at t = {sim_time:.3f} s'
        line = (f'the simulation diverged: the plant state at t = {sim_time:.3f} s is not '
                f'finite ({reason}) after the torque {torque!r} N*m; stopping')
        return line, self._decide(1)
