"""The plant's compiled free-flyer step (fftsm_sim.lie) against Pinocchio's own functions, and
its angle coefficients against exact rational arithmetic."""

from __future__ import annotations

from collections.abc import Iterator
from fractions import Fraction
from math import factorial

import numpy as np
import pinocchio as pin
import pytest

from fftsm_msgs_py.free_flyer import free_flyer_model
from fftsm_sim.lie import SMALL_ANGLE, _coefficients, dexp_inv, integrate
from fftsm_sim.robot import shipped_robot


@pytest.fixture(scope='module')
def model() -> pin.Model:
    return free_flyer_model(shipped_robot().urdf)


def _sample(model: pin.Model, rng: np.random.Generator, scale: float
            ) -> tuple[np.ndarray, np.ndarray]:
    x = pin.integrate(model, pin.neutral(model), rng.normal(size=model.nv))
    return x, rng.normal(size=model.nv) * scale


@pytest.mark.parametrize('scale', [1e-6, 1e-4, 1e-3, 0.05, 0.3, 0.6])
def test_integrate_is_pinocchios_integrate(model: pin.Model, scale: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(100):
        x, dx = _sample(model, rng, scale)
        out = np.empty(model.nq)
        integrate(x, dx, out)
        np.testing.assert_allclose(out, pin.integrate(model, x, dx), rtol=0, atol=2e-15)
        integrate(x, dx, x)  # in place, as the integrators call it
        np.testing.assert_array_equal(x, out)


def _right_jacobian(xi: np.ndarray) -> np.ndarray:
    """SE(3)'s right Jacobian at ``xi`` (linear part first, Pinocchio's order) by its power
    series ``sum_k (-ad xi)^k / (k + 1)!``: no angle functions, no cancellation."""
    def hat(w: np.ndarray) -> np.ndarray:
        return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])

    ad = np.zeros((6, 6))
    ad[:3, :3] = ad[3:, 3:] = hat(xi[3:])
    ad[:3, 3:] = hat(xi[:3])
    term = np.eye(6)
    total = np.eye(6)
    for k in range(1, 40):
        term = term @ (-ad) / (k + 1)
        total = total + term
    return total


def _dexp_inv_cases(model: pin.Model, seed: int, scale: float
                    ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """100 random ``(x, dx, vel, dexp_inv(dx, vel))`` with steps of about ``scale``."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        x, dx = _sample(model, rng, scale)
        vel = rng.normal(size=model.nv)
        out = np.empty(model.nv)
        dexp_inv(dx, vel, out)
        yield x, dx, vel, out


@pytest.mark.parametrize('scale', [1e-6, 1e-4, 1e-3, 0.05, 0.3, 0.6])
def test_dexp_inv_inverts_the_right_jacobian(model: pin.Model, scale: float) -> None:
    """On the base, the inverse of SE(3)'s right Jacobian from its power series; on the
    joints, the identity (dDifference's)."""
    for _, dx, vel, out in _dexp_inv_cases(model, 11, scale):
        base = np.linalg.solve(_right_jacobian(dx[:6]), vel[:6])
        np.testing.assert_allclose(out[:6], base, rtol=0, atol=2e-15 * max(1.0, scale))
        np.testing.assert_array_equal(out[6:], vel[6:])


def test_the_series_jacobian_is_pinocchios_jexp6() -> None:
    """The reference above is the Jacobian Pinocchio means (at an angle where Pinocchio's
    closed forms keep their digits)."""
    xi = np.array([0.3, -0.2, 0.5, 0.4, -0.3, 0.2])
    np.testing.assert_allclose(_right_jacobian(xi), pin.Jexp6(pin.Motion(xi)), rtol=0,
                               atol=1e-15)


@pytest.mark.parametrize('scale', [0.05, 0.3, 0.6, 2.0, 5.0])
def test_dexp_inv_is_pinocchios_ddifference(model: pin.Model, scale: float) -> None:
    """The map the plant's RK4 used before the kernels, turns past pi included (its
    logarithm takes the principal angle). (Below about 0.01 rad Pinocchio's closed forms lose
    digits to cancellation, 6e-11 at 1e-3 rad, which is why the test above checks against
    the power series instead.)"""
    for x, dx, vel, out in _dexp_inv_cases(model, 13, scale):
        J = pin.dDifference(model, x, pin.integrate(model, x, dx), pin.ARG1)
        turn = np.linalg.norm(dx[3:6]) % (2 * np.pi)
        principal = min(turn, 2 * np.pi - turn)
        if principal < 0.05 or principal > np.pi - 0.1:
            continue  # (near a half turn both have their pole; near a full one, see above)
        np.testing.assert_allclose(out, J @ vel, rtol=1e-10, atol=1e-13)


def _sin(t: Fraction) -> Fraction:
    return sum((Fraction((-1) ** k, factorial(2 * k + 1)) * t ** (2 * k + 1)
                for k in range(14)), Fraction(0))


def _cos(t: Fraction) -> Fraction:
    return sum((Fraction((-1) ** k, factorial(2 * k)) * t ** (2 * k) for k in range(14)),
               Fraction(0))


@pytest.mark.parametrize('theta', [Fraction(1, 10 ** 5), Fraction(9, 1000), Fraction(1, 10),
                                   Fraction(249, 1000), Fraction(251, 1000), Fraction(6, 10)])
def test_angle_coefficients_match_exact_arithmetic(theta: Fraction) -> None:
    """The series (below SMALL_ANGLE) and the closed forms (above) against the same functions
    evaluated in exact rationals."""
    s, c, t = _sin(theta), _cos(theta), theta
    t2 = t * t
    exact = [(1 - c) / t2, (t - s) / (t2 * t), 1 / t2 - (1 + c) / (2 * t * s),
             (t2 + 2 * c - 2) / (2 * t2 * t2), (2 * t - 3 * s + t * c) / (2 * t2 * t2 * t),
             _sin(t / 2) / t]
    got = _coefficients(float(theta))
    # Above the switch the closed forms of d and e lose about eps / theta^5 to cancellation.
    tolerance = 1e-15 if theta < SMALL_ANGLE else 1e-11
    for name, value, reference in zip('abcdeh', got, exact, strict=True):
        assert abs(float((Fraction(value) - reference) / reference)) < tolerance, name


def test_integrate_keeps_the_quaternion_hemisphere_of_a_turn_past_pi(model: pin.Model
                                                                       ) -> None:
    """A base rotation of more than pi in one step: the quaternion stays on the side of the
    start's, as Pinocchio's does (the other sign is the same rotation)."""
    rng = np.random.default_rng(17)
    for angle in (3.5, 4.0, 6.0):
        x, dx = _sample(model, rng, 0.1)
        axis = rng.normal(size=3)
        dx[3:6] = angle * axis / np.linalg.norm(axis)
        out = np.empty(model.nq)
        integrate(x, dx, out)
        np.testing.assert_allclose(out, pin.integrate(model, x, dx), rtol=0, atol=1e-14)
