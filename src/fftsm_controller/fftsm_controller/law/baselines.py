"""The model-based baselines of the comparison laws, each with gains of its own
(docs/comparison.md): ``linear_boundary_layer`` (a linear surface, saturated switching term)
and ``computed_torque_pd`` (computed torque with PD feedback), their gains records with their
``fftsm tune`` search ranges, and the check of every comparison law's options. Both have the
plug-in law interface (:class:`~fftsm_controller.law.plugins.LawPlugin`). SI units (N*m, rad,
rad/s, s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.control import LawOutput, regressor
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import SearchRange
from fftsm_controller.law.step_checks import check_step_inputs, check_torque, checked_n_joints
from fftsm_controller.law.surface import per_joint

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

__all__ = [
    'ComputedTorquePdController',
    'ComputedTorquePdGains',
    'LinearBoundaryLayerController',
    'LinearBoundaryLayerGains',
    'checked_options',
]

_G = TypeVar('_G')


def _search(low: float, high: float) -> dict[str, SearchRange]:
    """A baseline gain's search range for ``fftsm tune`` (log scale, tuned), as field metadata."""
    return {'search': SearchRange(low, high, tuned=True)}


def _positive(law: str, name: str, value: object) -> float:
    """``value`` as a finite float > 0, else a LawError naming the law and the option."""
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or value <= 0.0:
        raise LawError(f'{law}: option {name}={value!r} must be a finite number > 0')
    return float(value)


@dataclass(frozen=True)
class LinearBoundaryLayerGains:
    """The gains of :class:`LinearBoundaryLayerController` (each > 0).

    The defaults are chosen for the paper scenario (docs/comparison.md): on the surface
    ``e1`` decays as ``exp(-lam t)``, so from the paper's 0.1 rad to 1e-3 rad takes
    ``ln(100)/lam = 0.58 s``; ``K`` (rad/s^2) exceeds the worst disturbance acceleration
    ``||H^-1 d|| ~ 0.5 N*m / 0.48 kg*m^2 ~ 1 rad/s^2`` plus the 10 % model error, so the layer
    is reached (from ``|s| ~ 0.9 rad/s``) in about ``0.9/K = 0.18 s``; inside the layer the gain
    is ``K/phi = 250 1/s`` (``K/phi * dt = 0.25``: well inside the discrete stability limit 2)
    and leaves ``|s| <~ phi * 1/K = 4e-3 rad/s``, i.e. ``|e1| <~ 5e-4 rad``.
    """

    lam: float = field(default=8.0, metadata=_search(0.1, 1000.0))  #: surface slope lambda (1/s)
    K: float = field(default=5.0, metadata=_search(0.01, 1e5))  #: switching gain (rad/s^2)
    #: boundary-layer half-width (rad/s)
    phi: float = field(default=0.02, metadata=_search(1e-4, 10.0))

    def replace(self, changes: Mapping[str, object]) -> LinearBoundaryLayerGains:
        """A validated copy with ``changes`` (option names ``lam``, ``K``, ``phi``)."""
        return replace(self, **checked_options('linear_boundary_layer', changes,
                                               tuple(f.name for f in fields(self))))


