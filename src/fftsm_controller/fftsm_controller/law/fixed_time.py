r"""The fast fixed-time stable system of Theorem 1 (eq. (3)) and Remark 2's comparison systems
(docs/control_law.md section 1; the method and its checks: docs/fixed_time.md).

Every system is scalar, odd and autonomous, :math:`\dot y = -f(|y|)\,\operatorname{sign}(y)`,
a frozen dataclass with ``rate(r)`` (:math:`f(r)` for an array of magnitudes), ``rhs(y)`` and
``bound()`` (its settling-time bound, s), validated at construction (an invalid parameter is a
:class:`~fftsm_controller.law.errors.LawError` naming it).
:func:`~fftsm_controller.law.settling.settling_time` integrates :math:`dt = dr / f(r)` in
:math:`z = \ln r`. numpy and the standard library only.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError

if TYPE_CHECKING:
    from fftsm_controller.law.gains import Gains

FloatArray = NDArray[np.float64]

__all__ = [
    'PAPER_PARAMETERS',
    'CaoSystem',
    'ClassicFixedTimeSystem',
    'DecayingSystem',
    'FixedTimeParameters',
    'FixedTimeSystem',
    'NiSystem',
    'ProposedSystem',
    'comparison_systems',
    'theorem1_bounds',
]


class FixedTimeParameters(NamedTuple):
    """The parameters of Theorem 1 (dimensionless exponents; k1, k2 in 1/s for unit-free y)."""

    k1: float
    k2: float
    alpha: float
    beta: float
    s1: float
    s2: float
    s3: float


# The paper's section 4 surface gains (ka, kb, alpha1, beta1, sm, sn, sr) read as Theorem 1's
# (k1, k2, alpha, beta, s1, s2, s3), as docs/control_law.md's sanity figure does.
PAPER_PARAMETERS = FixedTimeParameters(
    k1=0.8, k2=0.6, alpha=9.0 / 7.0, beta=15.0 / 17.0, s1=0.5, s2=0.5, s3=1.0
)


def _require(
    name: str, value: object, rule: str, source: str, ok: Callable[[float], bool]
) -> None:
    """Raise LawError unless ``value`` is a finite real number for which ``ok`` holds."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise LawError(f'{name} = {value!r} must be a real number ({source})')
    if not (math.isfinite(value) and ok(float(value))):
        raise LawError(f'{name} = {value!r} violates {rule} ({source})')


def _check_gains(k1: float, k2: float, source: str) -> None:
    _require('k1', k1, 'k1 > 0', source, lambda v: v > 0.0)
    _require('k2', k2, 'k2 > 0', source, lambda v: v > 0.0)


def _magnitudes(r: FloatArray) -> FloatArray:
    return np.asarray(r, dtype=np.float64)


def _switched(r: FloatArray, above: float, below: float) -> FloatArray:
    r"""An exponent: ``above`` for r > 1, ``below`` for r < 1, their mean at r = 1.

    The paper writes the switch with :math:`\operatorname{sgn}(|y| - 1)`; the mean is its
    sgn = 0 value. Selecting the two values directly keeps them exact (the sgn arithmetic
    rounds, e.g. Ni's :math:`\phi` would come out as 1 + 2e-16 below |y| = 1).
    """
    return np.where(r > 1.0, above, np.where(r < 1.0, below, 0.5 * (above + below)))


class _OddSystem:
    r"""Right-hand side of an odd system, :math:`\dot y = -f(|y|)\operatorname{sign}(y)`."""

    def rate(self, r: FloatArray) -> FloatArray:  # pragma: no cover - every subclass overrides
        raise NotImplementedError

    def rhs(self, y: float) -> float:
        r"""Return :math:`\dot y` at scalar ``y``; LawError if y is not finite or f overflows."""
        if not math.isfinite(y):
            raise LawError(f'y = {y!r} must be finite')
        if y == 0.0:
            return 0.0
        with np.errstate(over='raise', invalid='raise', under='ignore'):
            try:
                f = float(self.rate(np.array([abs(y)]))[0])
            except FloatingPointError as err:
                raise LawError(f'the rate at |y| = {abs(y)!r} overflows float64') from err
        return -math.copysign(f, y)


