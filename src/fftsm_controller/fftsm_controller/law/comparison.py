"""Comparison laws for the NFSMS controller: the baselines of ``fftsm compare``
(docs/comparison.md, which derives each surface and says why it is built so).

Every law has :class:`~fftsm_controller.law.control.NfsmsController`'s interface (``gains``,
``step(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt) -> LawOutput``, ``reset()``) and is built
by name with :func:`make_comparison_law` (a scenario's ``controller.law``):

- surface laws: Remark 2's classic, Ni and Cao fixed-time systems as sliding surfaces (each
  system exponent p becomes the surface exponent 2p - 1, as eq. (3) becomes eq. (7)), with the
  paper's reaching and adaptive laws (22)-(24); an exponent below 1 takes the cubic switch of
  eqs. (8)-(9) on ``|e1_i| < delta``;
- model-based baselines with gains of their own: ``linear_boundary_layer`` and
  ``computed_torque_pd``.

The proposed law without its adaptive term is ``NfsmsController(gains, adaptive=False)``. SI
units (N*m, rad, rad/s, s).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, Generic, NamedTuple, TypeAlias, TypeVar

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.control import (
    AdaptiveSlidingModeController,
    LawOutput,
    NfsmsController,
    check_step_inputs,
    check_torque,
    checked_n_joints,
    regressor,
)
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains, SearchRange
from fftsm_controller.law.surface import per_joint, scalar_array, switch_coefficients

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

__all__ = [
    'COMPARISON_LAWS',
    'ComputedTorquePdController',
    'ComputedTorquePdGains',
    'LinearBoundaryLayerController',
    'LinearBoundaryLayerGains',
    'PowerSumSurface',
    'PowerSurfaceTerms',
    'PowerTerm',
    'cao_surface',
    'classic_fixed_time_surface',
    'make_comparison_law',
    'ni_surface',
]


# -- surfaces ----------------------------------------------------------------------------------


_G = TypeVar('_G')


class PowerTerm(NamedTuple):
    r"""One term :math:`k\,\mathrm{sig}^{p(|e_{1i}|)}(e_{1i})` of a :class:`PowerSumSurface`."""

    gain: float  #: k (1/s times rad^(1-p))
    p_large: float  #: exponent where |e1_i| > 1 rad
    p_small: float  #: exponent where |e1_i| < 1 rad


class PowerSurfaceTerms(NamedTuple):
    """One evaluation of a :class:`PowerSumSurface` (what the reaching/adaptive laws need)."""

    s: Vector  #: surface value (rad/s)
    s_bar: Vector  #: the surface without the cubic switch (rad/s)
    phi_dot: Vector  #: d/dt of the error part along e1_dot = e2 (rad/s^2)
    switched: NDArray[np.bool_]  #: elements on the cubic branch


class _Term:
    """The constants of one :class:`PowerTerm` (0-d arrays for the element-wise products)."""

    def __init__(self, term: PowerTerm, delta: float) -> None:
        self.gain = scalar_array(term.gain)
        self.p_large, self.p_small = term.p_large, term.p_small
        self.p_unit = 0.5 * (term.p_large + term.p_small)
        #: The cubic switch is needed (the slope p |e|^(p-1) is singular at 0) when p < 1.
        self.switch = term.p_small < 1.0
        c1, c2, c3 = switch_coefficients(term.p_small, delta) if self.switch else (0, 0, 0)
        self.poly = tuple(scalar_array(x) for x in (c1, c2, c3))
        self.slope = tuple(scalar_array(x) for x in (c1, 2.0 * c2, 3.0 * c3))

    def exponent(self, abs_e: Vector, big: bool) -> float | Vector:
        """The exponent of every element: a number when it is the same for all."""
        if not big:  # every |e1_i| < 1
            return self.p_small
        if self.p_large == self.p_small:
            return self.p_small
        p: Vector = np.where(abs_e > 1.0, self.p_large,
                             np.where(abs_e < 1.0, self.p_small, self.p_unit))
        return p


class PowerSumSurface:
    r"""A surface :math:`s = e_2 + \sum_j k_j \mathrm{sig}^{p_j(|e_{1i}|)}(e_{1i})`, element-wise.

    .. math::
        \dot\phi_i = \sum_j k_j\, p_j |e_{1i}|^{p_j - 1} e_{2i}

    Terms with ``p_small < 1`` use, where ``|e1_i| < delta`` and ``s_bar_i != 0``, the odd cubic
    :math:`c_1 e + c_2 e|e| + c_3 e^3` of :func:`~.surface.switch_coefficients` instead of the
    signed power (the eqs. (8)-(9) rule) and its slope :math:`c_1 + 2c_2|e| + 3c_3 e^2` in
    :math:`\dot\phi`. Edge rule, as for the NFSMS: on the power branch an element with
    ``e1_i = 0`` (so ``e2_i = 0``) contributes 0 to ``phi_dot``.
    """

    def __init__(self, terms: tuple[PowerTerm, ...], delta: float, name: str,
                 kappa: tuple[float, ...] = (1.0,)) -> None:
        if not terms:
            raise LawError(f'{name}: a surface needs at least one term')
        if not (math.isfinite(delta) and 0.0 < delta < 1.0):
            raise LawError(f'{name}: delta must satisfy 0 < delta < 1 rad, got {delta!r}')
        for term in terms:
            if not (term.gain > 0.0 and term.p_large > 0.0 and term.p_small > 0.0
                    and all(math.isfinite(x) for x in term)):
                raise LawError(f'{name}: gain and exponents must be finite and > 0, got '
                               f'{term!r}')
        self.name = name
        self.terms = terms
        self.delta = delta
        self._terms = tuple(_Term(term, delta) for term in terms)
        self._any_switch = any(t.switch for t in self._terms)
        #: Per-joint scales of every term's gain (``k_joint``: one entry, or one a joint).
        self.kappa = kappa
        self._scaled = any(k != 1.0 for k in kappa)

    def evaluate(self, e1: Vector, e2: Vector) -> PowerSurfaceTerms:
        """The surface, its unswitched value and ``phi_dot`` at ``(e1 rad, e2 rad/s)``."""
        abs_e = np.abs(e1)
        sign_e = np.sign(e1)
        abs_list = abs_e.tolist()
        big = max(abs_list) >= 1.0
        has_zero = min(abs_list) == 0.0
        powers = []  # (term, exponent, signed power)
        phi_bar: Vector = np.zeros_like(abs_e)
        for term in self._terms:
            p = term.exponent(abs_e, big)
            sig_p = abs_e ** p * sign_e
            phi_bar = phi_bar + term.gain * sig_p
            powers.append((term, p, sig_p))
        # joint i's terms take kappa_i times their gains (k_joint)
        scale = per_joint(self.kappa, e1.shape[0], 'k_joint') if self._scaled else None
        s_bar = e2 + phi_bar if scale is None else e2 + phi_bar * scale
        if self._any_switch and min(abs_list) < self.delta:
            switched = (s_bar != 0.0) & (abs_e < self.delta)
        else:
            switched = np.zeros(e1.shape, dtype=np.bool_)
        any_switched = bool(switched.any())
        phi: Vector = np.zeros_like(abs_e)
        rate: Vector = np.zeros_like(abs_e)  # d phi / d e1, element-wise
        for term, p, sig_p in powers:
            if has_zero and term.p_small < 1.0:  # e1_i = 0 is on the small-error branch
                nonzero = abs_e > 0.0
                safe = np.where(nonzero, abs_e, 1.0)
                slope = np.where(nonzero, p * safe ** (p - 1.0), 0.0)
            else:
                slope = p * abs_e ** (p - 1.0)
            if term.switch and any_switched:
                c1, c2, c3 = term.poly
                d1, d2, d3 = term.slope
                S = np.where(switched, (c1 + (c2 + c3 * abs_e) * abs_e) * e1, sig_p)
                slope = np.where(switched, d1 + (d2 + d3 * abs_e) * abs_e, slope)
            else:
                S = sig_p
            phi = phi + term.gain * S
            rate = rate + term.gain * slope
        if scale is not None:
            phi, rate = phi * scale, rate * scale
        s: Vector = e2 + phi
        phi_dot: Vector = rate * e2
        return PowerSurfaceTerms(s, s_bar, phi_dot, switched)


def _surface_gains(gains: Gains) -> tuple[float, float, float, float]:
    """``(k1, k2, alpha, beta)`` of the comparison surfaces: ``(k_a, k_b, alpha1, beta1)``."""
    return gains.k_a, gains.k_b, gains.alpha1, gains.beta1


def classic_fixed_time_surface(gains: Gains) -> PowerSumSurface:
    r""":math:`s = e_2 + k_a \mathrm{sig}^{2\alpha_1-1}(e_1) + k_b \mathrm{sig}^{2\beta_1-1}(e_1)`.

    The classic fixed-time system :math:`\dot y = -k_1\mathrm{sig}^\alpha(y) -
    k_2\mathrm{sig}^\beta(y)` (Zuo; Polyakov) as a surface (module docstring): exponent
    ``2 alpha1 - 1 > 1`` (11/7 for the paper's gains) and ``2 beta1 - 1 < 1`` (13/17).
    """
    k1, k2, alpha, beta = _surface_gains(gains)
    a, b = 2.0 * alpha - 1.0, 2.0 * beta - 1.0
    return PowerSumSurface((PowerTerm(k1, a, a), PowerTerm(k2, b, b)), gains.delta,
                           'classic_fixed_time', gains.k_joint)


def ni_surface(gains: Gains) -> PowerSumSurface:
    r"""Ni et al.: :math:`s = e_2 + k_a \mathrm{sig}^{a}(e_1) + k_b\mathrm{sig}^{2\beta_1-1}(e_1)`.

    From :math:`\dot y = -k_1\mathrm{sig}^{\phi(y)}(y) - k_2\mathrm{sig}^\beta(y)`,
    :math:`\phi = \alpha` for :math:`|y| > 1` and 1 for :math:`|y| < 1`: here
    ``a = 2 alpha1 - 1`` where ``|e1_i| > 1`` and 1 where ``|e1_i| < 1``.
    """
    k1, k2, alpha, beta = _surface_gains(gains)
    b = 2.0 * beta - 1.0
    return PowerSumSurface((PowerTerm(k1, 2.0 * alpha - 1.0, 1.0), PowerTerm(k2, b, b)),
                           gains.delta, 'ni', gains.k_joint)


def cao_surface(gains: Gains) -> PowerSumSurface:
    r"""Cao et al.: :math:`s = e_2 + k_a\mathrm{sig}^{a}(e_1) + k_b\mathrm{sig}^{2\beta_1-1}(e_1)`.

    From :math:`\dot y = -k_1\mathrm{sig}^{1+\alpha}(y) - k_2\mathrm{sig}^\beta(y)` for
    :math:`|y| > 1` and :math:`-k_1 y - k_2\mathrm{sig}^\beta(y)` for :math:`|y| < 1`: here
    ``a = 1 + 2 alpha1`` where ``|e1_i| > 1`` and 1 where ``|e1_i| < 1``.
    """
    k1, k2, alpha, beta = _surface_gains(gains)
    b = 2.0 * beta - 1.0
    return PowerSumSurface((PowerTerm(k1, 1.0 + 2.0 * alpha, 1.0), PowerTerm(k2, b, b)),
                           gains.delta, 'cao', gains.k_joint)


# -- model-based baselines ---------------------------------------------------------------------


def _search(low: float, high: float) -> dict[str, SearchRange]:
    """A baseline gain's search range for ``fftsm tune`` (log scale, tuned), as field metadata."""
    return {'search': SearchRange(low, high, tuned=True)}


def _positive(law: str, name: str, value: Any) -> float:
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

    def replace(self, changes: Mapping[str, Any]) -> LinearBoundaryLayerGains:
        """A validated copy with ``changes`` (option names ``lam``, ``K``, ``phi``)."""
        return replace(self, **_checked_options('linear_boundary_layer', changes,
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
    def gains(self, gains: _G) -> None:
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

    def replace(self, changes: Mapping[str, Any]) -> ComputedTorquePdGains:
        """A validated copy with ``changes`` (option names ``kp``, ``kd``, or ``omega`` alone
        for the critically damped pair ``kp = omega^2``, ``kd = 2 omega``)."""
        values = _checked_options('computed_torque_pd', changes, ('kp', 'kd', 'omega'))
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


# -- by name -----------------------------------------------------------------------------------

#: A law built by :func:`make_comparison_law`.
ComparisonLaw: TypeAlias = (AdaptiveSlidingModeController | LinearBoundaryLayerController
                 | ComputedTorquePdController)


def _checked_options(law: str, options: Mapping[str, Any],
                     known: tuple[str, ...]) -> dict[str, Any]:
    """Validate the option mapping of ``law``: known names, values of the right kind."""
    if not isinstance(options, Mapping):
        raise LawError(f'{law}: options must be a mapping, got {options!r}')
    unknown = sorted(str(k) for k in set(options) - set(known))
    if unknown:
        accepted = ', '.join(known) if known else 'none'
        raise LawError(f'{law}: unknown option(s) {unknown}; accepted: {accepted}')
    values: dict[str, Any] = {}
    for name, value in options.items():
        if name == 'adaptive':
            if not isinstance(value, bool):
                raise LawError(f'{law}: option adaptive={value!r} must be true or false')
            values[name] = value
        else:
            values[name] = _positive(law, name, value)
    return values


def _surface_law(surface: Callable[[Gains], PowerSumSurface]
                 ) -> Callable[[Gains, int, Mapping[str, Any]], ComparisonLaw]:
    def build(gains: Gains, n: int, options: Mapping[str, Any]) -> ComparisonLaw:
        values = _checked_options(surface.__name__.removesuffix('_surface'), options,
                                  ('adaptive',))
        return AdaptiveSlidingModeController(gains, surface, n,
                                             adaptive=values.get('adaptive', True))
    return build


def _no_adaptive(gains: Gains, n: int, options: Mapping[str, Any]) -> ComparisonLaw:
    _checked_options('nfsms_no_adaptive', options, ())
    return NfsmsController(gains, n, adaptive=False)


def _boundary_layer(gains: Gains, n: int, options: Mapping[str, Any]) -> ComparisonLaw:
    return LinearBoundaryLayerController(LinearBoundaryLayerGains().replace(options), n,
                                         gains.k_joint, gains.gamma_joint)


def _computed_torque(gains: Gains, n: int, options: Mapping[str, Any]) -> ComparisonLaw:
    return ComputedTorquePdController(ComputedTorquePdGains().replace(options), n,
                                      gains.k_joint)


class _LawEntry(NamedTuple):
    description: str
    build: Callable[[Gains, int, Mapping[str, Any]], ComparisonLaw]


#: The comparison laws by name: one-line description and builder ``(gains, n, options)``.
COMPARISON_LAWS: dict[str, _LawEntry] = {
    'nfsms_no_adaptive': _LawEntry('the proposed law without its adaptive term (u_ad = 0)',
                                   _no_adaptive),
    'classic_fixed_time': _LawEntry('classic fixed-time surface (Zuo/Polyakov) with the '
                                    "paper's reaching and adaptive laws",
                                    _surface_law(classic_fixed_time_surface)),
    'ni': _LawEntry("Ni-type fixed-time surface with the paper's reaching and adaptive laws",
                    _surface_law(ni_surface)),
    'cao': _LawEntry("Cao-type fixed-time surface with the paper's reaching and adaptive "
                     'laws', _surface_law(cao_surface)),
    'linear_boundary_layer': _LawEntry('linear surface, saturated switching term (options '
                                       'lam, K, phi; per joint: k_joint, gamma_joint)',
                                       _boundary_layer),
    'computed_torque_pd': _LawEntry('computed torque with PD (options kp, kd, or omega; per '
                                    'joint: k_joint)', _computed_torque),
}


def make_comparison_law(name: str, gains: Gains, n: int,
                        options: Mapping[str, Any] | None = None) -> ComparisonLaw:
    """The comparison law ``name`` for ``n`` joints.

    ``gains`` configures the surface laws (their surface from ``k_a, k_b, alpha1, beta1,
    delta``; reaching and adaptive laws as the proposed one); the two model-based baselines
    take their own gains from ``options`` (e.g. ``{'lam': 5.0}``) over their defaults, and
    their per-joint scales from ``gains.k_joint`` (and ``gamma_joint``: the boundary layer's
    switching gain).

    A plug-in law (``module:Class``, an ``fftsm.laws`` entry point) is built by
    :func:`fftsm_controller.law.plugins.make_law`, which builds every law.

    Raises:
        LawError: unknown ``name`` (the message lists the known ones, entry points included),
            a plug-in's name, or a bad option.
    """
    entry = COMPARISON_LAWS.get(name)
    if entry is None:
        from fftsm_controller.law.plugins import resolve_law

        if resolve_law(name) is not None:  # (else its own error: unknown, or a built-in)
            raise LawError(f'{name!r} is a plug-in law, not a comparison law: build it with '
                           'fftsm_controller.law.plugins.make_law')
        raise LawError(f'{name!r} is the proposed law, not a comparison law')
    if not isinstance(gains, Gains):
        raise LawError(f'gains must be a Gains record, got {type(gains).__name__}')
    return entry.build(gains, checked_n_joints(n), {} if options is None else options)
