"""The docs/design.md metrics on hand-made signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fftsm_tools.analysis.metrics import (
    attitude_angle,
    chattering_index,
    compute_metrics,
    rms_after,
    settling_time,
    total_variation,
)


def column(values: list[float] | np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1, 1)


T = np.arange(6) * 0.1  # s


def test_a_signal_that_never_settles_has_no_settling_time() -> None:
    assert settling_time(T, column([1.0, 0.5, 0.1, 0.01, 0.001, 0.5]), 0.01) is None
    assert settling_time(T, column(np.ones(6)), 0.01) is None


def test_a_signal_always_inside_the_band_settles_at_the_first_sample() -> None:
    assert settling_time(T, column([0.01, -0.01, 0.0, 0.005, -0.002, 0.01]), 0.01) == T[0]


def test_a_signal_that_leaves_the_band_once_settles_after_its_return() -> None:
    # Inside, outside at t = 0.2 s, inside again from t = 0.3 s to the end.
    x = column([0.001, 0.002, -0.5, 0.003, -0.001, 0.0])
    assert settling_time(T, x, 0.01) == pytest.approx(0.3)


def test_the_band_is_closed_and_the_worst_joint_decides() -> None:
    x = np.zeros((6, 3))
    x[:, 2] = [1.0, 1.0, 0.01, 0.01, 0.01, 0.01]  # exactly at the tolerance: inside
    x[:, 1] = [0.0, 0.0, 0.0, -0.02, 0.0, 0.0]  # another joint leaves at t = 0.3 s
    assert settling_time(T, x, 0.01) == pytest.approx(0.4)


def test_rms_after_a_time_is_over_the_window_and_none_without_one() -> None:
    x = np.array([[10.0, 10.0], [3.0, -4.0], [0.0, 0.0]])
    t = np.array([0.0, 1.0, 2.0])
    assert rms_after(t, x, 1.0) == pytest.approx(math.sqrt((9 + 16) / 4))
    assert rms_after(t, x, None) is None


def test_chattering_index_is_small_for_a_smooth_torque_and_large_for_a_square_wave() -> None:
    t = np.linspace(0.0, 2 * math.pi, 6284)  # about 1 ms steps over one period
    smooth = column(np.sin(t))
    # One period of sin has total variation 4: 4 / (2 pi) N*m/s.
    assert chattering_index(t, smooth, 0.0) == pytest.approx(4 / (2 * math.pi), rel=1e-6)
    amplitude = 0.1  # N*m, sign flipped every step: bang-bang chattering
    square = smooth + column(amplitude * (-1.0) ** np.arange(t.size))
    chatter = chattering_index(t, square, 0.0)
    jumps = 2 * amplitude * (t.size - 1) / (t[-1] - t[0])
    assert chatter == pytest.approx(jumps, rel=0.01)  # the sine adds at most 4 / (2 pi)
    assert chatter > 100 * chattering_index(t, smooth, 0.0)


def test_chattering_index_counts_only_the_window_and_is_zero_without_two_samples() -> None:
    t = np.arange(5.0)
    tau = column([0.0, 10.0, 0.0, 1.0, 0.0])
    assert chattering_index(t, tau, 2.0) == pytest.approx(2.0 / 2.0)
    assert chattering_index(t, tau, 4.0) == 0.0
    assert total_variation(tau) == 22.0


def quat_axis_angle(axis: list[float], angle: float) -> np.ndarray:
    """Unit quaternion [x, y, z, w] of a rotation by ``angle`` rad about ``axis``."""
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return np.array([*(math.sin(angle / 2) * a), math.cos(angle / 2)])


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p * q of [x, y, z, w] quaternions."""
    pv, pw, qv, qw = p[:3], p[3], q[:3], q[3]
    return np.array([*(pw * qv + qw * pv + np.cross(pv, qv)), pw * qw - pv @ qv])


def run_metrics(quaternions: list[np.ndarray]) -> dict:
    k = len(quaternions)
    t = np.linspace(0.0, 1.0, k)
    zeros = np.zeros((k, 7))
    return compute_metrics(t, zeros, zeros, zeros, base_quat_xyzw=np.array(quaternions))


def test_attitude_drift_of_a_known_rotation_is_its_angle() -> None:
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    rotation = quat_axis_angle([1.0, 2.0, 2.0], 0.3)
    assert run_metrics([identity, rotation])['base_attitude_drift_rad'] == pytest.approx(0.3)
    # Relative to a non-identity start, and through the double cover (-q is the same attitude).
    start = quat_axis_angle([0.0, 0.0, 1.0], 1.0)
    end = quat_multiply(start, quat_axis_angle([1.0, 0.0, 0.0], 0.25))
    drift = run_metrics([start, identity, -end])['base_attitude_drift_rad']
    assert drift == pytest.approx(0.25, rel=1e-9)
    assert run_metrics([start, start])['base_attitude_drift_rad'] == 0.0
    np.testing.assert_allclose(attitude_angle(np.array([identity, rotation, -rotation])),
                               [0.0, 0.3, 0.3], atol=1e-15)


def test_compute_metrics_reports_every_design_metric() -> None:
    t = np.linspace(0.0, 2.0, 201)
    e1 = column(0.1 * np.exp(-5 * t))
    e2 = column(-0.5 * np.exp(-5 * t))
    tau = np.column_stack([np.cos(t), 3.0 * np.ones_like(t)])
    m = compute_metrics(t, e1, e2, tau, effort_limit=np.array([10.0, 2.5]), missed_steps=0)
    assert m['settling_time_s']['position'] == pytest.approx(
        t[np.flatnonzero(0.1 * np.exp(-5 * t) > 1e-3)[-1] + 1])
    # |e2| = 0.5 exp(-5 t) falls below 1e-2 rad/s (VELOCITY_TOL) for good after
    # t = ln(50) / 5 = 0.782 s: the next sample, 0.79 s.
    assert m['settling_time_s']['velocity'] == pytest.approx(
        t[np.flatnonzero(0.5 * np.exp(-5 * t) > 1e-2)[-1] + 1])
    assert m['settling_time_s']['velocity'] == pytest.approx(0.79)
    assert m['final_abs_error']['position'] == pytest.approx(0.1 * math.exp(-10))
    assert m['peak_torque_Nm'] == 3.0
    assert m['saturation_count'] == t.size  # joint 2 is above its 2.5 N*m limit throughout
    assert m['missed_steps'] == 0 and m['samples'] == t.size and m['duration_s'] == 2.0
    assert m['base_attitude_drift_rad'] is None