@dataclass(frozen=True)
class ProposedSystem(_OddSystem):
    r"""The fast fixed-time stable system of Theorem 1, eq. (3):

    .. math::

        \dot y = -N(y)\left(k_1 \operatorname{sig}^{1+\sigma}(y)
                  + k_2 \operatorname{sig}^{\lambda}(y)\right), \qquad
        N(y) = 1 + \frac{2}{\pi} s_1 \arctan\left(s_2 |y|^{s_3}\right),

        \sigma = \frac{\alpha(1 + \operatorname{sgn}(|y|-1))}{2}
                 + \frac{(\beta-1)(1 - \operatorname{sgn}(|y|-1))}{2}, \qquad
        \lambda = \frac{2\beta + \alpha}{2}
                  + \frac{(2 - 2\beta + \alpha)\operatorname{sgn}(|y|-1)}{2},

    i.e. :math:`1+\sigma = \lambda = 1+\alpha` for :math:`|y| > 1` and :math:`1+\sigma = \beta`,
    :math:`\lambda = 2\beta - 1` for :math:`|y| < 1` (at :math:`|y| = 1` the sgn = 0 mid-values,
    where every power of 1 is 1). Requires :math:`\alpha > 1`, :math:`1/2 < \beta < 1`,
    :math:`k_1, k_2, s_1, s_2, s_3 > 0` (Theorem 1).
    """

    k1: float
    k2: float
    alpha: float
    beta: float
    s1: float
    s2: float
    s3: float
    name: ClassVar[str] = 'proposed'
    label: ClassVar[str] = 'proposed, Theorem 1 eq. (3)'

    def __post_init__(self) -> None:
        source = 'Theorem 1'
        _check_gains(self.k1, self.k2, source)
        _require('alpha', self.alpha, 'alpha > 1', source, lambda v: v > 1.0)
        _require('beta', self.beta, '1/2 < beta < 1', source, lambda v: 0.5 < v < 1.0)
        _require('s1', self.s1, 's1 > 0', source, lambda v: v > 0.0)
        _require('s2', self.s2, 's2 > 0', source, lambda v: v > 0.0)
        _require('s3', self.s3, 's3 > 0', source, lambda v: v > 0.0)

    def N(self, r: FloatArray) -> FloatArray:  # noqa: N802 - the paper's symbol
        r"""The gain :math:`N(y) = 1 + (2/\pi) s_1 \arctan(s_2 |y|^{s_3})` of eq. (3), |y| = r."""
        r = _magnitudes(r)
        return 1.0 + (2.0 / np.pi) * self.s1 * np.arctan(self.s2 * r**self.s3)

    def rate(self, r: FloatArray) -> FloatArray:
        r""":math:`f(r) = N(r)(k_1 r^{1+\sigma} + k_2 r^{\lambda})` of eq. (3), :math:`r \ge 0`."""
        r = _magnitudes(r)
        one_plus_sigma = _switched(r, 1.0 + self.alpha, self.beta)
        lam = _switched(r, 1.0 + self.alpha, 2.0 * self.beta - 1.0)
        return self.N(r) * (self.k1 * r**one_plus_sigma + self.k2 * r**lam)

    def bound(self) -> float:
        r"""The settling-time bound of eq. (6), s:

        .. math::

            T_1 \le \frac{1}{(1-\beta)k_1}\left(1 - \frac{k_2}{k_1}
                     \ln\left(1 + \frac{k_1}{k_2}\right)\right) + \frac{1}{\alpha(k_1 + k_2)}.

        The first term bounds the time spent in :math:`|y| < 1`, the second the time in
        :math:`|y| > 1` (both take :math:`N \ge 1`, proof of Theorem 1, eqs. (4)-(5)).
        """
        k1, k2, alpha, beta = self.k1, self.k2, self.alpha, self.beta
        inner = (1.0 - (k2 / k1) * math.log1p(k1 / k2)) / ((1.0 - beta) * k1)
        return inner + 1.0 / (alpha * (k1 + k2))


@dataclass(frozen=True)
class NiSystem(_OddSystem):
    r"""Ni et al.'s fast fixed-time stable system, as quoted in Remark 2:

    .. math::

        \dot y = -k_1 \operatorname{sig}^{\phi(y)}(y) - k_2 \operatorname{sig}^{\beta}(y),
        \qquad \phi = \frac{1}{2} + \frac{\alpha}{2}
                       + \frac{(\alpha - 1)\operatorname{sgn}(|y|-1)}{2},

    i.e. :math:`\phi = \alpha` for :math:`|y| > 1` and :math:`\phi = 1` for :math:`|y| < 1`.
    Requires :math:`\alpha > 1`, :math:`0 < \beta < 1`, :math:`k_1, k_2 > 0` (the conditions
    under which the bound of Remark 2 is finite).
    """

    k1: float
    k2: float
    alpha: float
    beta: float
    name: ClassVar[str] = 'ni'
    label: ClassVar[str] = 'Ni et al.'

    def __post_init__(self) -> None:
        source = 'Ni et al., Remark 2'
        _check_gains(self.k1, self.k2, source)
        _require('alpha', self.alpha, 'alpha > 1', source, lambda v: v > 1.0)
        _require('beta', self.beta, '0 < beta < 1', source, lambda v: 0.0 < v < 1.0)

    def rate(self, r: FloatArray) -> FloatArray:
        r""":math:`f(r) = k_1 r^{\phi(r)} + k_2 r^{\beta}` at :math:`r \ge 0` (Remark 2's
        system of Ni et al.), in 1/s times the units of ``r``."""
        r = _magnitudes(r)
        phi = _switched(r, self.alpha, 1.0)
        return self.k1 * r**phi + self.k2 * r**self.beta

    def bound(self) -> float:
        r"""Remark 2's bound for Ni et al.'s system, s:

        .. math::

            T \le \frac{1}{k_1(1-\beta)}\ln\left(1 + \frac{k_1}{k_2}\right)
                 + \frac{1}{k_1(\alpha - 1)}.

        The first term is the exact time from :math:`|y| = 1` to 0; the second bounds the time
        from :math:`|y| = \infty` to 1 by dropping the :math:`k_2` term.
        """
        k1, k2, alpha, beta = self.k1, self.k2, self.alpha, self.beta
        return math.log1p(k1 / k2) / (k1 * (1.0 - beta)) + 1.0 / (k1 * (alpha - 1.0))


