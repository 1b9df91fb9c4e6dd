"""fftsm_tools.analysis.metrics against plain-loop oracles from docs/design.md's definitions.

Each metric is computed here a second way (Python loops over samples and joints; the base
drift from rotation matrices rather than quaternion dot products), on random signals whose
shapes reach every branch: several joints, bands left and re-entered, windows of 0, 1 and
more samples, tolerances met exactly. config/mutation/metrics.toml runs these.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fftsm_tools.analysis import metrics
from fftsm_tools.analysis.metrics import (
    POSITION_TOL,
    VELOCITY_TOL,
    chattering_index,
    compute_metrics,
    flatten_metrics,
    rms_after,
    settling_time,
    total_variation,
)


def settling_oracle(t: np.ndarray, x: np.ndarray, tol: float) -> float | None:
    """Walk back from the end while every joint is inside the closed band."""
    k = len(t)
    first_inside = k
    while first_inside > 0 and all(abs(v) <= tol for v in x[first_inside - 1]):
        first_inside -= 1
    return None if first_inside == k else float(t[first_inside])


def rms_oracle(t: np.ndarray, x: np.ndarray, t0: float | None) -> float | None:
    if t0 is None:
        return None
    values = [v for k in range(len(t)) if t[k] >= t0 for v in x[k]]
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else None


def tv_oracle(x: np.ndarray) -> float:
    return sum(abs(x[k + 1][i] - x[k][i]) for k in range(len(x) - 1) for i in range(len(x[0])))


def chatter_oracle(t: np.ndarray, tau: np.ndarray, t0: float) -> float:
    ks = [k for k in range(len(t)) if t[k] >= t0]
    if len(ks) < 2:
        return 0.0
    return tv_oracle(tau[ks]) / (t[ks[-1]] - t[ks[0]])


def rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion [x, y, z, w] (normalised here)."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def angle_between(q0: np.ndarray, q1: np.ndarray) -> float:
    r = rotation(q0).T @ rotation(q1)
    return math.acos(max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0)))


def random_run(rng: np.random.Generator, k: int, n: int, settle_at: int | None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Times with uneven steps from a non-zero start, and an error that is outside 1e-3
    (or 1e-2) until ``settle_at`` and inside after it (None: outside at the end)."""
    t = 0.5 + np.cumsum(rng.uniform(0.001, 0.01, k))
    x = rng.uniform(-1.0, 1.0, (k, n)) * 1e-3  # inside the position band
    if settle_at is None:
        x[-1, rng.integers(n)] = 0.5
    else:
        x[:settle_at, rng.integers(n)] = 0.2
    return t, x


