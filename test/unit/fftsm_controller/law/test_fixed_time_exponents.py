"""The proposed system of Theorem 1, eq. (3), away from the paper's s1 = s2 = 0.5, s3 = 1:
parameter sets where every exponent and factor differs from the others, so that swapping two
of them (s2 with s3, the exponents below |y| = 1 with each other, k1 with k2) changes the
numbers. Each is checked against the closed form written out here, against a quadrature of
our own (composite Simpson in z = ln r) and against the bound of eq. (6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fftsm_controller.law.fixed_time import ProposedSystem
from fftsm_controller.law.settling import settling_time

#: (k1, k2, alpha, beta, s1, s2, s3): no two alike, none the paper's.
SETS = [
    (2.0, 0.7, 1.5, 0.6, 0.3, 2.0, 0.7),
    (0.5, 3.0, 2.5, 0.8, 1.2, 0.4, 2.0),
    (1.3, 0.9, 1.1, 0.55, 0.05, 5.0, 1.5),
]
RADII = (1e-3, 0.01, 0.3, 0.999, 1.0, 1.001, 2.5, 40.0, 1e4)


def _closed_form(k1: float, k2: float, alpha: float, beta: float, s1: float, s2: float,
                 s3: float, r: float) -> float:
    n = 1.0 + 2.0 / math.pi * s1 * math.atan(s2 * r ** s3)
    if r > 1.0:  # 1 + sigma = lambda = 1 + alpha
        return n * (k1 * r ** (1.0 + alpha) + k2 * r ** (1.0 + alpha))
    if r < 1.0:  # 1 + sigma = beta, lambda = 2 beta - 1
        return n * (k1 * r ** beta + k2 * r ** (2.0 * beta - 1.0))
    return n * (k1 + k2)  # every power of 1


def _simpson_time(system: ProposedSystem, y0: float, tol: float, panels: int = 20000) -> float:
    """T = int_{ln tol}^{ln y0} e^z / f(e^z) dz, split at z = 0 where the exponents switch."""
    def part(a: float, b: float) -> float:
        if b <= a:
            return 0.0
        z = np.linspace(a, b, 2 * panels + 1)
        g = np.exp(z) / system.rate(np.exp(z))
        h = (b - a) / (2 * panels)
        return float(h / 3 * (g[0] + g[-1] + 4 * g[1:-1:2].sum() + 2 * g[2:-1:2].sum()))

    lo, hi = math.log(tol), math.log(y0)
    return part(lo, min(hi, 0.0)) + part(max(lo, 0.0), hi)


@pytest.mark.parametrize('params', SETS)
def test_the_rate_is_the_closed_form_on_each_side_of_the_switch(
        params: tuple[float, ...]) -> None:
    system = ProposedSystem(*params)
    for r in RADII:
        assert float(system.rate(np.array([r]))[0]) == pytest.approx(
            _closed_form(*params, r), rel=1e-13), r
        assert system.rhs(-r) == pytest.approx(_closed_form(*params, r), rel=1e-13)


@pytest.mark.parametrize('params', SETS)
@pytest.mark.parametrize('y0', [0.05, 0.8, 3.0, 1e3])
def test_the_settling_time_is_the_integral_of_dr_over_the_rate(
        params: tuple[float, ...], y0: float) -> None:
    system = ProposedSystem(*params)
    assert settling_time(system, y0, tol=1e-6) == pytest.approx(
        _simpson_time(system, y0, 1e-6), rel=1e-8)


@pytest.mark.parametrize('params', SETS)
def test_every_start_settles_within_the_bound_of_eq_6(params: tuple[float, ...]) -> None:
    system = ProposedSystem(*params)
    k1, k2, alpha, beta = params[:4]
    bound = (1.0 - k2 / k1 * math.log1p(k1 / k2)) / ((1.0 - beta) * k1) + \
        1.0 / (alpha * (k1 + k2))
    assert system.bound() == pytest.approx(bound, rel=1e-14)
    times = [settling_time(system, y0, tol=1e-12) for y0 in (1e-3, 1.0, 1e3, 1e8)]
    assert times == sorted(times) and times[-1] < bound
    # N >= 1 is all the bound uses: a larger s1 only shortens the time.
    faster = ProposedSystem(k1, k2, alpha, beta, 3.0 * params[4], *params[5:])
    assert settling_time(faster, 1e3) < settling_time(system, 1e3)