class _StatelessLaw(Generic[_G]):
    """What the two model-based baselines share: a typed gains record, no state, the per-joint
    scales of the shared schema's ``k_joint`` and ``gamma_joint`` (``kappa_i``, ``rho_i``: one
    for every joint by default, which leaves the law as written for scalars), and the step
    around their terms (input checks, errors, torque check, the LawOutput record)."""

    _gains_type: type[_G]

    def __init__(self, gains: _G | None = None, n_joints: int = 7,
                 k_joint: tuple[float, ...] = (1.0,),
                 gamma_joint: tuple[float, ...] = (1.0,)) -> None:
        self.n = checked_n_joints(n_joints)
        self.gains = self._gains_type() if gains is None else gains
        #: kappa_i and rho_i (each > 0; the shared schema checks them)
        self.kappa = per_joint(tuple(k_joint), self.n, 'k_joint')
        self.rho = per_joint(tuple(gamma_joint), self.n, 'gamma_joint')

    @property
    def gains(self) -> _G:
        """The gains in use (assigning a new set takes effect at the next step)."""
        return self._gains

    @gains.setter
    def gains(self, gains: object) -> None:  # (any object: one not of the gains type is refused)
        if not isinstance(gains, self._gains_type):
            raise LawError(f'gains must be a {self._gains_type.__name__} record, got '
                           f'{type(gains).__name__}')
        self._gains = gains

    def reset(self) -> None:
        """Nothing to reset: the law has no state."""

    def step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
             H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        """One control step (``dt`` is only validated: the law has no state).

        Raises:
            LawError: wrong shapes, non-finite inputs, ``dt < 0``.
        """
        check_step_inputs(self.n, q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        e1 = q - q_d
        e2 = qdot - qdot_d
        u_eq, u_sw, s = self._terms(e1, e2, qddot_d, H0, C0qdot)
        u_ad = np.zeros(self.n)
        tau = u_eq + u_sw + u_ad
        check_torque(tau, e1, e2)
        return LawOutput(tau, u_eq, u_sw, u_ad, e1, e2, s, s.copy(), np.zeros(3),
                         regressor(q, qdot))

    def _terms(self, e1: Vector, e2: Vector, qddot_d: Vector, H0: Matrix,
               C0qdot: Vector) -> tuple[Vector, Vector, Vector]:
        """``(u_eq, u_sw, s)`` of the law from the errors (validated inputs)."""
        raise NotImplementedError


class LinearBoundaryLayerController(_StatelessLaw[LinearBoundaryLayerGains]):
    r"""Linear sliding surface with a boundary layer (the textbook continuous SMC), with the
    diagonal gains :math:`\lambda_i = \lambda \kappa_i`, :math:`K_i = K \rho_i` (the shared
    ``k_joint``, ``gamma_joint``; all 1 by default: the scalar law).

    .. math::
        s_i = e_{2,i} + \lambda_i e_{1,i}, \qquad
        \tau = C_0\dot q + H_0\left(\ddot q_d - \Lambda e_2
               - K \operatorname{sat}(s/\phi)\right)

    ``sat`` clips each element to [-1, 1]. In :class:`LawOutput`: ``u_eq = C0qdot +
    H0 (qddot_d - Lambda e2)``, ``u_sw = -H0 K sat(s/phi)``, ``u_ad = 0``, ``s_bar = s``,
    ``c_hat = 0`` (no adaptive state), ``Theta`` the regressor of eq. (23) for reference.
    """

    _gains_type = LinearBoundaryLayerGains

    def _terms(self, e1: Vector, e2: Vector, qddot_d: Vector, H0: Matrix,
               C0qdot: Vector) -> tuple[Vector, Vector, Vector]:
        g = self._gains
        lam = g.lam * self.kappa
        s = e2 + lam * e1
        sat = np.clip(s / g.phi, -1.0, 1.0)
        return C0qdot + H0.dot(qddot_d - lam * e2), -H0.dot(g.K * self.rho * sat), s


@dataclass(frozen=True)
class ComputedTorquePdGains:
    """The gains of :class:`ComputedTorquePdController` (each > 0).

    Default: critically damped at ``omega = 10 rad/s`` (``kp = omega^2``, ``kd = 2 omega``): the
    error ``(e0 + (e0_dot + omega e0) t) exp(-omega t)`` falls from the paper's 0.1 rad to
    1e-3 rad in about 0.75 s, the proposed law's settling time (docs/comparison.md).
    """

    kp: float = field(default=100.0, metadata=_search(1.0, 1e6))  #: position gain (1/s^2)
    kd: float = field(default=20.0, metadata=_search(1.0, 5000.0))  #: velocity gain (1/s)

    def replace(self, changes: Mapping[str, object]) -> ComputedTorquePdGains:
        """A validated copy with ``changes`` (option names ``kp``, ``kd``, or ``omega`` alone
        for the critically damped pair ``kp = omega^2``, ``kd = 2 omega``)."""
        values = checked_options('computed_torque_pd', changes, ('kp', 'kd', 'omega'))
        if 'omega' in values:
            if 'kp' in values or 'kd' in values:
                raise LawError(f'computed_torque_pd: give omega={values["omega"]!r} or kp/kd, '
                               'not both')
            omega = values.pop('omega')
            values = {'kp': omega * omega, 'kd': 2.0 * omega}
        return replace(self, **values)


class ComputedTorquePdController(_StatelessLaw[ComputedTorquePdGains]):
    r"""Computed torque with PD feedback on the nominal model, with joint i's bandwidth scaled
    by :math:`\kappa_i` (the shared ``k_joint``; 1 by default): :math:`K_{p,i} = K_p
    \kappa_i^2`, :math:`K_{d,i} = K_d \kappa_i` (the damping ratio kept).

    .. math::
        \tau = C_0\dot q + H_0\left(\ddot q_d - K_d e_2 - K_p e_1\right)

    On the nominal model (``H = H0``, ``C qdot = C0qdot``, no disturbance) the error obeys
    :math:`\dot e_2 = -K_d e_2 - K_p e_1` exactly. In :class:`LawOutput`: ``u_eq = C0qdot +
    H0 qddot_d`` (the model feed-forward), ``u_sw = -H0 (Kd e2 + Kp e1)`` (the feedback),
    ``u_ad = 0``, ``s = s_bar = e2 + (Kp/Kd) e1`` (the feedback direction), ``c_hat = 0``,
    ``Theta`` the regressor of eq. (23) for reference.
    """

    _gains_type = ComputedTorquePdGains

    def _terms(self, e1: Vector, e2: Vector, qddot_d: Vector, H0: Matrix,
               C0qdot: Vector) -> tuple[Vector, Vector, Vector]:
        g = self._gains
        kappa = self.kappa
        kp = g.kp * kappa * kappa
        kd = g.kd * kappa
        return (C0qdot + H0.dot(qddot_d), -H0.dot(kd * e2 + kp * e1), e2 + (kp / kd) * e1)



def checked_options(law: str, options: Mapping[str, object],
                    known: tuple[str, ...]) -> dict[str, float | bool]:
    """Validate the option mapping of the comparison law ``law`` (a baseline's, or a surface
    law's ``adaptive``): known names, values of the right kind (``adaptive`` a bool, every other
    a finite float > 0 in the units of its gain)."""
    if not isinstance(options, Mapping):
        raise LawError(f'{law}: options must be a mapping, got {options!r}')
    unknown = sorted(str(k) for k in set(options) - set(known))
    if unknown:
        accepted = ', '.join(known) if known else 'none'
        raise LawError(f'{law}: unknown option(s) {unknown}; accepted: {accepted}')
    values: dict[str, float | bool] = {}
    for name, value in options.items():
        if name == 'adaptive':
            if not isinstance(value, bool):
                raise LawError(f'{law}: option adaptive={value!r} must be true or false')
            values[name] = value
        else:
            values[name] = _positive(law, name, value)
    return values

