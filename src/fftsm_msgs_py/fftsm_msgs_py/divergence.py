"""When a run has diverged: the bounds, the record of a divergence and the checks (ROS-free).

One definition for the headless runner, the batched runner, the controller node and the
reports of bags (docs/faults.md "A run that diverges"). A sample ``k`` of a run (its state
``q, qdot`` at ``t_k``, the position error ``e1 = q - q_d`` and the torque ``tau`` the law
computed for it) trips the check, in this order, on the first joint that has

1. a position or a velocity that is not finite;
2. a position error ``|e1_i|`` beyond :attr:`DivergenceBounds.max_position_error` (rad);
3. a torque ``|tau_i|`` beyond :attr:`DivergenceBounds.torque_factor` times the joint's effort
   limit (N*m; a joint whose limit is not a finite number > 0 has no torque bound).

:func:`check_series` finds the first sample of a recorded series that trips it, with the same
answer as the per-step check (:class:`DivergenceCheck`) gave while the run was computed.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.errors import InterfaceError

if TYPE_CHECKING:
    import pinocchio as pin

Vector = NDArray[np.float64]

#: The exit status of a command whose run diverged (bad input is 2, an interrupted run 130).
EXIT_DIVERGED = 3

#: The kinds of a divergence, in the order a sample is checked.
KINDS = ('not finite', 'position error', 'torque')


@dataclass(frozen=True)
class DivergenceBounds:
    """Where a run counts as diverged. The defaults are far from anything the four paper cases
    reach (at most 0.19 rad of position error and 3.2 kN*m, a third of the shipped arm's
    10 kN*m effort limit); a scenario's ``divergence`` section may change them."""

    max_position_error: float = math.pi  #: rad, on any joint: half a turn from the reference
    torque_factor: float = 100.0  #: |tau_i| beyond this many times joint i's effort limit

    def as_dict(self) -> dict[str, float]:
        return {'max_position_error_rad': self.max_position_error,
                'torque_factor': self.torque_factor}


#: The scenario keys of :class:`DivergenceBounds` -> its fields.
_KEYS = {'max_position_error_rad': 'max_position_error', 'torque_factor': 'torque_factor'}


