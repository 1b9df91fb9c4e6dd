"""The non-singular fast fixed-time sliding surface NFSMS, eqs. (7)-(19) (docs/control_law.md 2).

Notation: ``sig^p(x) = |x|^p sign(x)`` element-wise, ``e1 = q - q_d`` (rad),
``e2 = qdot - qdot_d`` (rad/s). The surface ``s`` has the units of ``e2`` (rad/s).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_msgs_py.jit import kernel, power

Vector = NDArray[np.float64]

_TWO_OVER_PI = 2.0 / math.pi


@kernel
def sig(x: float, p: float) -> float:
    r"""Signed power :math:`\mathrm{sig}^p(x) = |x|^p \operatorname{sign}(x)` of a number, the
    paper's notation of eqs. (3) and (7) (dimensionless ``p``; the result in the units of ``x``
    to the ``p``)."""
    sign = 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0
    result: float = abs(x) ** p * sign
    return result


@kernel
def n_factor(norm: float, m: float, n: float, r: float) -> float:
    r"""The fast factor of eq. (3) / eq. (7) / eq. (22).

    .. math:: N(x) = 1 + \frac{2}{\pi} m \arctan(n \|x\|^r)

    A power too large for a float raises ``OverflowError``: the law's ``step`` turns it into a
    ``LawError`` (a state that far out gives no meaningful torque, docs/control_law.md).
    """
    return 1.0 + _TWO_OVER_PI * m * math.atan(n * power(norm, r))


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


def exponent_table(alpha: float, beta: float) -> tuple[float, float, float, float, float, float]:
    """The pairs :func:`exponent_switch` gives above, below and at ``||e1|| = 1`` (the
    exponents of eqs. (8)-(9), dimensionless), flat, in the order :func:`switched_exponents`
    takes them (the kernels' constants)."""
    (a1, b1), (a2, b2), (a3, b3) = (exponent_switch(probe, alpha, beta)
                                    for probe in (2.0, 0.5, 1.0))
    return a1, b1, a2, b2, a3, b3


@kernel
def switched_exponents(norm_e1: float, large: tuple[float, float], small: tuple[float, float],
                       unit: tuple[float, float]) -> tuple[float, float]:
    """The exponent pair for ``||e1||``: ``large`` above 1, ``small`` below, ``unit`` at 1
    (the three values :func:`exponent_switch` gives, precomputed; eqs. (8)-(9) and (22))."""
    if norm_e1 > 1.0:
        return large
    if norm_e1 < 1.0:
        return small
    return unit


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

        These are :func:`switch_coefficients` at ``p = 2 beta1 - 1`` (the ``l``) and at
        ``p = 4 beta1 - 3`` (the ``g``), and are computed so. For ``3/4 < beta1 < 1`` the two
        forms round alike, number for number (every difference of the exponents is exact
        there, and the halving is a power of two); ``test_law_terms.py`` holds them to the
        formulas above.
        """
        l1, l2, l3 = switch_coefficients(2.0 * beta1 - 1.0, delta)
        g1, g2, g3 = switch_coefficients(4.0 * beta1 - 3.0, delta)
        return cls(l1=l1, l2=l2, l3=l3, g1=g1, g2=g2, g3=g3)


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


@kernel
def switch_polynomial(e: float, c1: float, c2: float, c3: float) -> float:
    r"""The odd cubic of eqs. (8)-(9) (misprint 1: ``e^3``, not ``e^-3``), at a number ``e``.

    .. math:: P(e) = c_1 e + c_2 e^2 \operatorname{sign}(e) + c_3 e^3
    """
    a = abs(e)
    result: float = (c1 + (c2 + c3 * a) * a) * e
    return result


@kernel
def switch_polynomial_slope(e: float, c1: float, c2: float, c3: float) -> float:
    r"""``dP/de`` of :func:`switch_polynomial`, the factor of ``e2`` in eqs. (18)-(19).

    .. math:: P'(e) = c_1 + 2 c_2 |e| + 3 c_3 e^2
    """
    a = abs(e)
    result: float = c1 + (2.0 * c2 + 3.0 * c3 * a) * a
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


def per_joint(values: tuple[float, ...], n: int, name: str) -> Vector:
    """A per-joint gain (one entry for every joint, or ``n``) as ``n`` values (read-only), in
    the gain's units (``k_joint``: the dimensionless ``kappa_i`` of eq. (7')).

    Raises:
        LawError: neither one entry nor ``n``.
    """
    if len(values) not in (1, n):
        raise LawError(f'{name}={list(values)!r}: expected one entry (every joint) or n = {n} '
                       '(one per joint)')
    vector = np.array(values * n if len(values) == 1 else values, dtype=np.float64)
    vector.flags.writeable = False
    return vector


def scalar_array(x: float) -> Vector:
    """``x`` as a read-only 0-d float64 array, in the units of ``x``.

    The hot loops multiply 7-element arrays by gains: a 0-d array operand costs numpy about
    half what a Python float does (no scalar conversion per call) and gives the same numbers.
    """
    result: Vector = np.array(x, dtype=np.float64)
    result.flags.writeable = False
    return result


# The constants of _nfsms_kernel, in this order (NfsmsSurface computes them once per gains set).
_K_A, _K_B, _DELTA, _PC_LARGE, _PZ_LARGE, _PC_SMALL, _PZ_SMALL, _PC_UNIT, _PZ_UNIT, _S_M, _S_N, \
    _S_R, _N_DOT_GAIN, _SR_MINUS_1, _SN2, _TWO_SR, _L1, _L2, _L3, _G1, _G2, _G3 = range(22)
_N_CONSTANTS = 22
#: Rows of the kernel's output block.
_S, _S_BAR, _SC, _SZ, _SC_DOT, _SZ_DOT, _PHI_DOT = range(7)


@kernel
def _nfsms_kernel(e1: Vector, e2: Vector, c: Vector, kappa: Vector, out: Vector,
                  switched: NDArray[np.bool_]) -> tuple[float, float]:
    """Eqs. (7)-(19) element by element: fills ``out`` (rows _S ... _PHI_DOT) and
    ``switched``, returns ``(N, N_dot)``. ``c`` holds the constants (_K_A ... _G3); joint i
    uses the surface gains ``kappa_i k_a`` and ``kappa_i k_b`` (``kappa``: one entry a joint,
    :func:`per_joint`)."""
    n = e1.shape[0]
    norm2 = 0.0
    e1e2 = 0.0
    for i in range(n):
        norm2 += e1[i] * e1[i]
        e1e2 += e1[i] * e2[i]
    norm = math.sqrt(norm2)
    # The exponents (pc, pz) of eqs. (8)-(9): they switch on ||e1|| (exponent_switch).
    pc, pz = switched_exponents(norm, (c[_PC_LARGE], c[_PZ_LARGE]), (c[_PC_SMALL], c[_PZ_SMALL]),
                                (c[_PC_UNIT], c[_PZ_UNIT]))
    # N(e1) of eq. (7) and its time derivative along e1_dot = e2.
    N = n_factor(norm, c[_S_M], c[_S_N], c[_S_R])
    if norm > 0.0:
        N_dot = (c[_N_DOT_GAIN] * power(norm, c[_SR_MINUS_1]) * e1e2 / norm
                 / (1.0 + c[_SN2] * power(norm, c[_TWO_SR])))
    else:
        N_dot = 0.0
    delta = c[_DELTA]
    for i in range(n):
        k_a = c[_K_A] * kappa[i]
        k_b = c[_K_B] * kappa[i]
        x, v = e1[i], e2[i]
        a = abs(x)
        sig_c = sig(x, pc)
        sig_z = sig(x, pz)
        s_bar = v + N * (k_a * sig_c + k_b * sig_z)  # eq. (16)
        on_switch = s_bar != 0.0 and a < delta  # the polynomial branch of eqs. (8)-(9)
        if on_switch:
            Sc = switch_polynomial(x, c[_L1], c[_L2], c[_L3])  # eqs. (8), (10)-(12)
            Sz = switch_polynomial(x, c[_G1], c[_G2], c[_G3])  # eqs. (9), (13)-(15)
            Sc_dot = switch_polynomial_slope(x, c[_L1], c[_L2], c[_L3]) * v  # eq. (18)
            Sz_dot = switch_polynomial_slope(x, c[_G1], c[_G2], c[_G3]) * v  # eq. (19)
        else:
            Sc, Sz = sig_c, sig_z
            if a > 0.0:
                Sc_dot = pc * a ** (pc - 1.0) * v
                Sz_dot = pz * a ** (pz - 1.0) * v
            else:  # e1_i = 0 on this branch implies e2_i = 0 (edge rule of evaluate)
                Sc_dot = 0.0
                Sz_dot = 0.0
        phi = k_a * Sc + k_b * Sz
        out[_S, i] = v + N * phi  # eq. (7)
        out[_S_BAR, i] = s_bar
        out[_SC, i] = Sc
        out[_SZ, i] = Sz
        out[_SC_DOT, i] = Sc_dot
        out[_SZ_DOT, i] = Sz_dot
        out[_PHI_DOT, i] = N * (k_a * Sc_dot + k_b * Sz_dot) + N_dot * phi
        switched[i] = on_switch
    return N, N_dot


class NfsmsSurface:
    """The NFSMS surface for one gains set (derived constants are computed once).

    The gains are fixed for the life of the object: build a new surface for new gains.
    """

    def __init__(self, gains: Gains) -> None:
        g = gains
        self._gains = g
        self.coefficients = c = SwitchCoefficients.from_gains(g.beta1, g.delta)
        k = np.empty(_N_CONSTANTS)
        k[_K_A], k[_K_B], k[_DELTA] = g.k_a, g.k_b, g.delta
        # The exponents (pc, pz) of eqs. (8)-(9) for ||e1|| > 1, < 1 and == 1.
        k[_PC_LARGE:_PZ_UNIT + 1] = exponent_table(g.alpha1, g.beta1)
        # N(e1) and the constant factors of N_dot (its gain (2/pi) s_m s_n s_r and exponents).
        k[_S_M], k[_S_N], k[_S_R] = g.s_m, g.s_n, g.s_r
        k[_N_DOT_GAIN] = _TWO_OVER_PI * g.s_m * g.s_n * g.s_r
        k[_SR_MINUS_1], k[_SN2], k[_TWO_SR] = g.s_r - 1.0, g.s_n ** 2, 2.0 * g.s_r
        # The switch coefficients of eqs. (10)-(15).
        k[_L1], k[_L2], k[_L3], k[_G1], k[_G2], k[_G3] = c
        self._constants = k
        self._kappa: dict[int, Vector] = {}

    def kappa(self, n: int) -> Vector:
        """The per-joint surface scales ``kappa`` of ``k_joint`` for ``n`` joints (eq. (7'),
        dimensionless; read-only).

        Raises:
            LawError: ``k_joint`` has neither one entry nor ``n``.
        """
        kappa = self._kappa.get(n)
        if kappa is None:
            kappa = self._kappa[n] = per_joint(self._gains.k_joint, n, 'k_joint')
        return kappa

    @property
    def gains(self) -> Gains:
        """The gains this surface was built for."""
        return self._gains

    @property
    def constants(self) -> Vector:
        """The derived constants of :func:`_nfsms_kernel` for these gains (the coefficients of
        eqs. (10)-(15) and the exponents of eqs. (8)-(9); read-only)."""
        view = self._constants.view()
        view.flags.writeable = False
        return view

    def evaluate(self, e1: Vector, e2: Vector) -> SurfaceTerms:
        r"""The surface and its time derivative at ``(e1, e2)`` (float64 vectors, one length).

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

        The arrays returned are fresh: views of one block allocated for this call.
        """
        n = e1.shape[0]
        out = np.empty((7, n))
        switched = np.empty(n, dtype=np.bool_)
        N, N_dot = _nfsms_kernel(e1, e2, self._constants, self.kappa(n), out, switched)
        return SurfaceTerms(out[_S], out[_S_BAR], out[_SC], out[_SZ], out[_SC_DOT],
                            out[_SZ_DOT], N, N_dot, switched, out[_PHI_DOT])
