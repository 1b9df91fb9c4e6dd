"""The metrics of docs/design.md, one definition for headless runs, bag reports and benchmarks.

All functions take plain arrays: ``t`` (K,) in s and signals (K, n).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Settling tolerances of docs/design.md: positions (rad) and velocities (rad/s).
POSITION_TOL = 1e-3
VELOCITY_TOL = 1e-2


def settling_time(t: Array, x: Array, tol: float) -> float | None:
    """The earliest ``t_k`` after which ``max_i |x_i| <= tol`` holds to the end of the run.

    ``None`` when the last sample is outside the band (never settled); ``t[0]`` when every
    sample is inside.
    """
    peak = np.max(np.abs(x), axis=1)
    outside = np.flatnonzero(peak > tol)
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last == t.size - 1:
        return None
    return float(t[last + 1])


def rms_after(t: Array, x: Array, t0: float | None) -> float | None:
    """RMS over samples and joints of ``x`` for ``t >= t0`` (``None`` if ``t0`` is None)."""
    if t0 is None:
        return None
    window = x[t >= t0]
    return float(np.sqrt(np.mean(window**2))) if window.size else None


def total_variation(x: Array) -> float:
    """Sum over steps of ``||x_{k+1} - x_k||_1`` (units of x)."""
    return float(np.abs(np.diff(x, axis=0)).sum())


def chattering_index(t: Array, tau: Array, t0: float) -> float:
    """Torque total variation per second over ``t >= t0`` (N*m/s): chattering after the
    transient (a smooth law scores the rate of its reference torque, a chattering one far
    more)."""
    mask = t >= t0
    if np.count_nonzero(mask) < 2:
        return 0.0
    window_t = t[mask]
    return total_variation(tau[mask]) / float(window_t[-1] - window_t[0])


def attitude_angle(quat_xyzw: Array) -> Array:
    """Rotation angle (rad) of unit quaternions ``[x, y, z, w]`` (K, 4) from the identity."""
    vec = np.linalg.norm(quat_xyzw[:, :3], axis=1)
    result: Array = 2.0 * np.arctan2(vec, np.abs(quat_xyzw[:, 3]))
    return result


def compute_metrics(
    t: Array,
    e1: Array,
    e2: Array,
    tau: Array,
    base_quat_xyzw: Array | None = None,
    effort_limit: Array | None = None,
    missed_steps: int | None = None,
) -> dict[str, Any]:
    """Every docs/design.md metric of one run, as the ``metrics.json`` mapping.

    Keys: ``settling_time_s: {position, velocity}`` (None if never settled),
    ``final_abs_error: {position, velocity}`` (max over joints at the last sample),
    ``rms_after_settling: {position, velocity}``, ``peak_torque_Nm``,
    ``torque_total_variation_Nm``, ``chattering_index`` (N*m/s after position settling, or
    over the second half of the run if it never settles), ``base_attitude_drift_rad`` (angle
    of the final base attitude from the initial one), ``saturation_count`` (samples with any
    ``|tau_i| > effort_limit_i``), ``missed_steps``, ``duration_s``, ``samples``.
    """
    ts_pos = settling_time(t, e1, POSITION_TOL)
    ts_vel = settling_time(t, e2, VELOCITY_TOL)
    chatter_from = ts_pos if ts_pos is not None else float(t[0] + (t[-1] - t[0]) / 2.0)
    drift = None
    if base_quat_xyzw is not None and len(base_quat_xyzw):
        q0 = base_quat_xyzw[0]
        q1 = base_quat_xyzw[-1]
        # Relative rotation q0^-1 * q1: its scalar part is the 4-vector dot product.
        dot = abs(float(np.dot(q0, q1)) / float(np.linalg.norm(q0) * np.linalg.norm(q1)))
        drift = 2.0 * math.acos(min(1.0, dot))
    saturation = None
    if effort_limit is not None:
        saturation = int(np.count_nonzero(np.any(np.abs(tau) > effort_limit, axis=1)))
    return {
        'settling_time_s': {'position': ts_pos, 'velocity': ts_vel},
        'tolerances': {'position_rad': POSITION_TOL, 'velocity_rad_s': VELOCITY_TOL},
        'final_abs_error': {
            'position': float(np.abs(e1[-1]).max()),
            'velocity': float(np.abs(e2[-1]).max()),
        },
        'rms_after_settling': {
            'position': rms_after(t, e1, ts_pos),
            'velocity': rms_after(t, e2, ts_vel),
        },
        'peak_torque_Nm': float(np.abs(tau).max()),
        'torque_total_variation_Nm': total_variation(tau),
        'chattering_index': chattering_index(t, tau, chatter_from),
        'base_attitude_drift_rad': drift,
        'saturation_count': saturation,
        'missed_steps': missed_steps,
        'duration_s': float(t[-1] - t[0]),
        'samples': int(t.size),
    }


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """``{'settling_time_s': {'position': ..}}`` -> ``{'settling_time_s.position': ..}``."""
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten_metrics(value, f'{name}.'))
        else:
            flat[name] = value
    return flat