@dataclass(frozen=True)
class CaoSystem(_OddSystem):
    r"""Cao et al.'s fast fixed-time stable system, as quoted in Remark 2:

    .. math::

        \dot y = -k_1 \operatorname{sig}^{1 + \alpha(1 + \operatorname{sgn}(|y|-1))/2}(y)
                  - k_2 \operatorname{sig}^{\beta}(y),

    i.e. :math:`-k_1 \operatorname{sig}^{1+\alpha}(y) - k_2 \operatorname{sig}^\beta(y)` for
    :math:`|y| > 1` and :math:`-k_1 y - k_2 \operatorname{sig}^\beta(y)` for :math:`|y| < 1`.
    Requires :math:`\alpha > 0`, :math:`0 < \beta < 1`, :math:`k_1, k_2 > 0`: the conditions
    under which its bound is finite (Cao et al.'s own statement is not in the seed; the paper's
    comparison uses :math:`\alpha > 1` anyway).
    """

    k1: float
    k2: float
    alpha: float
    beta: float
    name: ClassVar[str] = 'cao'
    label: ClassVar[str] = 'Cao et al.'

    def __post_init__(self) -> None:
        source = 'Cao et al., Remark 2'
        _check_gains(self.k1, self.k2, source)
        _require('alpha', self.alpha, 'alpha > 0', source, lambda v: v > 0.0)
        _require('beta', self.beta, '0 < beta < 1', source, lambda v: 0.0 < v < 1.0)

    def rate(self, r: FloatArray) -> FloatArray:
        r""":math:`f(r) = k_1 r^{1 + \alpha(1 + \operatorname{sgn}(r-1))/2} + k_2 r^{\beta}`
        (Remark 2's system of Cao et al.), in 1/s times the units of ``r``."""
        r = _magnitudes(r)
        return self.k1 * r ** _switched(r, 1.0 + self.alpha, 1.0) + self.k2 * r**self.beta

    def bound(self) -> float:
        r"""Remark 2's (readable) bound for Cao et al.'s system, s:

        .. math::

            T \le \frac{1}{k_1(1-\beta)}\ln\left(1 + \frac{k_1}{k_2}\right)
                 + \frac{1}{k_1 \alpha}.

        The first term is the exact time from :math:`|y| = 1` to 0; the second bounds the time
        from :math:`|y| = \infty` to 1 by dropping the :math:`k_2` term.
        """
        k1, k2, alpha, beta = self.k1, self.k2, self.alpha, self.beta
        return math.log1p(k1 / k2) / (k1 * (1.0 - beta)) + 1.0 / (k1 * alpha)