@pytest.mark.parametrize('seed', range(6))
def test_every_metric_equals_its_loop_oracle_on_random_runs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k, n = int(rng.integers(5, 40)), int(rng.integers(1, 5))
    settle_at = [None, 0, 1, k // 2, k - 1, k - 2][seed]
    t, e1 = random_run(rng, k, n, settle_at)
    e2 = e1 * 10.0  # inside the velocity band exactly where e1 is inside the position band
    tau = rng.normal(0.0, 3.0, (k, n))
    limit = rng.uniform(1.0, 5.0, n)
    quats = rng.normal(size=(k, 4))
    m = compute_metrics(t, e1, e2, tau, base_quat_xyzw=quats, effort_limit=limit,
                        missed_steps=seed)
    ts = settling_oracle(t, e1, POSITION_TOL)
    assert m['settling_time_s'] == {'position': ts, 'velocity': settling_oracle(t, e2, 1e-2)}
    assert m['tolerances'] == {'position_rad': 1e-3, 'velocity_rad_s': 1e-2}
    assert m['final_abs_error']['position'] == max(abs(v) for v in e1[-1])
    assert m['final_abs_error']['velocity'] == max(abs(v) for v in e2[-1])
    for key, x in (('position', e1), ('velocity', e2)):
        want = rms_oracle(t, x, m['settling_time_s'][key])
        got = m['rms_after_settling'][key]
        assert got == (None if want is None else pytest.approx(want, rel=1e-12))
    assert m['peak_torque_Nm'] == max(abs(v) for row in tau for v in row)
    assert m['torque_total_variation_Nm'] == pytest.approx(tv_oracle(tau), rel=1e-12)
    chatter_from = ts if ts is not None else t[0] + (t[-1] - t[0]) / 2
    assert m['chattering_index'] == pytest.approx(chatter_oracle(t, tau, chatter_from),
                                                  rel=1e-12)
    assert m['base_attitude_drift_rad'] == pytest.approx(angle_between(quats[0], quats[-1]),
                                                         abs=1e-7)
    assert m['saturation_count'] == sum(any(abs(tau[j][i]) > limit[i] for i in range(n))
                                        for j in range(k))
    assert m['missed_steps'] == seed
    assert m['duration_s'] == t[-1] - t[0] and m['samples'] == k


def test_the_tolerances_are_those_of_docs_design() -> None:
    assert (POSITION_TOL, VELOCITY_TOL) == (1e-3, 1e-2)


def test_settling_at_the_edges_of_the_band_and_the_run() -> None:
    t = np.array([1.0, 2.0, 3.0, 4.0])
    tol = 0.25  # a power of two: |x| = tol is exactly representable
    # Exactly at the tolerance is inside; just above is outside.
    assert settling_time(t, np.full((4, 2), tol), tol) == 1.0
    assert settling_time(t, np.array([[0.0], [0.0], [0.0], [np.nextafter(tol, 1)]]), tol) is None
    # A negative excursion counts by its magnitude.
    assert settling_time(t, np.array([[0.0], [-0.3], [0.0], [0.0]]), tol) == 3.0
    # Outside only at the first sample: the second one.
    assert settling_time(t, np.array([[0.0, 9.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
                         tol) == 2.0
    # One sample: inside gives its time, outside gives None.
    assert settling_time(t[:1], np.array([[0.1]]), tol) == 1.0
    assert settling_time(t[:1], np.array([[0.3]]), tol) is None
    assert settling_oracle(t[:1], np.array([[0.3]]), tol) is None


def test_rms_after_counts_the_sample_at_t0_and_none_for_an_empty_window() -> None:
    t = np.array([0.0, 1.0, 2.0])
    x = np.array([[100.0], [3.0], [4.0]])
    assert rms_after(t, x, 1.0) == pytest.approx(math.sqrt((9 + 16) / 2))
    assert rms_after(t, x, 2.0) == 4.0
    assert rms_after(t, x, 2.5) is None
    assert rms_after(t, x, None) is None


def test_chattering_counts_from_t0_inclusive_and_needs_two_samples() -> None:
    t = np.array([0.0, 1.0, 3.0, 7.0])
    tau = np.array([[0.0, 0.0], [5.0, -1.0], [2.0, 1.0], [2.0, 4.0]])
    # From t = 1 s: |2-5| + |1+1| + 0 + |4-1| = 8 over 6 s.
    assert chattering_index(t, tau, 1.0) == pytest.approx(8.0 / 6.0)
    assert chattering_index(t, tau, 3.0) == pytest.approx(3.0 / 4.0)
    assert chattering_index(t, tau, 7.0) == 0.0
    assert chattering_index(t, tau, 8.0) == 0.0
    assert total_variation(tau) == 5 + 1 + 3 + 2 + 0 + 3


def test_a_run_that_never_settles_measures_chattering_over_its_second_half() -> None:
    t = np.array([2.0, 3.0, 4.0, 5.0, 6.0])
    e = np.ones((5, 1))
    tau = np.array([[0.0], [10.0], [0.0], [1.0], [3.0]])
    m = compute_metrics(t, e, e, tau)
    assert m['settling_time_s'] == {'position': None, 'velocity': None}
    assert m['rms_after_settling'] == {'position': None, 'velocity': None}
    # The second half starts at t = 4 s: |1-0| + |3-1| over 2 s.
    assert m['chattering_index'] == pytest.approx(3.0 / 2.0)
    assert m['base_attitude_drift_rad'] is None and m['saturation_count'] is None
    assert m['missed_steps'] is None and m['duration_s'] == 4.0 and m['samples'] == 5


def test_the_drift_of_an_unnormalised_or_antipodal_attitude_and_of_an_empty_one() -> None:
    k = 3
    t = np.arange(k, dtype=np.float64)
    z = np.zeros((k, 1))
    q0 = np.array([0.0, 0.0, 0.0, 2.0])  # the identity, scaled
    angle = 0.7
    q1 = -3.0 * np.array([math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2)])
    m = compute_metrics(t, z, z, z, base_quat_xyzw=np.array([q0, q0, q1]))
    assert m['base_attitude_drift_rad'] == pytest.approx(angle, rel=1e-12)
    # Rounding may put |dot| a hair above 1 for equal attitudes: still 0, not a math error.
    q = np.array([0.1, 0.2, 0.3, 0.9])
    m = compute_metrics(t, z, z, z, base_quat_xyzw=np.array([q, q, q * 1.0000000001]))
    assert m['base_attitude_drift_rad'] == pytest.approx(0.0, abs=1e-6)
    empty = compute_metrics(t, z, z, z, base_quat_xyzw=np.zeros((0, 4)))
    assert empty['base_attitude_drift_rad'] is None


def test_saturation_is_strictly_above_the_limit_and_counts_samples_not_joints() -> None:
    t = np.arange(4, dtype=np.float64)
    z = np.zeros((4, 2))
    tau = np.array([[2.0, -3.0], [2.1, 0.0], [-5.0, 5.0], [0.0, 0.0]])
    m = compute_metrics(t, z, z, tau, effort_limit=np.array([2.0, 3.0]))
    assert m['saturation_count'] == 2  # rows 1 and 2; row 0 is at the limits
    assert m['peak_torque_Nm'] == 5.0


def test_flatten_joins_nested_keys_with_dots_at_any_depth() -> None:
    nested = {'a': {'b': 1, 'c': {'d': None}}, 'e': 2.5, 'f': {}}
    assert flatten_metrics(nested) == {'a.b': 1, 'a.c.d': None, 'e': 2.5}
    assert flatten_metrics({'x': 1}, 'p.') == {'p.x': 1}
    flat = flatten_metrics(compute_metrics(np.arange(3.0), np.zeros((3, 1)),
                                           np.zeros((3, 1)), np.zeros((3, 1))))
    assert 'settling_time_s.position' in flat and 'samples' in flat
    assert not any(isinstance(v, dict) for v in flat.values())


def test_the_attitude_angle_of_each_sample_matches_the_rotation_matrices() -> None:
    rng = np.random.default_rng(7)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    want = [angle_between(identity, row) for row in q]
    np.testing.assert_allclose(metrics.attitude_angle(q), want, atol=1e-7)


def test_a_long_run_that_never_settles_has_no_settling_time() -> None:
    # Past 256 samples: the last index is an integer CPython does not keep one object for.
    for k in (257, 258, 1000):
        t = np.arange(k) * 1e-3
        x = np.zeros((k, 2))
        x[-1, 1] = 1.0
        assert settling_time(t, x, 0.01) is None
        x[-1, 1] = 0.0
        x[-2, 0] = 1.0
        assert settling_time(t, x, 0.01) == t[-1]


def test_a_run_that_never_settles_measures_from_its_midpoint_with_an_odd_step_count() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])  # midpoint 1.5 s: the window is t = 2 and 3 s
    e = np.ones((4, 1))
    tau = np.array([[0.0], [100.0], [0.0], [2.0]])
    assert compute_metrics(t, e, e, tau)['chattering_index'] == pytest.approx(2.0)


def test_equal_attitudes_whose_dot_product_rounds_above_one_drift_zero() -> None:
    q = np.array([0.9053558666731177, 0.4463745723640113, -0.5369532353602852,
                  0.5811181041963531])
    assert abs(float(np.dot(q, q)) / float(np.linalg.norm(q) ** 2)) > 1.0  # the rounding
    z = np.zeros((2, 1))
    m = compute_metrics(np.arange(2.0), z, z, z, base_quat_xyzw=np.array([q, q]))
    assert m['base_attitude_drift_rad'] == 0.0
