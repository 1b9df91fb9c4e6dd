"""The trajectory splice (TrajectorySplice), driven at fixed state times (no ROS): a trajectory
taken up at the next state starts from the reference there, without a jump, and reaches its
points at their times from that state."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from fftsm_controller.splice import Splice, TrajectorySplice, spliced
from fftsm_controller.trajectory import Reference, Trajectory
from fftsm_msgs_py import contract
from fftsm_msgs_py.codecs import TrajectoryArrays
from fftsm_tools.scenario import load_scenario

N = len(contract.JOINT_NAMES)
T = 1.3  # s: the state time a trajectory is taken up at


def _reference() -> Trajectory:
    return load_scenario('paper_case1').controller.trajectory(N)


def _points(times: list[float], positions: np.ndarray,
            velocities: np.ndarray | None = None) -> TrajectoryArrays:
    zeros = np.zeros_like(positions)
    return TrajectoryArrays(np.array(times), positions,
                            zeros if velocities is None else velocities, zeros)


def test_a_spliced_trajectory_joins_the_reference_and_reaches_its_points() -> None:
    now = _reference().sample(T)
    goal = np.array([now.q_d + 0.05, now.q_d - 0.02])
    through = np.full(N, 0.01)  # rad/s at the first point
    trajectory = spliced(now, T, _points([0.5, 1.2], goal, np.array([through, np.zeros(N)])))
    np.testing.assert_allclose(trajectory.sample(T).q_d, now.q_d, rtol=0, atol=1e-12)
    # From the right, velocity and acceleration are the reference's too (at T itself the
    # trajectory gives its first point held: PiecewiseQuintic's rule before its start).
    for got, expected in zip(trajectory.sample(T + 1e-9), now, strict=True):
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)  # (jerk x 1 ns)
    np.testing.assert_allclose(trajectory.sample(T + 0.5).q_d, goal[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(trajectory.sample(T + 0.5).qdot_d, through, rtol=0, atol=1e-12)
    end = trajectory.sample(T + 1.2)
    np.testing.assert_allclose(end.q_d, goal[1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(end.qdot_d, 0.0, rtol=0, atol=1e-12)
    # No jump: just after T the motion continues the reference's, to first order.
    h = 1e-6
    np.testing.assert_allclose((trajectory.sample(T + h).q_d - now.q_d) / h, now.qdot_d,
                               rtol=0, atol=1e-5)
    # Inside a segment the velocity is the position's derivative (central difference).
    mid = T + 0.8
    fd = (trajectory.sample(mid + h).q_d - trajectory.sample(mid - h).q_d) / (2 * h)
    np.testing.assert_allclose(trajectory.sample(mid).qdot_d, fd, rtol=0, atol=1e-7)


def test_the_newest_trajectory_is_taken_up_once_at_the_next_state() -> None:
    reference = _reference()
    sampled: list[float] = []

    def sample(t: float) -> Reference:
        sampled.append(t)
        return reference.sample(t)

    splice = TrajectorySplice()
    assert splice.take(T, sample) is None and sampled == []  # (nothing waits: no sample)
    first = _points([1.0], np.ones((1, N)))
    newest = _points([2.0], np.full((1, N), 0.5))
    splice.offer(first)
    splice.offer(newest)
    assert splice.pending is newest
    taken = splice.take(T, sample)
    assert taken is not None and taken.trajectory is not None and sampled == [T]
    expected = spliced(reference.sample(T), T, newest)
    np.testing.assert_array_equal(taken.trajectory.coefficients, expected.coefficients)
    assert (taken.points, taken.t, taken.reason) == (1, T, '')
    assert taken.line() == 'following a joint trajectory of 1 point(s) from t = 1.300 s'
    assert splice.pending is None and splice.take(T + 0.001, sample) is None


@pytest.mark.filterwarnings('ignore::RuntimeWarning')  # (the overflow is the case)
@pytest.mark.parametrize(('points', 'reason'), [
    (_points([0.0], np.zeros((1, N))), r'^times must be >= 2 strictly increasing values'),
    (_points([1e-9], np.full((1, N), 1e300)), r'^its quintic segments overflow \(points too '
                                                r'far apart for their times\)$'),
    (_points([1.0], np.full((1, N), np.inf)), r'^positions must be 2 rows of finite numbers$'),
])
def test_a_trajectory_that_cannot_be_joined_is_refused_with_the_reason(
        points: TrajectoryArrays, reason: str) -> None:
    splice = TrajectorySplice()
    splice.offer(points)
    taken = splice.take(T, _reference().sample)
    assert taken is not None and taken.trajectory is None and taken.points == 1
    assert taken == Splice(None, 1, T, taken.reason)
    assert re.search(reason, taken.reason), taken.reason
    assert splice.pending is None  # (refused: the reference is left as it was)


def test_the_splice_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_controller.splice; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
