r"""The sliding surfaces of the comparison laws (docs/comparison.md, which derives each): Remark
2's classic, Ni and Cao fixed-time systems as surfaces :math:`s = e_2 + \phi(e_1)`, sums of
signed powers of the position error. Each system exponent p becomes the surface exponent
2p - 1, as eq. (3) becomes eq. (7); an exponent below 1 takes the cubic switch of eqs. (8)-(9)
on ``|e1_i| < delta``. :mod:`~fftsm_controller.law.comparison` puts them into the paper's
reaching and adaptive laws
(:class:`~fftsm_controller.law.control.AdaptiveSlidingModeController`). SI units (rad, rad/s,
s).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.surface import per_joint, scalar_array, switch_coefficients

Vector = NDArray[np.float64]

__all__ = [
    'PowerSumSurface',
    'PowerSurfaceTerms',
    'PowerTerm',
    'cao_surface',
    'classic_fixed_time_surface',
    'ni_surface',
]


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