@dataclass(frozen=True)
class ClassicFixedTimeSystem(_OddSystem):
    r"""The classic fixed-time stable system (Zuo; Polyakov):

    .. math::

        \dot y = -k_1 \operatorname{sig}^{\alpha}(y) - k_2 \operatorname{sig}^{\beta}(y),

    with :math:`\alpha > 1`, :math:`0 < \beta < 1`, :math:`k_1, k_2 > 0`.
    """

    k1: float
    k2: float
    alpha: float
    beta: float
    name: ClassVar[str] = 'classic'
    label: ClassVar[str] = 'classic (Zuo/Polyakov)'

    def __post_init__(self) -> None:
        source = 'classic fixed-time system'
        _check_gains(self.k1, self.k2, source)
        _require('alpha', self.alpha, 'alpha > 1', source, lambda v: v > 1.0)
        _require('beta', self.beta, '0 < beta < 1', source, lambda v: 0.0 < v < 1.0)

    def rate(self, r: FloatArray) -> FloatArray:
        r""":math:`f(r) = k_1 r^{\alpha} + k_2 r^{\beta}` at :math:`r \ge 0` (Polyakov 2012,
        Lemma 1 with k = 1), in 1/s times the units of ``r``."""
        r = _magnitudes(r)
        return self.k1 * r**self.alpha + self.k2 * r**self.beta

    def bound(self) -> float:
        r"""The classic bound, s:

        .. math::

            T \le \frac{1}{k_1(\alpha - 1)} + \frac{1}{k_2(1 - \beta)}.

        Source: Polyakov, "Nonlinear feedback design for fixed-time stabilization of linear
        control systems", IEEE TAC 57(8), 2012, Lemma 1 with exponent k = 1 (also used by Zuo,
        IET CTA 2015). It follows by dropping the :math:`k_2` term for :math:`|y| > 1`
        (:math:`\int_1^\infty dr/(k_1 r^\alpha)`) and the :math:`k_1` term for :math:`|y| < 1`
        (:math:`\int_0^1 dr/(k_2 r^\beta)`).
        """
        k1, k2, alpha, beta = self.k1, self.k2, self.alpha, self.beta
        return 1.0 / (k1 * (alpha - 1.0)) + 1.0 / (k2 * (1.0 - beta))


class DecayingSystem(Protocol):
    """What :func:`~fftsm_controller.law.settling.settling_time` needs: the decay rate f(r) of
    an odd scalar system."""

    def rate(self, r: FloatArray) -> FloatArray:
        r"""The decay rate :math:`f(r) \ge 0` of :math:`\dot y = -f(|y|)\,\mathrm{sign}(y)`
        at the magnitudes ``r``, in 1/s times the units of ``r``."""
        ...


class FixedTimeSystem(DecayingSystem, Protocol):
    """A fixed-time stable system of this module: a rate, a right-hand side and a bound."""

    name: ClassVar[str]
    label: ClassVar[str]

    def rhs(self, y: float) -> float:
        r""":math:`\dot y` at ``y`` (the system's equation, e.g. eq. (3) for the proposed one),
        in the units of ``y`` per second."""
        ...

    def bound(self) -> float:
        """The system's upper bound on the settling time from any ``y(0)``, s (eq. (6) for the
        proposed one, Remark 2 for the others)."""
        ...


def comparison_systems(
    params: FixedTimeParameters,
) -> tuple[ProposedSystem, NiSystem, CaoSystem, ClassicFixedTimeSystem]:
    """The proposed system and the three comparison systems with the same k1, k2, alpha, beta."""
    k1, k2, alpha, beta, s1, s2, s3 = params
    return (
        ProposedSystem(k1, k2, alpha, beta, s1, s2, s3),
        NiSystem(k1, k2, alpha, beta),
        CaoSystem(k1, k2, alpha, beta),
        ClassicFixedTimeSystem(k1, k2, alpha, beta),
    )


def theorem1_bounds(gains: Gains) -> tuple[float | None, float | None]:
    r"""Theorem 1's bounds (eq. (6), s) for the law's two phases, with ``gains``.

    - **Sliding phase.** On the surface ``s = 0`` (eqs. (7)-(9)) each joint's error follows
      eq. (3) with

      .. math::

          k_1 = k_a,\; k_2 = k_b,\; \alpha = 2\alpha_1,\; \beta = 2\beta_1 - 1,\;
          (s_1, s_2, s_3) = (s_m, s_n, s_r):

      the surface's exponents ``1 + 2 alpha1``, ``2 beta1 - 1`` and ``4 beta1 - 3`` are
      eq. (3)'s ``1 + alpha``, ``beta`` and ``2 beta - 1``.
    - **Reaching phase.** With an exact model the nominal reaching law (eq. (22)) is eq. (3)
      in ``s`` with ``(gamma1, gamma2, 2 alpha2, 2 beta2 - 1, ss_m, ss_n, ss_r)``; its extra
      ``-gamma3 s`` only speeds it up.

    ``None`` for a phase whose gains break Theorem 1's conditions. What the bounds say about
    a simulated run, and what not: docs/sweeps.md.
    """

    def bound(k1: float, k2: float, alpha: float, beta: float, s: tuple[float, float, float]
              ) -> float | None:
        try:
            return ProposedSystem(k1, k2, 2.0 * alpha, 2.0 * beta - 1.0, *s).bound()
        except LawError:
            return None

    g = gains
    return (bound(g.k_a, g.k_b, g.alpha1, g.beta1, (g.s_m, g.s_n, g.s_r)),
            bound(g.gamma1, g.gamma2, g.alpha2, g.beta2, (g.ss_m, g.ss_n, g.ss_r)))
