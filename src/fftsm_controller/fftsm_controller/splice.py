"""The trajectory splice, ROS-free: a joint trajectory received on ``~/joint_trajectory`` taken
up at the next state, from the reference there (ros2_control's joint_trajectory_controller
semantics; docs/interfaces.md).

:class:`TrajectorySplice` holds the newest trajectory received (already decoded and checked
against the controlled joints, ``fftsm_msgs_py.codecs.joint_trajectory_to_arrays``) until the
node's update path takes it up at the state time ``t``: its points' times count from ``t``,
and the new reference starts from the current one's position, velocity and acceleration at
``t`` (quintic segments: no jump in the reference, :func:`spliced`). A trajectory that cannot
be built so is refused with the reason and the reference is left as it was.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from fftsm_controller.trajectory import PiecewiseQuintic, Reference, TrajectoryError

if TYPE_CHECKING:  # (the codecs module imports the message types)
    from fftsm_msgs_py.codecs import TrajectoryArrays


def spliced(now: Reference, t: float, points: TrajectoryArrays) -> PiecewiseQuintic:
    """The trajectory from the reference ``now`` at ``t`` (s) through ``points``, whose times
    count from ``t``.

    Raises:
        TrajectoryError: the points cannot be joined so (times, shapes), or the quintic
            segments overflow.
    """
    trajectory = PiecewiseQuintic.through(
        [t, *(t + points.times)], [now.q_d, *points.positions],
        [now.qdot_d, *points.velocities], [now.qddot_d, *points.accelerations])
    if not np.isfinite(trajectory.coefficients).all():
        raise TrajectoryError('its quintic segments overflow (points too far apart for '
                              'their times)')
    return trajectory


class Splice(NamedTuple):
    """A trajectory taken up (or refused) at a state time."""

    trajectory: PiecewiseQuintic | None  #: the new reference; None: refused
    points: int  #: the points received
    t: float  #: the state time it was taken up at (s)
    reason: str  #: why it was refused ('' when taken up)

    def line(self) -> str:
        """The node's log line of a trajectory taken up."""
        return f'following a joint trajectory of {self.points} point(s) from t = {self.t:.3f} s'


class TrajectorySplice:
    """The trajectory waiting for the next state (at most one: the newest)."""

    def __init__(self) -> None:
        self._pending: TrajectoryArrays | None = None

    @property
    def pending(self) -> TrajectoryArrays | None:
        return self._pending

    def offer(self, points: TrajectoryArrays) -> None:
        """``points`` arrived: taken up at the next state (an earlier one not yet taken up is
        replaced)."""
        self._pending = points

    def clear(self) -> None:
        self._pending = None

    def take(self, t: float, reference: Callable[[float], Reference]) -> Splice | None:
        """The waiting trajectory spliced at the state time ``t`` (s) into the reference
        that ``reference(t)`` samples; None when none is waiting."""
        points = self._pending
        if points is None:
            return None
        now = reference(t)
        try:
            splice = Splice(spliced(now, t, points), points.times.size, t, '')
        except TrajectoryError as err:
            splice = Splice(None, points.times.size, t, str(err))
        self._pending = None
        return splice
