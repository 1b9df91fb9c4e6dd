"""Reference trajectories q_d(t), qdot_d(t), qddot_d(t) (rad, rad/s, rad/s^2).

Every trajectory is a pure function of time with ``sample(t) -> Reference``. Numpy, and a
compiled kernel for the sinusoid the scenarios use.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fftsm_controller.errors import FftsmControllerError
from fftsm_msgs_py.jit import kernel
from fftsm_msgs_py.values import ValueChecks

Vector = NDArray[np.float64]


class TrajectoryError(FftsmControllerError):
    """An invalid trajectory definition."""


class Reference(NamedTuple):
    q_d: Vector  #: desired joint positions (rad)
    qdot_d: Vector  #: desired joint velocities (rad/s)
    qddot_d: Vector  #: desired joint accelerations (rad/s^2)


class Trajectory(Protocol):
    @property
    def n(self) -> int: ...

    def sample(self, t: float) -> Reference: ...


_checks = ValueChecks(TrajectoryError)  # (the value checks every parser shares)


def _vector(name: str, value: Any, n: int | None = None) -> Vector:
    return _checks.as_broadcast_vector(value, name, n)


@dataclass(frozen=True)
class Sinusoid:
    r"""Per joint :math:`q_d(t) = q_c + A \sin(\omega t + \varphi)` (docs/design.md)."""

    center: Vector  #: q_c (rad)
    amplitude: Vector  #: A (rad)
    omega: Vector  #: omega (rad/s)
    phase: Vector  #: phi (rad)

    @property
    def n(self) -> int:
        return int(self.center.size)

    def sample(self, t: float) -> Reference:
        out = np.empty((3, self.center.size))  # fresh arrays: views of one block
        _sinusoid(self.center, self.amplitude, self.omega, self.phase, t, out)
        return Reference(out[0], out[1], out[2])


@kernel
def _sinusoid(center: Vector, amplitude: Vector, omega: Vector, phase: Vector, t: float,
              out: NDArray[np.float64]) -> None:
    """q_d, qdot_d, qddot_d of :class:`Sinusoid` at ``t``, element by element, into ``out``."""
    for i in range(center.shape[0]):
        arg = omega[i] * t + phase[i]
        sin, cos = math.sin(arg), math.cos(arg)
        out[0, i] = center[i] + amplitude[i] * sin
        out[1, i] = amplitude[i] * omega[i] * cos
        out[2, i] = -amplitude[i] * omega[i] ** 2 * sin


def quintic_coefficients(p0: Vector, v0: Vector, a0: Vector, p1: Vector, v1: Vector,
                         a1: Vector, T: float) -> NDArray[np.float64]:
    """Coefficients c[0..5] (rows) of the quintic matching position/velocity/acceleration at
    both ends of a segment of duration ``T`` (s)."""
    T2, T3, T4, T5 = T * T, T ** 3, T ** 4, T ** 5
    c0, c1, c2 = p0, v0, a0 / 2.0
    dp = p1 - p0 - v0 * T - a0 * T2 / 2.0
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10.0 * dp - 4.0 * dv * T + da * T2 / 2.0) / T3
    c4 = (-15.0 * dp + 7.0 * dv * T - da * T2) / T4
    c5 = (6.0 * dp - 3.0 * dv * T + da * T2 / 2.0) / T5
    return np.array([c0, c1, c2, c3, c4, c5])


@dataclass(frozen=True)
class PiecewiseQuintic:
    """A trajectory through waypoints (times, positions, velocities, accelerations), quintic
    between them, held at the first point before it and at the last after it.

    This is what a ros2_control user expects from a ``JointTrajectory``: positions reached at
    ``time_from_start``, velocities and accelerations matched where given (zero otherwise).
    A single segment from rest to rest is the quintic point-to-point move.
    """

    times: Vector  #: waypoint times, strictly increasing (s)
    coefficients: NDArray[np.float64]  #: (segments, 6, n)
    end: Reference  #: the last waypoint, held after the end
    start: Reference  #: the first waypoint, held before the start

    @property
    def n(self) -> int:
        return int(self.end.q_d.size)

    @classmethod
    def through(cls, times: ArrayLike, positions: ArrayLike,
                velocities: ArrayLike | None = None,
                accelerations: ArrayLike | None = None) -> PiecewiseQuintic:
        t = _vector('times', times)
        if t.size < 2 or not np.all(np.diff(t) > 0.0):
            raise TrajectoryError(f'times must be >= 2 strictly increasing values, got {times!r}')
        p = np.array(positions, dtype=np.float64)
        if p.ndim != 2 or p.shape[0] != t.size or not np.isfinite(p).all():
            raise TrajectoryError(f'positions must be {t.size} rows of finite numbers')
        zeros = np.zeros_like(p)
        v = zeros if velocities is None else np.array(velocities, dtype=np.float64)
        a = zeros if accelerations is None else np.array(accelerations, dtype=np.float64)
        for name, x in (('velocities', v), ('accelerations', a)):
            if x.shape != p.shape or not np.isfinite(x).all():
                raise TrajectoryError(f'{name} must have the shape of positions {p.shape}')
        coeffs = np.array([quintic_coefficients(p[k], v[k], a[k], p[k + 1], v[k + 1], a[k + 1],
                                                float(t[k + 1] - t[k]))
                           for k in range(t.size - 1)])
        rest = np.zeros(p.shape[1])
        return cls(t, coeffs, Reference(p[-1].copy(), rest, rest),
                   Reference(p[0].copy(), rest, rest))

    def sample(self, t: float) -> Reference:
        if t <= self.times[0]:
            return self.start
        if t >= self.times[-1]:
            return self.end
        k = int(np.searchsorted(self.times, t, side='right')) - 1
        c = self.coefficients[k]
        x = t - self.times[k]
        q = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * c[5]))))
        v = c[1] + x * (2 * c[2] + x * (3 * c[3] + x * (4 * c[4] + x * 5 * c[5])))
        a = 2 * c[2] + x * (6 * c[3] + x * (12 * c[4] + x * 20 * c[5]))
        return Reference(q, v, a)


def parse_trajectory(mapping: Mapping[str, Any], n: int, path: str = 'trajectory') -> Trajectory:
    """Build a trajectory from its scenario/parameter mapping.

    Forms: ``{type: sinusoid, center: [..], amplitude: A, omega: w, phase: 0}`` (scalars are
    broadcast to every joint) and ``{type: quintic, start: [..], goal: [..], t0: 0, duration:
    T}`` (rest to rest).
    """
    if not isinstance(mapping, Mapping):
        raise TrajectoryError(f'{path}: expected a mapping, got {mapping!r}')
    kind = mapping.get('type')
    allowed = {'sinusoid': {'type', 'center', 'amplitude', 'omega', 'phase'},
               'quintic': {'type', 'start', 'goal', 't0', 'duration'}}
    if kind not in allowed:
        raise TrajectoryError(f'{path}.type: expected one of {sorted(allowed)}, got {kind!r}')
    unknown = sorted(set(mapping) - allowed[kind])
    if unknown:
        raise TrajectoryError(f'{path}: unknown key(s) {unknown} for type {kind!r}')
    try:
        if kind == 'sinusoid':
            return Sinusoid(_vector(f'{path}.center', mapping['center'], n),
                            _vector(f'{path}.amplitude', mapping.get('amplitude', 0.0), n),
                            _vector(f'{path}.omega', mapping.get('omega', 0.0), n),
                            _vector(f'{path}.phase', mapping.get('phase', 0.0), n))
        t0 = float(mapping.get('t0', 0.0))
        duration = float(mapping['duration'])
    except KeyError as err:
        raise TrajectoryError(f'{path}.{err.args[0]}: missing') from err
    if not (math.isfinite(duration) and duration > 0.0 and math.isfinite(t0)):
        raise TrajectoryError(f'{path}.duration must be > 0 s, got {mapping["duration"]!r}')
    start = _vector(f'{path}.start', mapping.get('start'), n)
    goal = _vector(f'{path}.goal', mapping.get('goal'), n)
    return PiecewiseQuintic.through([t0, t0 + duration], [start, goal])