def parse_bounds(mapping: object, path: str = 'divergence') -> DivergenceBounds:
    """A scenario's ``divergence`` section (None: the defaults): ``{max_position_error_rad:
    x, torque_factor: y}``, each optional, each a finite number > 0.

    Raises:
        InterfaceError: naming the key path and the offending value.
    """
    if mapping is None:
        return DivergenceBounds()
    if not isinstance(mapping, Mapping):
        raise InterfaceError(f'{path}: expected a mapping, got {mapping!r}')
    unknown = sorted(set(mapping) - set(_KEYS))
    if unknown:
        raise InterfaceError(f'{path}: unknown key(s) {unknown}; expected {sorted(_KEYS)}')
    values: dict[str, float] = {}
    for key, name in _KEYS.items():
        if key not in mapping:
            continue
        value = mapping[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or \
                not math.isfinite(value) or value <= 0:
            raise InterfaceError(f'{path}.{key}: expected a finite number > 0, got {value!r}')
        values[name] = float(value)
    return DivergenceBounds(**values)


@dataclass(frozen=True)
class Divergence:
    """The sample a run diverged at: its time, the check it tripped, the joint and value."""

    t: float  #: s
    kind: str  #: one of :data:`KINDS`
    quantity: str  #: 'position', 'velocity' (not finite), 'position error' or 'torque'
    joint: str
    value: float  #: in ``unit``
    unit: str
    bound: float | None = None  #: the bound it went beyond (None: not finite)

    def line(self) -> str:
        """``diverged at t = 1.234 s: joint wrist_3 position error 4.1 rad (bound 3.14 rad)``"""
        why = 'not finite' if self.bound is None else f'bound {self.bound:.3g} {self.unit}'
        return (f'diverged at t = {self.t:.3f} s: joint {self.joint} {self.quantity} '
                f'{self.value:.3g} {self.unit} ({why})')

    def as_dict(self) -> dict[str, float | str | None]:
        """The record as ``metrics.json`` and the study records hold it (JSON: a value that is
        not finite is written as its text)."""
        value: float | str = self.value if math.isfinite(self.value) else repr(self.value)
        return {'t_s': self.t, 'kind': self.kind, 'quantity': self.quantity,
                'joint': self.joint, 'value': value, 'unit': self.unit, 'bound': self.bound,
                'reason': self.line()}

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> Divergence:
        """The inverse of :meth:`as_dict` (also reads the string values of a
        ``/diagnostics`` status)."""
        bound = d.get('bound')
        return cls(_number(d['t_s']), str(d['kind']), str(d['quantity']), str(d['joint']),
                   _number(d['value']), str(d['unit']),
                   None if bound in (None, '', 'None') else _number(bound))

    def fields(self) -> dict[str, str]:
        """The record as ``/diagnostics`` KeyValues (``diverged_*``)."""
        return {f'diverged_{k}': str(v) for k, v in self.as_dict().items() if k != 'reason'}

    @classmethod
    def from_fields(cls, values: Mapping[str, str]) -> Divergence | None:
        """The record of :meth:`fields`, None when ``values`` hold none."""
        prefix = 'diverged_'
        if f'{prefix}t_s' not in values:
            return None
        return cls.from_dict({k[len(prefix):]: v for k, v in values.items()
                              if k.startswith(prefix)})


def _number(value: object) -> float:
    """``float(value)`` of a number or its text (a record read back from JSON or KeyValues);
    float's own TypeError for anything else."""
    if isinstance(value, str | int | float):
        return float(value)
    raise TypeError(f'float() argument must be a string or a real number, not '
                    f'{type(value).__name__!r}')


def effort_limits(model: pin.Model, joints: Sequence[str]) -> Vector:
    """The effort limits (N*m) of ``joints`` in a Pinocchio ``model`` (read by attribute: no
    Pinocchio import here)."""
    return np.array([float(model.effortLimit[model.joints[model.getJointId(name)].idx_v])
                     for name in joints], dtype=np.float64)


def urdf_effort_limits(urdf: str, joints: Sequence[str]) -> tuple[float, ...] | None:
    """The ``<limit effort>`` (N*m, or N for a prismatic joint) of ``joints`` in a URDF's
    text, in their order; None when the text is not XML or a joint has none."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(urdf)
    except ET.ParseError:
        return None
    limits: dict[str, float] = {}
    for joint in root.iter('joint'):
        limit = joint.find('limit')
        if limit is not None and limit.get('effort') is not None:
            limits[joint.get('name', '')] = float(limit.get('effort', 'nan'))
    if not all(j in limits for j in joints):
        return None
    return tuple(limits[j] for j in joints)


def torque_bounds(effort_limit: Vector | None, bounds: DivergenceBounds, n: int) -> Vector:
    """|tau_i| bound per joint (N*m): ``torque_factor`` times the effort limit, inf where the
    limit is not a finite number > 0 (or not known)."""
    if effort_limit is None:
        return np.full(n, np.inf)
    limit = np.asarray(effort_limit, dtype=np.float64).reshape(n)
    good = np.isfinite(limit) & (limit > 0)
    return np.where(good, bounds.torque_factor * np.where(good, limit, 0.0), np.inf)


def _first_trip(e1: Vector, tau: Vector, max_e1: float, tau_bound: Vector) -> int:
    """-1, or the first joint j whose ``e1`` trips the check (j) or else whose ``tau`` does
    (n + j). A NaN (a value not known) trips nothing; an infinite value trips. Compiled by
    :func:`_compiled_first_trip`."""
    n: int = e1.shape[0]
    for j in range(n):
        if abs(e1[j]) > max_e1:
            return j
    for j in range(n):
        if abs(tau[j]) > tau_bound[j]:
            return n + j
    return -1


@functools.cache
def _compiled_first_trip() -> Callable[[Vector, Vector, float, Vector], int]:
    """:func:`_first_trip` compiled, when the first check is made: numba is not imported
    with this module, which the reports of bags import for :class:`Divergence` alone (numba's
    import is a quarter of a second of a report's start)."""
    from fftsm_msgs_py.jit import kernel

    return kernel(_first_trip)


class DivergenceCheck:
    """The per-step check of one run of ``joints`` (their effort limits in N*m, or None)."""

    def __init__(self, joints: Sequence[str], effort_limit: Vector | None = None,
                 bounds: DivergenceBounds | None = None) -> None:
        self.joints = tuple(joints)
        self.bounds = DivergenceBounds() if bounds is None else bounds
        self.tau_bound = torque_bounds(effort_limit, self.bounds, len(self.joints))
        self._first_trip = _compiled_first_trip()

    def state(self, t: float, q: Vector, qdot: Vector, q_d: Vector) -> Divergence | None:
        """Checks 1 and 2 (for a state the law refused: it gave no ``e1`` or ``tau``)."""
        for quantity, x, unit in (('position', q, 'rad'), ('velocity', qdot, 'rad/s')):
            bad = np.flatnonzero(~np.isfinite(x))
            if bad.size:
                j = int(bad[0])
                return Divergence(t, 'not finite', quantity, self.joints[j], float(x[j]),
                                  unit)
        return self.sample(t, q - q_d, np.full(len(self.joints), np.nan))

    def sample(self, t: float, e1: Vector, tau: Vector) -> Divergence | None:
        """Checks 2 and 3 (for a sample the law gave ``e1`` and ``tau`` for: its state is
        finite). One compiled loop: this runs every step."""
        j = int(self._first_trip(e1, tau, self.bounds.max_position_error, self.tau_bound))
        if j < 0:
            return None
        n = len(self.joints)
        if j < n:
            return Divergence(t, 'position error', 'position error', self.joints[j],
                              float(e1[j]), 'rad', self.bounds.max_position_error)
        j -= n
        return Divergence(t, 'torque', 'torque', self.joints[j], float(tau[j]), 'N*m',
                          float(self.tau_bound[j]))


def check_series(t: Vector, q: Vector, qdot: Vector, e1: Vector, tau: Vector,
                 joints: Sequence[str], effort_limit: Vector | None = None,
                 bounds: DivergenceBounds | None = None) -> Divergence | None:
    """The first sample of a recorded series (``t`` (K,), the others (K, n)) that trips the
    check, None if none does. ``e1`` or ``tau`` NaN: not known (a bag's missing rows, the
    sample where the law gave none), which trips nothing; ``q`` and ``qdot`` are always
    known, so there NaN is a value that is not finite."""
    check = DivergenceCheck(joints, effort_limit, bounds)
    state_bad = np.asarray(~(np.isfinite(q).all(axis=1) & np.isfinite(qdot).all(axis=1)),
                           dtype=np.bool_)
    with np.errstate(invalid='ignore'):
        beyond = (np.abs(e1) > check.bounds.max_position_error).any(axis=1) | \
            (np.abs(tau) > check.tau_bound).any(axis=1)
    rows = np.flatnonzero(state_bad | beyond)
    if not rows.size:
        return None
    k = int(rows[0])
    if state_bad[k]:
        return check.state(float(t[k]), q[k], qdot[k], q[k] - e1[k])
    return check.sample(float(t[k]), np.ascontiguousarray(e1[k]), np.ascontiguousarray(tau[k]))
