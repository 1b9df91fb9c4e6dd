r"""The settling time of an odd scalar system :math:`\dot y = -f(|y|)\operatorname{sign}(y)`:
:math:`T = \int dr / f(r)` from :math:`|y_0|` down to a level, integrated in :math:`z = \ln r`
by adaptive Gauss-Legendre quadrature (docs/fixed_time.md, the method and its checks). It
takes any :class:`~fftsm_controller.law.fixed_time.DecayingSystem` (the systems of Theorem 1
and Remark 2 in :mod:`~fftsm_controller.law.fixed_time`). numpy and the standard library only.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.fixed_time import DecayingSystem, FloatArray, _require

__all__ = ['settling_time']


# Gauss-Legendre pair used on every panel: the 20-point value is kept, |G20 - G10| is its
# (pessimistic) error estimate.
_X_LO, _W_LO = np.polynomial.legendre.leggauss(10)
_X_HI, _W_HI = np.polynomial.legendre.leggauss(20)
_X_ALL = np.concatenate([_X_LO, _X_HI])
_N_LO = _X_LO.size
_MAX_PANELS = 4000


def _dt_dz(system: DecayingSystem, z: FloatArray) -> FloatArray:
    """:math:`dt/dz = r / f(r)` at :math:`r = e^z`, s; LawError if f is not finite and > 0."""
    r = np.exp(z)
    try:
        f = np.asarray(system.rate(r), dtype=np.float64)
    except FloatingPointError as err:
        raise LawError(
            f'the rate overflows float64 for |y| in [{r.min()!r}, {r.max()!r}]'
        ) from err
    if f.shape != r.shape or not np.all(np.isfinite(f)) or not np.all(f > 0.0):
        bad = r[~(np.isfinite(f) & (f > 0.0))] if f.shape == r.shape else r
        raise LawError(
            f'the rate must be finite and > 0 for |y| > 0; it is not at |y| = {float(bad[0])!r}'
        )
    return r / f


def _panel(system: DecayingSystem, a: float, b: float) -> tuple[float, float]:
    """The 20-point Gauss-Legendre integral of dt/dz over [a, b] and its error estimate."""
    half, mid = 0.5 * (b - a), 0.5 * (a + b)
    g = _dt_dz(system, mid + half * _X_ALL)
    lo = half * float(np.dot(_W_LO, g[:_N_LO]))
    hi = half * float(np.dot(_W_HI, g[_N_LO:]))
    return hi, abs(hi - lo)


def settling_time(
    system: DecayingSystem,
    y0: float,
    tol: float = 1e-6,
    t_max: float = 1e4,
    *,
    rtol: float = 1e-12,
) -> float:
    r"""The time (s) at which :math:`|y(t)|` of an odd scalar system first reaches ``tol``.

    For :math:`\dot y = -f(|y|)\operatorname{sign}(y)` with :math:`f > 0` on :math:`r > 0`,
    :math:`|y|` decreases monotonically, so the first time it reaches :math:`\varepsilon` is

    .. math::

        T(y_0, \varepsilon) = \int_{\varepsilon}^{|y_0|} \frac{dr}{f(r)}
                             = \int_{\ln \varepsilon}^{\ln |y_0|} \frac{e^z}{f(e^z)}\, dz,

    the proof of Theorem 1 (eqs. (4)-(5)) without the bounding steps. In :math:`z = \ln r` the
    integrand is smooth and bounded on each side of the switching radius :math:`|y| = 1`: the
    non-Lipschitz point :math:`y = 0` moves to :math:`z = -\infty` and the explosive far field
    (rates like :math:`|y|^{1+\alpha}` at :math:`|y| = 10^8`) becomes an exponentially small
    integrand, so neither stiffness nor step-size limits arise.

    Method: globally adaptive Gauss-Legendre quadrature. The z-interval is split at
    :math:`z = 0` (|y| = 1, where the exponents switch); every panel is integrated with the
    10- and 20-point rules, the 20-point value is kept and :math:`|G_{20} - G_{10}|` is taken
    as its error (an overestimate, since G20 is far more accurate than G10 on these analytic
    integrands); the panel with the largest error is bisected until the summed estimate is at
    most ``rtol`` times the total. Accuracy: relative error below ``rtol`` (default 1e-12);
    the test suite checks closed forms to rtol 1e-10 and an independent RK4 time-stepping run.

    Args:
        system: any object with ``rate(r)`` (the four systems of
            :mod:`~fftsm_controller.law.fixed_time` qualify).
        y0: initial state (any sign; odd systems give T(-y0) = T(y0)).
        tol: the level :math:`\varepsilon > 0` whose first crossing is timed.
        t_max: give-up time, s; LawError if the system needs longer.
        rtol: relative accuracy of the quadrature, in [1e-14, 1e-3].

    Returns:
        The settling time, s; 0.0 if :math:`|y_0| \le \varepsilon` (including y0 = 0).

    Raises:
        LawError: non-finite y0, tol <= 0, t_max <= 0, rtol out of range, a rate that overflows
            float64 at :math:`|y_0|` (about :math:`|y_0| > 10^{134}` for the paper's alpha), a
            rate that is not positive, no convergence within the panel budget, or T > t_max.
    """
    _require('y0', y0, 'y0 finite', 'settling_time', lambda v: True)
    _require('tol', tol, 'tol > 0', 'settling_time', lambda v: v > 0.0)
    _require('t_max', t_max, 't_max > 0', 'settling_time', lambda v: v > 0.0)
    _require('rtol', rtol, '1e-14 <= rtol <= 1e-3', 'settling_time', lambda v: 1e-14 <= v <= 1e-3)
    r0 = abs(float(y0))
    if r0 <= tol:
        return 0.0
    za, zb = math.log(tol), math.log(r0)
    edges = [za, 0.0, zb] if za < 0.0 < zb else [za, zb]
    with np.errstate(over='raise', invalid='raise', divide='raise', under='ignore'):
        # Max-heap on the error estimate: (-err, a, b, value).
        heap: list[tuple[float, float, float, float]] = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            value, err = _panel(system, a, b)
            heapq.heappush(heap, (-err, a, b, value))
        while True:
            total = math.fsum(item[3] for item in heap)
            error = math.fsum(-item[0] for item in heap)
            if error <= rtol * total:
                break
            if len(heap) >= _MAX_PANELS:
                raise LawError(
                    f'settling_time did not converge from y0 = {y0!r} to tol = {tol!r} within '
                    f'{_MAX_PANELS} panels (estimated error {error!r} s of {total!r} s)'
                )
            _, a, b, _ = heapq.heappop(heap)
            mid = 0.5 * (a + b)
            for lo, hi in ((a, mid), (mid, b)):
                value, err = _panel(system, lo, hi)
                heapq.heappush(heap, (-err, lo, hi, value))
    if total > t_max:
        raise LawError(
            f'|y| does not reach tol = {tol!r} from y0 = {y0!r} within t_max = {t_max!r} s '
            f'(it takes {total!r} s)'
        )
    return total

