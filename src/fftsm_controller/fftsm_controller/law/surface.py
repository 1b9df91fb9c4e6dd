"""The non-singular fast fixed-time sliding surface NFSMS, eqs. (7)-(19) (docs/control_law.md 2).

Notation: ``sig^p(x) = |x|^p sign(x)`` element-wise, ``e1 = q - q_d`` (rad),
``e2 = qdot - qdot_d`` (rad/s). The surface ``s`` has the units of ``e2`` (rad/s).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.gains import Gains

Vector = NDArray[np.float64]

_TWO_OVER_PI = 2.0 / math.pi


def sig(x: Vector, p: float) -> Vector:
    r"""Signed power :math:`\mathrm{sig}^p(x) = |x|^p \operatorname{sign}(x)` elementwise."""
    result: Vector = np.abs(x) ** p * np.sign(x)
    return result


def n_factor(norm: float, m: float, n: float, r: float) -> float:
    r"""The fast factor of eq. (3) / eq. (7) / eq. (22).

    .. math:: N(x) = 1 + \frac{2}{\pi} m \arctan(n \|x\|^r)

    A power too large for a float raises ``OverflowError``: the law's ``step`` turns it into a
    ``LawError`` (a state that far out gives no meaningful torque, docs/control_law.md).
    """
    return 1.0 + _TWO_OVER_PI * m * math.atan(n * norm ** r)


def exponent_switch(norm_e1: float, alpha: float, beta: float) -> tuple[float, float]:
    r"""The exponents ``(1 + 2 sigma, 2 lambda - 1)`` of eqs. (8)-(9) (and of eq. (22)).

    .. math::
        \sigma = \tfrac{\alpha}{2}(1 + \operatorname{sgn}(\|e_1\| - 1))
                 + \tfrac{\beta - 1}{2}(1 - \operatorname{sgn}(\|e_1\| - 1)),\quad
        \lambda = \tfrac{2\beta + \alpha}{2} + \tfrac{2 - 2\beta + \alpha}{2}
                  \operatorname{sgn}(\|e_1\| - 1)

    so ``(1 + 2 alpha, 1 + 2 alpha)`` for ``||e1|| > 1`` and ``(2 beta - 1, 4 beta - 3)`` for
    ``||e1|| < 1``; at ``||e1|| == 1`` the ``sgn = 0`` mid-values.
    """
    x = norm_e1 - 1.0
    sg = 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0 if x == 0.0 else math.nan
    sigma = 0.5 * alpha * (1.0 + sg) + 0.5 * (beta - 1.0) * (1.0 - sg)
    lam = 0.5 * (2.0 * beta + alpha) + 0.5 * (2.0 - 2.0 * beta + alpha) * sg
    return 1.0 + 2.0 * sigma, 2.0 * lam - 1.0


class SwitchCoefficients(NamedTuple):
    """The switch polynomial coefficients of eqs. (10)-(15)."""

    l1: float
    l2: float
    l3: float
    g1: float
    g2: float
    g3: float

    @classmethod
    def from_gains(cls, beta1: float, delta: float) -> SwitchCoefficients:
        r"""Eqs. (10)-(15).

        .. math::
            l_1 = (2\beta_1-3)(\beta_1-2)\delta^{2\beta_1-2},\;
            l_2 = -(2\beta_1-2)(2\beta_1-4)\delta^{2\beta_1-3},\;
            l_3 = (\beta_1-1)(2\beta_1-3)\delta^{2\beta_1-4}

            g_1 = (4\beta_1-5)(2\beta_1-3)\delta^{4\beta_1-4},\;
            g_2 = -(4\beta_1-4)(4\beta_1-6)\delta^{4\beta_1-5},\;
            g_3 = (2\beta_1-2)(4\beta_1-5)\delta^{4\beta_1-6}
        """
        b, d = beta1, delta
        return cls(
            l1=(2 * b - 3) * (b - 2) * d ** (2 * b - 2),
            l2=-(2 * b - 2) * (2 * b - 4) * d ** (2 * b - 3),
            l3=(b - 1) * (2 * b - 3) * d ** (2 * b - 4),
            g1=(4 * b - 5) * (2 * b - 3) * d ** (4 * b - 4),
            g2=-(4 * b - 4) * (4 * b - 6) * d ** (4 * b - 5),
            g3=(2 * b - 2) * (4 * b - 5) * d ** (4 * b - 6),
        )


def switch_coefficients(p: float, delta: float) -> tuple[float, float, float]:
    r"""The coefficients ``(c1, c2, c3)`` of the singularity-free switch of ``sig^p`` at ``delta``.

    The odd cubic :math:`P(e) = c_1 e + c_2 e |e| + c_3 e^3` of :func:`switch_polynomial`
    replaces :math:`\mathrm{sig}^p(e)` on :math:`|e| < \delta` and matches :math:`|e|^p` in
    value, slope and curvature at :math:`|e| = \delta`:

    .. math::
        c_1 = \tfrac{(p-2)(p-3)}{2}\,\delta^{p-1},\quad
        c_2 = -(p-1)(p-3)\,\delta^{p-2},\quad
        c_3 = \tfrac{(p-1)(p-2)}{2}\,\delta^{p-3}

    (the solution of :math:`P(\delta) = \delta^p`, :math:`P'(\delta) = p\delta^{p-1}`,
    :math:`P''(\delta) = p(p-1)\delta^{p-2}`). With :math:`p = 2\beta_1 - 1` these are the
    paper's :math:`l_1, l_2, l_3` of eqs. (10)-(12), with :math:`p = 4\beta_1 - 3` its
    :math:`g_1, g_2, g_3` of eqs. (13)-(15) (:class:`SwitchCoefficients`); the comparison
    surfaces use it for their own exponents. ``p = 1`` gives ``(1, 0, 0)``: the identity.
    ``delta`` in rad; ``c_k`` in rad^(p-k).
    """
    return ((p - 2.0) * (p - 3.0) / 2.0 * delta ** (p - 1.0),
            -(p - 1.0) * (p - 3.0) * delta ** (p - 2.0),
            (p - 1.0) * (p - 2.0) / 2.0 * delta ** (p - 3.0))


def switch_polynomial(e: Vector, c1: float, c2: float, c3: float) -> Vector:
    r"""The odd cubic of eqs. (8)-(9) (misprint 1: ``e^3``, not ``e^-3``).

    .. math:: P(e) = c_1 e + c_2 e^2 \operatorname{sign}(e) + c_3 e^3
    """
    result: Vector = (c1 + (c2 + c3 * np.abs(e)) * np.abs(e)) * e
    return result


def switch_polynomial_slope(e: Vector, c1: float, c2: float, c3: float) -> Vector:
    r"""``dP/de`` of :func:`switch_polynomial`, the factor of ``e2`` in eqs. (18)-(19).

    .. math:: P'(e) = c_1 + 2 c_2 |e| + 3 c_3 e^2
    """
    result: Vector = c1 + (2.0 * c2 + 3.0 * c3 * np.abs(e)) * np.abs(e)
    return result


class SurfaceTerms(NamedTuple):
    """Everything eqs. (7)-(19) give for one state; ``phi_dot`` feeds ``u_eq`` of eq. (21)."""

    s: Vector  #: NFSMS value, eq. (7) (rad/s)
    s_bar: Vector  #: unswitched surface, eq. (16) (rad/s)
    Sc: Vector  #: eq. (8) (rad^pc)
    Sz: Vector  #: eq. (9) (rad^pz)
    Sc_dot: Vector  #: eq. (18)
    Sz_dot: Vector  #: eq. (19)
    N: float  #: N(e1), eq. (7) (-)
    N_dot: float  #: dN(e1)/dt (1/s)
    switched: NDArray[np.bool_]  #: elements on the polynomial branch of eqs. (8)-(9)
    phi_dot: Vector  #: N (k_a Sc_dot + k_b Sz_dot) + N_dot (k_a Sc + k_b Sz) (rad/s^2)


def scalar_array(x: float) -> Vector:
    """``x`` as a read-only 0-d float64 array.

    The hot loops multiply 7-element arrays by gains: a 0-d array operand costs numpy about
    half what a Python float does (no scalar conversion per call) and gives the same numbers.
    """
    result: Vector = np.array(x, dtype=np.float64)
    result.flags.writeable = False
    return result


class NfsmsSurface:
    """The NFSMS surface for one gains set (derived constants are computed once).

    The gains are fixed for the life of the object: build a new surface for new gains.
    """

    def __init__(self, gains: Gains) -> None:
        g = gains
        self._gains = g
        self.coefficients = c = SwitchCoefficients.from_gains(g.beta1, g.delta)
        # The exponents (pc, pz) of eqs. (8)-(9) for ||e1|| > 1, < 1 and == 1.
        self._p_large = exponent_switch(2.0, g.alpha1, g.beta1)
        self._p_small = exponent_switch(0.5, g.alpha1, g.beta1)
        self._p_unit = exponent_switch(1.0, g.alpha1, g.beta1)
        # The constant factors of N_dot (its gain (2/pi) s_m s_n s_r and exponents).
        self._n_dot_gain = _TWO_OVER_PI * g.s_m * g.s_n * g.s_r
        self._sr_minus_1 = g.s_r - 1.0
        self._sn2 = g.s_n ** 2
        self._two_sr = 2.0 * g.s_r
        # Gains and switch coefficients as 0-d arrays (see scalar_array), and the slope
        # coefficients (c1, 2 c2, 3 c3) of switch_polynomial_slope.
        self._k_a, self._k_b = scalar_array(g.k_a), scalar_array(g.k_b)
        self._poly_l = tuple(scalar_array(x) for x in (c.l1, c.l2, c.l3))
        self._poly_g = tuple(scalar_array(x) for x in (c.g1, c.g2, c.g3))
        self._slope_l = tuple(scalar_array(x) for x in (c.l1, 2.0 * c.l2, 3.0 * c.l3))
        self._slope_g = tuple(scalar_array(x) for x in (c.g1, 2.0 * c.g2, 3.0 * c.g3))

    @property
    def gains(self) -> Gains:
        """The gains this surface was built for."""
        return self._gains

    def evaluate(self, e1: Vector, e2: Vector) -> SurfaceTerms:
        r"""The surface and its time derivative at ``(e1, e2)``.

        .. math::
            s = e_2 + N(e_1)(k_a S_c + k_b S_z)  \qquad \text{eq. (7)}

            \bar s = e_2 + N(e_1)(k_a \mathrm{sig}^{p_c}(e_1) + k_b \mathrm{sig}^{p_z}(e_1))
            \qquad \text{eq. (16)}

            \dot N(e_1) = \frac{2}{\pi} s_m s_n s_r \|e_1\|^{s_r - 1}
            \frac{e_1 \cdot e_2 / \|e_1\|}{1 + s_n^2 \|e_1\|^{2 s_r}}

        ``S_ci``/``S_zi`` take the polynomial branch when ``s_bar_i != 0`` and
        ``|e1_i| < delta`` (eqs. (8)-(9)). Edge rules: ``N_dot = 0`` at ``e1 = 0``; an element
        on the signed-power branch with ``e1_i = 0`` (which implies ``e2_i = s_bar_i = 0``) has
        ``Sc_dot_i = Sz_dot_i = 0`` (the power's derivative is singular there, its product
        with ``e2_i = 0`` is taken as 0).

        The two common cases (no element switched, every element switched) skip the
        element-wise selection; every path computes the same numbers as the general one.
        """
        g = self._gains
        k_a, k_b = self._k_a, self._k_b
        norm = math.sqrt(float(e1.dot(e1)))
        pc, pz = (self._p_large if norm > 1.0 else self._p_small if norm < 1.0
                  else self._p_unit)
        N = n_factor(norm, g.s_m, g.s_n, g.s_r)
        if norm > 0.0:  # (an OverflowError of ||e1||^(2 s_r) is the caller's LawError)
            N_dot = (self._n_dot_gain * norm ** self._sr_minus_1 * float(e1.dot(e2)) / norm
                     / (1.0 + self._sn2 * norm ** self._two_sr))
        else:
            N_dot = 0.0

        abs_e = np.abs(e1)
        sign_e = np.sign(e1)
        sig_c = abs_e ** pc * sign_e  # sig^pc(e1)
        sig_z = abs_e ** pz * sign_e  # sig^pz(e1)
        phi_bar = k_a * sig_c + k_b * sig_z
        s_bar = e2 + N * phi_bar
        abs_list = abs_e.tolist()
        min_abs = min(abs_list)
        switched: NDArray[np.bool_]
        if min_abs >= g.delta:  # nothing switched (and no e1_i == 0): the power branch
            switched = np.zeros(e1.shape, dtype=np.bool_)
            Sc, Sz, phi, s = sig_c, sig_z, phi_bar, s_bar.copy()
            Sc_dot = pc * abs_e ** (pc - 1.0) * e2
            Sz_dot = pz * abs_e ** (pz - 1.0) * e2
        else:
            every = max(abs_list) < g.delta and 0.0 not in s_bar.tolist()
            switched = (np.ones(e1.shape, dtype=np.bool_) if every
                        else (s_bar != 0.0) & (abs_e < g.delta))
            (l1, l2, l3), (g1, g2, g3) = self._poly_l, self._poly_g
            poly_c = (l1 + (l2 + l3 * abs_e) * abs_e) * e1
            poly_z = (g1 + (g2 + g3 * abs_e) * abs_e) * e1
            (l1, l2x2, l3x3), (g1, g2x2, g3x3) = self._slope_l, self._slope_g
            poly_slope_c = l1 + (l2x2 + l3x3 * abs_e) * abs_e
            poly_slope_z = g1 + (g2x2 + g3x3 * abs_e) * abs_e
            if every:  # every element on the polynomial branch
                Sc, Sz = poly_c, poly_z
                Sc_dot = poly_slope_c * e2
                Sz_dot = poly_slope_z * e2
            else:
                Sc = np.where(switched, poly_c, sig_c)
                Sz = np.where(switched, poly_z, sig_z)
                if min_abs > 0.0:
                    power_slope_c = pc * abs_e ** (pc - 1.0)
                    power_slope_z = pz * abs_e ** (pz - 1.0)
                else:
                    nonzero = abs_e > 0.0
                    safe = np.where(nonzero, abs_e, 1.0)
                    power_slope_c = np.where(nonzero, pc * safe ** (pc - 1.0), 0.0)
                    power_slope_z = np.where(nonzero, pz * safe ** (pz - 1.0), 0.0)
                Sc_dot = np.where(switched, poly_slope_c, power_slope_c) * e2
                Sz_dot = np.where(switched, poly_slope_z, power_slope_z) * e2
            phi = k_a * Sc + k_b * Sz
            s = e2 + N * phi
        phi_dot = N * (k_a * Sc_dot + k_b * Sz_dot) + N_dot * phi
        return SurfaceTerms(s, s_bar, Sc, Sz, Sc_dot, Sz_dot, N, N_dot, switched, phi_dot)
