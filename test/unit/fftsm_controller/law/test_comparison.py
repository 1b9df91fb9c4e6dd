"""The comparison laws (issue 4) checked against closed forms and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from error_trajectories import error_trajectory, trajectory_parameters

from fftsm_controller.law.baselines import (
    ComputedTorquePdController,
    ComputedTorquePdGains,
    LinearBoundaryLayerController,
    LinearBoundaryLayerGains,
)
from fftsm_controller.law.comparison import COMPARISON_LAWS
from fftsm_controller.law.comparison_surfaces import (
    PowerSumSurface,
    PowerTerm,
    cao_surface,
    classic_fixed_time_surface,
    ni_surface,
)
from fftsm_controller.law.control import NfsmsController
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.plugins import make_comparison_law
from fftsm_controller.law.surface import SwitchCoefficients, switch_coefficients

N = 7
SURFACES = {'classic_fixed_time': classic_fixed_time_surface, 'ni': ni_surface,
            'cao': cao_surface}


def random_spd(rng: np.random.Generator, n: int = N) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def random_inputs(rng: np.random.Generator, scale: float) -> dict[str, np.ndarray]:
    q_d = rng.normal(size=N)
    qdot_d = rng.normal(size=N)
    return dict(q=q_d + scale * rng.normal(size=N), qdot=qdot_d + scale * rng.normal(size=N),
                q_d=q_d, qdot_d=qdot_d, qddot_d=rng.normal(size=N), H0=random_spd(rng),
                C0qdot=rng.normal(size=N))


# -- the switch polynomial -----------------------------------------------------------------------

@pytest.mark.parametrize('beta1', [0.76, 0.8, 15 / 17, 0.95, 0.99])
@pytest.mark.parametrize('delta', [1e-4, 1e-3, 0.05, 0.5])
def test_switch_coefficients_reproduce_the_papers_l_and_g_coefficients(
        beta1: float, delta: float) -> None:
    paper = SwitchCoefficients.from_gains(beta1, delta)
    l_coeffs = switch_coefficients(2 * beta1 - 1, delta)
    g_coeffs = switch_coefficients(4 * beta1 - 3, delta)
    np.testing.assert_allclose(l_coeffs, (paper.l1, paper.l2, paper.l3), rtol=1e-13, atol=0)
    np.testing.assert_allclose(g_coeffs, (paper.g1, paper.g2, paper.g3), rtol=1e-13, atol=0)


@pytest.mark.parametrize('p', [0.2, 13 / 17, 9 / 17, 0.99, 1.0, 11 / 7, 25 / 7])
@pytest.mark.parametrize('delta', [1e-3, 0.1, 0.9])
def test_switch_cubic_matches_value_slope_and_curvature_of_the_power_at_delta(
        p: float, delta: float) -> None:
    c1, c2, c3 = switch_coefficients(p, delta)
    d = delta
    assert c1 * d + c2 * d ** 2 + c3 * d ** 3 == pytest.approx(d ** p, rel=1e-12)
    assert c1 + 2 * c2 * d + 3 * c3 * d ** 2 == pytest.approx(p * d ** (p - 1), rel=1e-12)
    assert 2 * c2 + 6 * c3 * d == pytest.approx(p * (p - 1) * d ** (p - 2), rel=1e-10,
                                                abs=1e-12 * abs(c2))


def test_switch_of_the_linear_term_is_the_identity() -> None:
    assert switch_coefficients(1.0, 0.01) == (1.0, 0.0, 0.0)


# -- the comparison surfaces ---------------------------------------------------------------------

def test_classic_surface_has_exponents_2_alpha1_minus_1_and_2_beta1_minus_1() -> None:
    g = Gains.paper()
    surface = classic_fixed_time_surface(g)
    e1 = np.array([0.5, -0.5, 2.0, -2.0, 0.2, 1.0, -0.01])
    e2 = np.linspace(-0.3, 0.3, N)
    a, b = 2 * g.alpha1 - 1, 2 * g.beta1 - 1
    assert (a, b) == pytest.approx((11 / 7, 13 / 17))
    expected = e2 + g.k_a * np.abs(e1) ** a * np.sign(e1) + g.k_b * np.abs(e1) ** b * np.sign(e1)
    np.testing.assert_allclose(surface.evaluate(e1, e2).s, expected, rtol=1e-14)


def test_ni_and_cao_agree_below_one_radian_and_differ_above() -> None:
    g = Gains.paper()
    ni, cao = ni_surface(g), cao_surface(g)
    e2 = np.full(N, 0.1)
    small = np.array([-0.9, -0.5, -0.1, 0.3, 0.5, 0.7, 0.9])
    np.testing.assert_array_equal(ni.evaluate(small, e2).s, cao.evaluate(small, e2).s)
    # Below 1 rad both are e2 + k_a e1 + k_b sig^(2 beta1 - 1)(e1).
    b = 2 * g.beta1 - 1
    np.testing.assert_allclose(ni.evaluate(small, e2).s,
                               e2 + g.k_a * small + g.k_b * np.abs(small) ** b * np.sign(small),
                               rtol=1e-14)
    large = small.copy()
    large[0] = -1.5
    s_ni, s_cao = ni.evaluate(large, e2).s, cao.evaluate(large, e2).s
    assert s_ni[0] == pytest.approx(0.1 - g.k_a * 1.5 ** (2 * g.alpha1 - 1) - g.k_b * 1.5 ** b)
    assert s_cao[0] == pytest.approx(0.1 - g.k_a * 1.5 ** (1 + 2 * g.alpha1) - g.k_b * 1.5 ** b)
    np.testing.assert_array_equal(s_ni[1:], s_cao[1:])  # the switch is element-wise


@pytest.mark.parametrize('name', sorted(SURFACES))
@pytest.mark.parametrize('regime', ['small', 'large', 'switched'])
def test_surface_rate_phi_dot_agrees_with_finite_differences(name: str, regime: str) -> None:
    rng = np.random.default_rng(11)
    gains = Gains.paper().replace({'delta': 0.05} if regime == 'switched' else {})
    surface = SURFACES[name](gains)
    a, w, b = trajectory_parameters(rng, regime, N)
    h = 1e-6
    checked = 0
    for t in np.linspace(0.1, 3.0, 15):
        points = [error_trajectory(t + k * h, a, w, b) for k in (-1, 0, 1)]
        terms = [surface.evaluate(e1, e2) for e1, e2 in points]
        sides = [np.sign(np.abs(e1) - 1.0) for e1, _ in points]
        if not all(np.array_equal(terms[0].switched, x.switched) for x in terms) or \
                not all(np.array_equal(sides[0], x) for x in sides):
            continue  # a branch change inside the stencil: no derivative to compare
        phi = [x.s - e2 for x, (_, e2) in zip(terms, points, strict=True)]
        np.testing.assert_allclose(terms[1].phi_dot, (phi[2] - phi[0]) / (2 * h), rtol=1e-5,
                                   atol=1e-9)
        checked += 1
    assert checked >= 10
    if regime == 'switched':
        assert terms[1].switched.any()
    if regime == 'large':
        assert (np.abs(points[1][0]) > 1.0).any()


@pytest.mark.parametrize('name', sorted(SURFACES))
def test_surface_is_continuous_across_delta_and_finite_at_zero_error(name: str) -> None:
    gains = Gains.paper()
    surface = SURFACES[name](gains)
    e1 = np.full(N, 0.2)
    e2 = np.full(N, 0.1)
    e1[0] = gains.delta
    at = surface.evaluate(e1, e2)
    below = surface.evaluate(np.where(np.arange(N) == 0, gains.delta * (1 - 1e-12), e1), e2)
    assert not at.switched[0] and below.switched[0]
    # |e1_i| = delta stays on the power branch when another joint is inside the region too
    # (above, no joint was, so the region was never entered)
    e1[1] = 0.5 * gains.delta
    both = surface.evaluate(e1, e2)
    assert not both.switched[0] and both.switched[1]
    np.testing.assert_allclose(at.s, below.s, rtol=1e-9)
    np.testing.assert_allclose(at.phi_dot, below.phi_dot, rtol=1e-7)
    zero = surface.evaluate(np.zeros(N), np.zeros(N))
    np.testing.assert_array_equal(zero.s, np.zeros(N))
    np.testing.assert_array_equal(zero.phi_dot, np.zeros(N))


def test_power_sum_surface_rejects_bad_terms() -> None:
    with pytest.raises(LawError, match='at least one term'):
        PowerSumSurface((), 0.01, 'x')
    with pytest.raises(LawError, match=r'delta must satisfy 0 < delta < 1'):
        PowerSumSurface((PowerTerm(1.0, 1.0, 1.0),), 0.0, 'x')
    with pytest.raises(LawError, match='must be finite and > 0'):
        PowerSumSurface((PowerTerm(1.0, -1.0, 0.5),), 0.01, 'x')


# -- every law ---------------------------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(COMPARISON_LAWS))
def test_every_law_gives_finite_torques_on_random_states(name: str) -> None:
    rng = np.random.default_rng(12)
    law = make_comparison_law(name, Gains.paper(), N, {})
    for scale in (0.0, 1e-5, 1e-3, 0.05, 0.5, 3.0):
        for _ in range(15):
            x = random_inputs(rng, scale)
            if rng.uniform() < 0.3:  # some elements exactly on the reference
                k = rng.integers(N)
                x['q'][k], x['qdot'][k] = x['q_d'][k], x['qdot_d'][k]
            out = law.step(**x, dt=1e-3)
            for part in out:
                assert np.isfinite(part).all()
            assert out.tau.shape == (N,) and out.c_hat.shape == (3,)
            np.testing.assert_allclose(out.tau, out.u_eq + out.u_sw + out.u_ad, rtol=1e-12,
                                       atol=1e-9)
    law.reset()


@pytest.mark.parametrize('name', sorted(COMPARISON_LAWS))
@pytest.mark.parametrize('bad', [
    dict(dt=-1e-3, match='dt must be finite and >= 0'),
    dict(q=np.full(N, np.nan), match='q must be finite'),
    dict(H0=np.eye(6), match=r'H0 must have shape \(7, 7\)'),
])
def test_every_law_rejects_bad_input(name: str, bad: dict) -> None:
    x = random_inputs(np.random.default_rng(13), 0.1)
    bad = dict(bad)  # the parameter is shared by every law
    match = bad.pop('match')
    dt = bad.pop('dt', 1e-3)
    with pytest.raises(LawError, match=match):
        make_comparison_law(name, Gains.paper(), N).step(**{**x, **bad}, dt=dt)


def test_the_proposed_law_without_adaptation_has_zero_u_ad_and_constant_estimates() -> None:
    rng = np.random.default_rng(14)
    c_hat0 = np.array([0.3, 0.2, 0.1])
    law = NfsmsController(Gains.paper(), N, c_hat0, adaptive=False)
    adaptive = NfsmsController(Gains.paper(), N)
    for _ in range(50):
        x = random_inputs(rng, 0.2)
        out = law.step(**x, dt=1e-3)
        np.testing.assert_array_equal(out.u_ad, np.zeros(N))
        np.testing.assert_array_equal(out.c_hat, c_hat0)
        np.testing.assert_array_equal(out.tau, out.u_eq + out.u_sw)
        ref = adaptive.step(**x, dt=0.0)  # same surface and reaching law
        np.testing.assert_array_equal(out.u_eq, ref.u_eq)
        np.testing.assert_array_equal(out.u_sw, ref.u_sw)
    np.testing.assert_array_equal(law.c_hat, c_hat0)
    by_name = make_comparison_law('nfsms_no_adaptive', Gains.paper(), N)
    assert isinstance(by_name, NfsmsController) and not by_name.adaptive


@pytest.mark.parametrize('name', sorted(SURFACES))
def test_surface_laws_use_the_papers_reaching_and_adaptive_laws(name: str) -> None:
    """On the origin (s = 0, phi_dot = 0) every surface law gives C0qdot + H0 qddot_d, and its
    adaptive estimates follow eq. (24) from the same s as the proposed law would."""
    rng = np.random.default_rng(15)
    law = make_comparison_law(name, Gains.paper(), N)
    x = random_inputs(rng, 0.0)
    out = law.step(**x, dt=1e-3)
    np.testing.assert_allclose(out.tau, x['C0qdot'] + x['H0'] @ x['qddot_d'], rtol=1e-13)
    x = random_inputs(rng, 0.3)
    out = law.step(**x, dt=0.5)
    assert (out.c_hat > 0.0).all()  # adaptation driven by ||s||^2 > 0
    assert float(out.s @ np.linalg.solve(x['H0'], out.u_sw + out.u_ad)) < 0.0
    fixed = make_comparison_law(name, Gains.paper(), N, {'adaptive': False})
    np.testing.assert_array_equal(fixed.step(**x, dt=0.5).u_ad, np.zeros(N))


def test_linear_boundary_layer_saturates_outside_the_layer_and_is_linear_inside() -> None:
    rng = np.random.default_rng(16)
    gains = LinearBoundaryLayerGains(lam=8.0, K=5.0, phi=0.02)
    law = LinearBoundaryLayerController(gains, N)
    x = random_inputs(rng, 0.0)
    e1 = np.array([0.5, -0.5, 1e-4, -1e-4, 0.0, 2e-3, -2e-3])
    e2 = np.zeros(N)
    out = law.step(**{**x, 'q': x['q_d'] + e1, 'qdot': x['qdot_d'] + e2}, dt=1e-3)
    s = e2 + gains.lam * e1
    np.testing.assert_allclose(out.s, s, rtol=1e-12, atol=1e-15)
    inside = np.abs(s) < gains.phi
    assert inside.any() and (~inside).any()
    sat = np.where(inside, s / gains.phi, np.sign(s))
    np.testing.assert_allclose(out.u_sw, -x['H0'] @ (gains.K * sat), rtol=1e-12, atol=1e-12)
    # Saturated: the switching term no longer grows with s.
    far = law.step(**{**x, 'q': x['q_d'] + 10 * np.abs(e1) + 1.0}, dt=1e-3)
    np.testing.assert_allclose(far.u_sw, -x['H0'] @ np.full(N, gains.K), rtol=1e-12)
    np.testing.assert_allclose(
        far.u_eq, x['C0qdot'] + x['H0'] @ (x['qddot_d'] - gains.lam * np.zeros(N)), rtol=1e-12)
    np.testing.assert_array_equal(far.u_ad, np.zeros(N))


def test_computed_torque_pd_gives_the_linear_error_dynamics_on_the_nominal_model() -> None:
    rng = np.random.default_rng(17)
    gains = ComputedTorquePdGains().replace({'omega': 10.0})
    assert (gains.kp, gains.kd) == (100.0, 20.0)
    law = ComputedTorquePdController(gains, N)
    for _ in range(20):
        x = random_inputs(rng, 0.2)
        out = law.step(**x, dt=1e-3)
        qddot = np.linalg.solve(x['H0'], out.tau - x['C0qdot'])
        e1, e2 = x['q'] - x['q_d'], x['qdot'] - x['qdot_d']
        np.testing.assert_allclose(qddot - x['qddot_d'], -gains.kd * e2 - gains.kp * e1,
                                   rtol=1e-9, atol=1e-9)


def test_computed_torque_pd_closed_loop_follows_the_critically_damped_solution() -> None:
    """Nominal plant qddot = H0^-1 (tau - C0qdot) with state-dependent H0, C0qdot, stepped
    with the torque held over dt = 0.1 ms for 0.3 s: the error is
    e(t) = (e0 + (v0 + w e0) t) e^(-w t)."""
    omega = 10.0
    law = make_comparison_law('computed_torque_pd', Gains.paper(), N, {'omega': omega})
    rng = np.random.default_rng(18)
    base = random_spd(rng)

    def inertia(q: np.ndarray) -> np.ndarray:
        return base + np.diag(1.0 + 0.5 * np.sin(q))

    def coriolis(q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        return 0.3 * np.cos(q) * qdot * np.abs(qdot)

    def reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = np.linspace(0.5, 1.1, N)
        return 0.3 * np.sin(w * t), 0.3 * w * np.cos(w * t), -0.3 * w ** 2 * np.sin(w * t)

    e0, v0 = rng.uniform(-0.1, 0.1, N), rng.uniform(-0.2, 0.2, N)
    q_d, qdot_d, _ = reference(0.0)
    q, qdot = q_d + e0, qdot_d + v0
    dt, steps = 1e-4, 3000
    for k in range(steps):
        t = k * dt
        q_d, qdot_d, qddot_d = reference(t)
        H, C = inertia(q), coriolis(q, qdot)
        tau = law.step(q, qdot, q_d, qdot_d, qddot_d, H, C, dt).tau
        a = np.linalg.solve(H, tau - C)
        q, qdot = q + qdot * dt + 0.5 * a * dt ** 2, qdot + a * dt
    t = steps * dt
    q_d, qdot_d, _ = reference(t)
    decay = math.exp(-omega * t)
    expected_e1 = (e0 + (v0 + omega * e0) * t) * decay
    expected_e2 = (v0 - omega * (v0 + omega * e0) * t) * decay
    # Holding the torque over dt perturbs the continuous solution by O(omega dt) = 1e-3 of it.
    scale = float(np.abs(e0).max() + np.abs(v0).max() / omega)
    np.testing.assert_allclose(q - q_d, expected_e1, rtol=0, atol=3e-4 * scale)
    np.testing.assert_allclose(qdot - qdot_d, expected_e2, rtol=0, atol=2e-3 * scale)
    assert np.abs(expected_e1).max() > 100 * 3e-4 * scale  # the check is not vacuous


# -- by name -----------------------------------------------------------------------------------

def test_make_comparison_law_builds_every_name_and_applies_options() -> None:
    assert sorted(COMPARISON_LAWS) == sorted([
        'nfsms_no_adaptive', 'classic_fixed_time', 'ni', 'cao', 'linear_boundary_layer',
        'computed_torque_pd'])
    for name in COMPARISON_LAWS:
        law = make_comparison_law(name, Gains.paper(), N, {})
        assert law.n == N
    bl = make_comparison_law('linear_boundary_layer', Gains.paper(), N, {'lam': 5.0})
    assert bl.gains == LinearBoundaryLayerGains(lam=5.0)
    pd = make_comparison_law('computed_torque_pd', Gains.paper(), N, {'kp': 49, 'kd': 14})
    assert pd.gains == ComputedTorquePdGains(kp=49.0, kd=14.0)


def test_unknown_law_names_are_rejected_with_the_known_ones() -> None:
    with pytest.raises(LawError, match=r"unknown control law 'pid'; known: nfsms, "
                                       r'nfsms_no_adaptive, .*computed_torque_pd'):
        make_comparison_law('pid', Gains.paper(), N, {})


@pytest.mark.parametrize('name, options, match', [
    ('linear_boundary_layer', {'lambda': 5.0},
     r"unknown option\(s\) \['lambda'\]; accepted: lam, K, phi"),
    ('linear_boundary_layer', {'phi': 0.0}, r'option phi=0.0 must be a finite number > 0'),
    ('linear_boundary_layer', {'K': 'big'}, r"option K='big' must be a finite number > 0"),
    ('linear_boundary_layer', {'lam': True}, r'option lam=True must be a finite number'),
    ('computed_torque_pd', {'omega': 10.0, 'kp': 1.0}, r'give omega=10.0 or kp/kd, not both'),
    ('computed_torque_pd', {'kd': math.inf}, r'option kd=inf must be a finite number > 0'),
    ('nfsms_no_adaptive', {'adaptive': True}, r"unknown option\(s\) \['adaptive'\]; "
                                              r'accepted: none'),
    ('ni', {'adaptive': 1}, r'option adaptive=1 must be true or false'),
    ('cao', [('adaptive', True)], r'options must be a mapping'),
])
def test_bad_options_are_rejected_with_the_law_the_option_and_the_reason(
        name: str, options: object, match: str) -> None:
    with pytest.raises(LawError, match=f'^{name}: {match}'):
        make_comparison_law(name, Gains.paper(), N, options)  # type: ignore[arg-type]


def test_gains_assignment_is_checked_and_takes_effect_at_the_next_step() -> None:
    rng = np.random.default_rng(19)
    x = random_inputs(rng, 0.2)
    law = make_comparison_law('ni', Gains.paper(), N)
    before = law.step(**x, dt=0.0)
    law.gains = Gains.paper().replace({'k_a': 2.0})
    after = law.step(**x, dt=0.0)
    assert not np.array_equal(before.s, after.s)
    pd = make_comparison_law('computed_torque_pd', Gains.paper(), N)
    with pytest.raises(LawError, match='ComputedTorquePdGains record'):
        pd.gains = Gains.paper()  # type: ignore[assignment]
