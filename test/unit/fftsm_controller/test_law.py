"""The NFSMS law core (eqs. (7)-(24)) checked against independent computations."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from error_trajectories import error_trajectory, trajectory_parameters

from fftsm_controller.law.control import NfsmsController, regressor
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.surface import (
    NfsmsSurface,
    SwitchCoefficients,
    exponent_switch,
    n_factor,
    switch_polynomial,
    switch_polynomial_slope,
)

N = 7


def random_spd(rng: np.random.Generator, n: int = N) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def random_inputs(rng: np.random.Generator, scale: float = 0.3):
    q_d = rng.normal(size=N)
    q = q_d + scale * rng.normal(size=N)
    qdot_d = rng.normal(size=N)
    qdot = qdot_d + scale * rng.normal(size=N)
    return dict(q=q, qdot=qdot, q_d=q_d, qdot_d=qdot_d, qddot_d=rng.normal(size=N),
                H0=random_spd(rng), C0qdot=rng.normal(size=N))


@pytest.mark.parametrize('beta1', [0.76, 0.8, 15 / 17, 0.95, 0.99])
@pytest.mark.parametrize('delta', [1e-4, 1e-3, 0.05, 0.5])
def test_switch_polynomials_match_the_signed_power_in_value_slope_and_curvature_at_delta(
        beta1: float, delta: float) -> None:
    c = SwitchCoefficients.from_gains(beta1, delta)
    d = delta
    h = delta * 1e-4
    for p, (c1, c2, c3) in ((2 * beta1 - 1, (c.l1, c.l2, c.l3)),
                            (4 * beta1 - 3, (c.g1, c.g2, c.g3))):
        value = switch_polynomial(d, c1, c2, c3)
        slope = switch_polynomial_slope(d, c1, c2, c3)
        # Curvature of the polynomial: central difference of its slope (exact for a quadratic).
        curvature = (switch_polynomial_slope(d + h, c1, c2, c3)
                     - switch_polynomial_slope(d - h, c1, c2, c3)) / (2 * h)
        # The power's slope and curvature, from finite differences of |e|^p itself.
        up, mid, down = (delta + h) ** p, delta ** p, (delta - h) ** p
        power_slope = (up - down) / (2 * h)
        power_curv = (up - 2 * mid + down) / h ** 2
        assert value == pytest.approx(delta ** p, rel=1e-12)
        assert slope == pytest.approx(power_slope, rel=1e-7)
        assert curvature == pytest.approx(power_curv, rel=1e-5)
        # The cubic's slope function is the derivative of the cubic (finite difference).
        fd = switch_polynomial(d + h, c1, c2, c3) - switch_polynomial(d - h, c1, c2, c3)
        assert slope == pytest.approx(fd / (2 * h), rel=1e-6)  # O(c3 h^2) truncation


def test_switch_polynomial_is_odd() -> None:
    c = SwitchCoefficients.from_gains(15 / 17, 1e-3)
    for e in np.linspace(-1e-3, 1e-3, 11):
        assert switch_polynomial(-e, c.l1, c.l2, c.l3) == -switch_polynomial(e, c.l1, c.l2, c.l3)


@pytest.mark.parametrize('regime', ['small', 'large', 'switched'])
def test_analytic_surface_derivatives_agree_with_finite_differences(regime: str) -> None:
    rng = np.random.default_rng(1)
    gains = Gains.paper().replace({'delta': 0.05} if regime == 'switched' else {})
    surface = NfsmsSurface(gains)
    a, w, b = trajectory_parameters(rng, regime, N)
    h = 1e-6
    checked = 0
    for t in np.linspace(0.1, 3.0, 15):
        terms = [surface.evaluate(*error_trajectory(t + k * h, a, w, b)) for k in (-1, 0, 1)]
        if not all(np.array_equal(terms[0].switched, x.switched) for x in terms):
            continue  # a branch change inside the stencil: no derivative to compare
        mid = terms[1]
        for name, dot in (('Sc', mid.Sc_dot), ('Sz', mid.Sz_dot)):
            fd = (getattr(terms[2], name) - getattr(terms[0], name)) / (2 * h)
            np.testing.assert_allclose(dot, fd, rtol=1e-5, atol=1e-9)
        assert mid.N_dot == pytest.approx((terms[2].N - terms[0].N) / (2 * h), rel=1e-5,
                                          abs=1e-12)
        phi = [x.s - error_trajectory(t + k * h, a, w, b)[1]
               for x, k in zip(terms, (-1, 0, 1), strict=True)]
        np.testing.assert_allclose(mid.phi_dot, (phi[2] - phi[0]) / (2 * h), rtol=1e-5,
                                   atol=1e-9)
        checked += 1
    assert checked >= 10
    if regime == 'switched':
        assert mid.switched.any()


def test_exponents_follow_the_norm_of_e1() -> None:
    a, b = 9 / 7, 15 / 17
    assert exponent_switch(2.0, a, b) == pytest.approx((1 + 2 * a, 1 + 2 * a))
    assert exponent_switch(0.5, a, b) == pytest.approx((2 * b - 1, 4 * b - 3))
    assert exponent_switch(1.0, a, b) == pytest.approx((a + b, 2 * b + a - 1))


def test_torque_equals_u_eq_on_the_surface_with_zero_estimates() -> None:
    rng = np.random.default_rng(2)
    law = NfsmsController(Gains.paper())
    x = random_inputs(rng)
    x['q'] = x['q_d'].copy()
    x['qdot'] = x['qdot_d'].copy()
    out = law.step(**x, dt=0.001)
    assert np.all(out.s == 0.0)
    np.testing.assert_array_equal(out.tau, out.u_eq)
    np.testing.assert_allclose(out.u_eq, x['C0qdot'] + x['H0'] @ x['qddot_d'], rtol=1e-14)
    # Off the origin, on the surface (every |e1_i| >= delta so s == s_bar).
    surface = NfsmsSurface(Gains.paper())
    e1 = rng.uniform(0.01, 0.2, N) * rng.choice([-1, 1], N)
    terms = surface.evaluate(e1, np.zeros(N))
    e2 = -(terms.s - 0.0)  # s(e1, 0) = N (k_a Sc + k_b Sz); e2 = -that puts s on 0
    law.reset()
    out = law.step(**{**x, 'q': x['q_d'] + e1, 'qdot': x['qdot_d'] + e2}, dt=0.0)
    s_max = float(np.abs(out.s).max())
    assert s_max < 1e-15
    # Round-off leaves |s| ~ 1e-16; the reaching law is non-Lipschitz (|s|^(4 beta2 - 3)), so
    # the residual torque is bounded by ||H0|| N_s (gamma1 |s|^ps + gamma2 |s|^pw + gamma3 |s|).
    g = Gains.paper()
    ps, pw = exponent_switch(float(np.linalg.norm(e1)), g.alpha2, g.beta2)
    bound = (np.linalg.norm(x['H0'], 2) * (1 + g.ss_m) * math.sqrt(N)
             * (g.gamma1 * s_max ** ps + g.gamma2 * s_max ** pw + g.gamma3 * s_max))
    assert bound < 1e-6
    assert float(np.abs(out.tau - out.u_eq).max()) <= bound


def test_switching_control_opposes_s() -> None:
    rng = np.random.default_rng(3)
    law = NfsmsController(Gains.paper())
    for scale in (1e-4, 1e-2, 0.3, 3.0):
        for _ in range(20):
            x = random_inputs(rng, scale)
            out = law.step(**x, dt=0.0)
            assert float(out.s @ np.linalg.solve(x['H0'], out.u_sw)) < 0.0


def test_adaptive_state_matches_the_closed_form_for_constant_inputs() -> None:
    rng = np.random.default_rng(4)
    gains = Gains.paper()
    law = NfsmsController(gains, c_hat0=np.array([0.5, 0.0, 2.0]))
    x = random_inputs(rng)
    dt, steps = 1e-3, 2000
    for _ in range(steps):
        out = law.step(**x, dt=dt)
    t = dt * steps
    eta, ups = np.array(gains.eta), np.array(gains.upsilon)
    a = eta * out.Theta * float(out.s @ out.s) / (2 * gains.eps_n ** 2)
    r = eta * ups
    closed = a / r + (np.array([0.5, 0.0, 2.0]) - a / r) * np.exp(-r * t)
    np.testing.assert_allclose(law.c_hat, closed, rtol=1e-10)


def test_the_adaptive_step_is_forward_euler_to_first_order() -> None:
    """The controller's own update of c_hat over a tiny dt is eq. (24)'s Euler step."""
    rng = np.random.default_rng(3)
    gains = Gains.paper()
    c0 = np.array([0.1, 0.2, 0.3])
    law = NfsmsController(gains, c_hat0=c0)
    dt = 1e-7
    out = law.step(**random_inputs(rng), dt=dt)
    s2 = float(out.s @ out.s)
    euler = c0 + dt * np.array(gains.eta) * (out.Theta * s2 / (2 * gains.eps_n ** 2)
                                             - np.array(gains.upsilon) * c0)
    np.testing.assert_allclose(law.c_hat, euler, rtol=1e-9)


def test_zero_dt_adapts_nothing_and_repeats_the_command() -> None:
    rng = np.random.default_rng(5)
    law = NfsmsController(Gains.paper(), c_hat0=np.array([1.0, 2.0, 3.0]))
    x = random_inputs(rng)
    first = law.step(**x, dt=0.0)
    second = law.step(**x, dt=0.0)
    np.testing.assert_array_equal(law.c_hat, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(first.tau, second.tau)
    third = law.step(**x, dt=0.01)
    assert not np.array_equal(third.c_hat, first.c_hat)


@pytest.mark.parametrize('bad', [
    dict(dt=-1e-3, match='dt must be finite and >= 0'),
    dict(dt=math.nan, match='dt must be finite'),
    dict(q=np.full(N, np.nan), match='q must be finite'),
    dict(qdot=np.array([0.0] * 6 + [np.inf]), match='qdot must be finite'),
    dict(H0=np.full((N, N), np.nan), match='H0 must be finite'),
    dict(q=np.zeros(6), match=r'q must have shape \(7,\)'),
    dict(H0=np.eye(6), match=r'H0 must have shape \(7, 7\)'),
])
def test_bad_input_raises_and_leaves_the_adaptive_state_untouched(bad: dict) -> None:
    rng = np.random.default_rng(6)
    law = NfsmsController(Gains.paper())
    x = random_inputs(rng)
    law.step(**x, dt=0.01)
    before = law.c_hat
    match = bad.pop('match')
    dt = bad.pop('dt', 0.01)
    with pytest.raises(LawError, match=match):
        law.step(**{**x, **bad}, dt=dt)
    np.testing.assert_array_equal(law.c_hat, before)


def test_zero_error_gives_a_finite_torque_and_zero_surface_rate() -> None:
    law = NfsmsController(Gains.paper())
    q = np.linspace(0.1, 0.7, N)
    out = law.step(q=q, qdot=np.zeros(N), q_d=q, qdot_d=np.zeros(N), qddot_d=np.zeros(N),
                   H0=np.eye(N), C0qdot=np.zeros(N), dt=0.001)
    np.testing.assert_array_equal(out.tau, np.zeros(N))
    terms = NfsmsSurface(Gains.paper()).evaluate(np.zeros(N), np.zeros(N))
    assert terms.N_dot == 0.0 and terms.N == 1.0
    np.testing.assert_array_equal(terms.phi_dot, np.zeros(N))


def test_an_element_exactly_at_delta_is_on_the_power_branch_and_continuous() -> None:
    gains = Gains.paper()
    surface = NfsmsSurface(gains)
    e1 = np.full(N, 0.2)
    e1[0] = gains.delta
    e2 = np.full(N, 0.1)
    at = surface.evaluate(e1, e2)
    assert not at.switched[0]
    below = surface.evaluate(np.where(np.arange(N) == 0, gains.delta * (1 - 1e-12), e1), e2)
    assert below.switched[0]
    np.testing.assert_allclose(at.s, below.s, rtol=1e-9)
    np.testing.assert_allclose(at.phi_dot, below.phi_dot, rtol=1e-7)


def test_n_factor_is_one_at_zero_and_bounded_by_one_plus_m() -> None:
    assert n_factor(0.0, 0.5, 0.5, 1.0) == 1.0
    assert n_factor(1e12, 0.5, 0.5, 1.0) == pytest.approx(1.5, rel=1e-9)


def test_regressor_is_the_assumption_1_form() -> None:
    np.testing.assert_allclose(regressor(np.array([3.0, 4.0]), np.array([1.0, 1.0])),
                               [1.0, 25.0, 4.0])


def test_law_core_imports_neither_rclpy_nor_pinocchio() -> None:
    code = ('import sys, fftsm_controller.law.control, fftsm_controller.law.gains, '
            'fftsm_controller.law.surface\n'
            'import importlib, pkgutil, fftsm_controller.law as law\n'
            'for m in pkgutil.iter_modules(law.__path__):\n'
            '    importlib.import_module("fftsm_controller.law." + m.name)\n'
            'bad = [m for m in ("rclpy", "pinocchio") if m in sys.modules]\n'
            'assert not bad, bad\n')
    subprocess.run([sys.executable, '-c', code], check=True)


@pytest.mark.parametrize('c_hat0', [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [[1.0, 2.0, 3.0]],
                                    [0.0, math.nan, 0.0]])
def test_an_initial_estimate_that_is_not_3_finite_numbers_is_refused(c_hat0: list) -> None:
    with pytest.raises(LawError, match='c_hat0 must be 3 finite numbers'):
        NfsmsController(Gains.paper(), c_hat0=np.array(c_hat0))
    law = NfsmsController(Gains.paper())
    with pytest.raises(LawError, match='c_hat0 must be 3 finite numbers'):
        law.reset(np.array(c_hat0))


def test_a_sequence_of_the_wrong_length_is_refused_as_an_array_is() -> None:
    """The shape check also covers inputs that are not arrays (its slower path)."""
    x = random_inputs(np.random.default_rng(12))
    law = NfsmsController(Gains.paper())
    with pytest.raises(LawError, match=r'qdot must have shape \(7,\), got \(6,\)'):
        law.step(**{**x, 'qdot': x['qdot'][:6].tolist()}, dt=0.0)


def test_one_joint_is_a_law_and_the_error_names_the_state() -> None:
    law = NfsmsController(Gains.paper(), n_joints=1)
    one = np.array([0.2])
    out = law.step(one, one, np.zeros(1), np.zeros(1), np.zeros(1), np.eye(1), np.zeros(1),
                   1e-3)
    assert out.tau.shape == (1,) and np.isfinite(out.tau).all()
    broken = NfsmsController(Gains.paper().replace({'eps_n': 1e-200}), n_joints=1)
    q, q_d = np.array([0.75]), np.array([0.25])
    with np.errstate(divide='ignore'), pytest.raises(LawError, match='cannot be evaluated'
                                                     ) as err:
        broken.step(q, one, q_d, np.zeros(1), np.zeros(1), np.eye(1), np.zeros(1), 1e-3)
    assert f'got e1={q - q_d!r}' in str(err.value)


def test_the_surface_keeps_its_gains_and_its_constants_read_only() -> None:
    from fftsm_controller.law.surface import scalar_array

    gains = Gains.paper()
    assert NfsmsSurface(gains).gains is gains
    constant = scalar_array(0.8)
    assert float(constant) == 0.8 and not constant.flags.writeable


@pytest.mark.parametrize(('name', 'shape'), [('q', (8,)), ('q', (7, 1)), ('qddot_d', (9,)),
                                             ('H0', (8, 8)), ('H0', (7, 8))])
def test_inputs_longer_or_of_another_rank_are_refused_too(name: str, shape: tuple) -> None:
    x = random_inputs(np.random.default_rng(13))
    law = NfsmsController(Gains.paper())
    with pytest.raises(LawError, match=rf'{name} must have shape'):
        law.step(**{**x, name: np.ones(shape)}, dt=0.0)


def test_only_a_torque_that_is_not_finite_is_refused() -> None:
    from fftsm_controller.law.step_checks import check_torque

    e = np.zeros(N)
    with pytest.raises(LawError, match='non-finite torque'):
        check_torque(np.array([0.0] * 6 + [np.inf]), e, e)
    with pytest.raises(LawError, match='non-finite torque'):
        check_torque(np.full(N, np.nan), e, e)
    with np.errstate(over='ignore'):
        check_torque(np.full(N, 1e200), e, e)  # finite, though its squares overflow


def test_an_element_inside_delta_with_s_bar_zero_stays_on_the_power_branch() -> None:
    """Eqs. (8)-(9): the polynomial replaces sig^p only where s_bar_i != 0."""
    gains = Gains.paper()
    surface = NfsmsSurface(gains)
    e1 = np.full(N, 0.5 * gains.delta)
    e1[3] = -0.3 * gains.delta
    probe = surface.evaluate(e1, np.zeros(N))
    # e2_2 chosen so that s_bar_2 is exactly 0 (the same float operations as the surface).
    pc, pz = exponent_switch(float(np.linalg.norm(e1)), gains.alpha1, gains.beta1)
    phi_bar = gains.k_a * (np.abs(e1) ** pc * np.sign(e1)) + gains.k_b * (
        np.abs(e1) ** pz * np.sign(e1))
    e2 = np.zeros(N)
    e2[2] = -(probe.N * phi_bar)[2]
    terms = surface.evaluate(e1, e2)
    assert terms.s_bar[2] == 0.0
    assert terms.switched.tolist() == [True, True, False, True, True, True, True]
    assert terms.Sc[2] == abs(e1[2]) ** pc and terms.Sz[2] == abs(e1[2]) ** pz
    assert terms.Sc[0] != abs(e1[0]) ** pc  # the polynomial elsewhere inside delta


@pytest.mark.parametrize('name', ['q', 'qdot', 'q_d', 'qdot_d', 'qddot_d', 'H0', 'C0qdot'])
@pytest.mark.parametrize('bad', [math.inf, -math.inf, math.nan])
@pytest.mark.parametrize('where', [0, -1])
def test_one_non_finite_entry_of_any_input_is_refused_by_name(name: str, bad: float,
                                                              where: int) -> None:
    """Whatever the other inputs' sizes (here all below 1, so that no product or power of
    the finite ones could hide it), a single inf or nan is named, not computed with."""
    rng = np.random.default_rng(9)
    law = NfsmsController(Gains.paper())
    x = {k: rng.uniform(-0.5, 0.5, N) for k in ('q', 'qdot', 'q_d', 'qdot_d', 'qddot_d',
                                                 'C0qdot')}
    x['H0'] = np.eye(N) * 0.5
    x[name] = x[name].copy()
    x[name].reshape(-1)[where] = bad
    before = law.c_hat
    with pytest.raises(LawError, match=f'^{name} must be finite'):
        law.step(**x, dt=0.01)
    np.testing.assert_array_equal(law.c_hat, before)


@pytest.mark.parametrize('m', [0, 1, 2])
def test_an_adaptive_denominator_that_underflows_to_zero_is_a_law_error(m: int) -> None:
    """2 eps_N^2 upsilon_m of eq. (24) is 0 for an admissible upsilon_m = 5e-324."""
    upsilon = [0.01, 0.01, 0.01]
    upsilon[m] = 5e-324
    law = NfsmsController(Gains.paper().replace({'upsilon': upsilon}), N)
    z = np.zeros(N)
    with pytest.raises(LawError, match='cannot be evaluated with these gains'):
        law.step(np.full(N, 0.1), z, z, z, z, np.eye(N), z, 1e-3)
    NfsmsController(Gains.paper().replace({'upsilon': upsilon}), N, adaptive=False).step(
        np.full(N, 0.1), z, z, z, z, np.eye(N), z, 1e-3)  # without the adaptive term: fine


def test_the_regressor_is_one_the_squared_norm_of_q_and_the_fourth_power_of_qdot() -> None:
    from fftsm_controller.law.control import regressor

    q, qdot = np.array([0.3, -1.2, 2.0]), np.array([0.5, 0.25, -1.5])
    np.testing.assert_allclose(regressor(q, qdot),
                               [1.0, 0.09 + 1.44 + 4.0, (0.25 + 0.0625 + 2.25) ** 2],
                               rtol=1e-15)


def test_without_adaptation_u_ad_is_zero_and_the_estimates_stay() -> None:
    rng = np.random.default_rng(12)
    law = NfsmsController(Gains.paper(), c_hat0=np.array([0.5, 0.2, 0.1]), adaptive=False)
    x = random_inputs(rng)
    out = law.step(**x, dt=0.01)
    np.testing.assert_array_equal(out.u_ad, np.zeros(N))
    np.testing.assert_array_equal(out.tau, out.u_eq + out.u_sw)
    np.testing.assert_array_equal(out.c_hat, [0.5, 0.2, 0.1])
    np.testing.assert_array_equal(law.c_hat, [0.5, 0.2, 0.1])


def test_the_estimates_are_three_numbers_from_the_start() -> None:
    law = NfsmsController(Gains.paper())
    np.testing.assert_array_equal(law.c_hat, np.zeros(3))
    law.reset()
    assert law.c_hat.shape == (3,)
