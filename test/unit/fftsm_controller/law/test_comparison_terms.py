"""The comparison laws term by term against a second computation written from their docstrings
and docs/comparison.md: plain scalar Python per element, no helper shared with the production
code (as test_law_terms.py does for the proposed law). Seeded random states with elements
above, at and below 1 rad, inside delta, at zero, and with ``s_bar_i = 0`` inside delta; to
1e-12 relative. A broken term of a comparison law must fail here."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from fftsm_controller.law.baselines import (
    ComputedTorquePdController,
    ComputedTorquePdGains,
    LinearBoundaryLayerController,
    LinearBoundaryLayerGains,
)
from fftsm_controller.law.comparison_surfaces import (
    PowerSumSurface,
    PowerTerm,
    cao_surface,
    classic_fixed_time_surface,
    ni_surface,
)
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains, make_gains

RTOL = 1e-12


def sgn(x: float) -> float:
    return 1.0 if x > 0 else -1.0 if x < 0 else 0.0


def cubic(p: float, delta: float) -> tuple[float, float, float]:
    """The odd cubic c1 e + c2 e|e| + c3 e^3 that meets |e|^p at delta in value, slope and
    curvature: solved here from those three conditions (a 3x3 linear system)."""
    d = delta
    a = np.array([[d, d * d, d ** 3], [1.0, 2 * d, 3 * d * d], [0.0, 2.0, 6 * d]])
    b = np.array([d ** p, p * d ** (p - 1), p * (p - 1) * d ** (p - 2)])
    c1, c2, c3 = np.linalg.solve(a, b)
    return float(c1), float(c2), float(c3)


def exponent(term: tuple[float, float, float], a: float) -> float:
    _, p_large, p_small = term
    return p_large if a > 1.0 else p_small if a < 1.0 else 0.5 * (p_large + p_small)


def power_sum_reference(terms: list[tuple[float, float, float]], delta: float,
                        e1: list[float], e2: list[float]) -> dict[str, list]:
    """s, s_bar, phi_dot, switched of s = e2 + sum_j k_j sig^{p_j}(e1), element by element."""
    out: dict[str, list] = {'s': [], 's_bar': [], 'phi_dot': [], 'switched': []}
    for x, v in zip(e1, e2, strict=True):
        a = abs(x)
        phi_bar = 0.0
        for term in terms:
            phi_bar += term[0] * a ** exponent(term, a) * sgn(x)
        s_bar = v + phi_bar
        # (s_bar = 0 up to rounding: this sum and numpy's powers may differ in the last bit)
        on_surface = abs(s_bar) <= 1e-14 * (abs(v) + abs(phi_bar))
        switched = a < delta and not on_surface and any(t[2] < 1.0 for t in terms)
        phi, rate = 0.0, 0.0
        for term in terms:
            k, _, p_small = term
            p = exponent(term, a)
            if switched and p_small < 1.0:
                c1, c2, c3 = cubic(p_small, delta)
                phi += k * (c1 * x + c2 * x * a + c3 * x ** 3)
                rate += k * (c1 + 2 * c2 * a + 3 * c3 * a * a)
            else:
                phi += k * a ** p * sgn(x)
                rate += k * (p * a ** (p - 1) if a > 0 or p >= 1 else 0.0)
        out['s'].append(v + phi)
        out['s_bar'].append(s_bar)
        out['phi_dot'].append(rate * v)
        out['switched'].append(switched)
    return out


def random_errors(rng: random.Random, surface: PowerSumSurface, delta: float,
                  n: int = 7) -> tuple[list[float], list[float]]:
    """Elements from every regime; one at zero (with e2 = 0) and one with s_bar = 0 inside
    delta, at random places (its e2 is minus the surface's own phi_bar, so that s_bar is
    exactly 0 there)."""
    kinds = ['big', 'one', 'mid', 'inside', 'zero', 'sbar0', rng.choice(['big', 'mid'])]
    rng.shuffle(kinds)
    e1, e2 = [], []
    for kind in kinds[:n]:
        sign = rng.choice([-1.0, 1.0])
        x = sign * {'big': rng.uniform(1.01, 3.0), 'one': 1.0, 'mid': rng.uniform(delta, 0.99),
                    'inside': rng.uniform(0.05, 0.95) * delta, 'zero': 0.0,
                    'sbar0': rng.uniform(0.05, 0.95) * delta}[kind]
        e1.append(x)
        e2.append(0.0 if kind in ('zero', 'sbar0') else rng.uniform(-2.0, 2.0))
    if 'sbar0' in kinds[:n]:
        i = kinds.index('sbar0')
        phi_bar = surface.evaluate(np.array(e1), np.zeros(n)).s_bar  # depends on e1 only
        e2[i] = -float(phi_bar[i])
    return e1, e2


def assert_close(actual: np.ndarray, expected: list[float], name: str) -> None:
    # (atol: a value that cancels to 0 here may keep a last-bit residue there)
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=1e-15, err_msg=name)


SURFACES = {'classic_fixed_time': classic_fixed_time_surface, 'ni': ni_surface,
            'cao': cao_surface}


def expected_terms(name: str, g: Gains) -> list[tuple[float, float, float]]:
    """docs/comparison.md: each system exponent p becomes the surface exponent 2p - 1."""
    a, b = 2 * g.alpha1 - 1, 2 * g.beta1 - 1
    large = {'classic_fixed_time': a, 'ni': a, 'cao': 1 + 2 * g.alpha1}[name]
    small = {'classic_fixed_time': a, 'ni': 1.0, 'cao': 1.0}[name]
    return [(g.k_a, large, small), (g.k_b, b, b)]


@pytest.mark.parametrize('name', SURFACES)
def test_each_comparison_surface_has_the_documented_terms(name: str) -> None:
    g = make_gains({'k_a': 1.7, 'k_b': 0.45, 'alpha1': 1.4, 'beta1': 0.8, 'delta': 0.01})
    surface = SURFACES[name](g)
    assert [tuple(t) for t in surface.terms] == expected_terms(name, g)
    assert surface.delta == g.delta and surface.name == name


@pytest.mark.parametrize('name', SURFACES)
@pytest.mark.parametrize('seed', range(6))
def test_each_comparison_surface_matches_the_scalar_reference(name: str, seed: int) -> None:
    rng = random.Random(seed)
    g = make_gains({'k_a': rng.uniform(0.5, 2.0), 'k_b': rng.uniform(0.5, 2.0),
                    'alpha1': rng.uniform(1.1, 1.8), 'beta1': rng.uniform(0.76, 0.98),
                    'delta': rng.choice([0.01, 0.05, 0.2])})
    terms = expected_terms(name, g)
    surface = SURFACES[name](g)
    e1, e2 = random_errors(rng, surface, g.delta)
    got = surface.evaluate(np.array(e1), np.array(e2))
    assert got.s_bar.tolist().count(0.0) == 2  # the zero and the s_bar = 0 elements
    ref = power_sum_reference(terms, g.delta, e1, e2)
    for key in ('s', 's_bar', 'phi_dot'):
        assert_close(getattr(got, key), ref[key], f'{name} {key}')
    assert got.switched.dtype == np.bool_ and got.switched.tolist() == ref['switched']


@pytest.mark.parametrize('seed', range(8))
@pytest.mark.parametrize('regime', ['all small', 'all inside', 'one zero', 'mixed'])
def test_a_general_power_sum_surface_matches_the_scalar_reference(seed: int,
                                                                  regime: str) -> None:
    """Terms of every kind: exponents above and below 1 on either side of 1 rad, and p = 1."""
    rng = random.Random(100 + seed)
    delta = rng.choice([0.02, 0.3])
    terms = [(rng.uniform(0.2, 2.0), rng.uniform(0.3, 2.5), rng.uniform(0.3, 0.95)),
             (rng.uniform(0.2, 2.0), rng.uniform(1.0, 2.5), rng.uniform(1.0, 2.0)),
             (rng.uniform(0.2, 2.0), 1.0, 1.0)]
    surface = PowerSumSurface(tuple(PowerTerm(*t) for t in terms), delta, 'test')
    if regime == 'mixed':
        e1, e2 = random_errors(rng, surface, delta)
    else:
        scale = {'all small': (delta, 0.99), 'all inside': (0.05 * delta, 0.95 * delta),
                 'one zero': (delta, 0.9)}[regime]
        e1 = [rng.choice([-1, 1]) * rng.uniform(*scale) for _ in range(7)]
        e2 = [rng.uniform(-1.0, 1.0) for _ in range(7)]
        if regime == 'one zero':
            e1[rng.randrange(7)], e2[rng.randrange(7)] = 0.0, 0.0
            e2[e1.index(0.0)] = 0.0
    got = surface.evaluate(np.array(e1), np.array(e2))
    ref = power_sum_reference(terms, delta, e1, e2)
    for key in ('s', 's_bar', 'phi_dot'):
        assert_close(getattr(got, key), ref[key], f'{regime} {key}')
    assert got.switched.tolist() == ref['switched']


def test_a_surface_without_a_term_below_one_never_switches() -> None:
    surface = PowerSumSurface((PowerTerm(1.0, 2.0, 1.5), PowerTerm(0.5, 1.0, 1.0)), 0.1, 'x')
    got = surface.evaluate(np.array([0.01, -0.02, 0.0]), np.array([0.3, 0.1, 0.0]))
    assert not got.switched.any()
    ref = power_sum_reference([(1.0, 2.0, 1.5), (0.5, 1.0, 1.0)], 0.1, [0.01, -0.02, 0.0],
                              [0.3, 0.1, 0.0])
    assert_close(got.s, ref['s'], 's')
    assert_close(got.phi_dot, ref['phi_dot'], 'phi_dot')


@pytest.mark.parametrize('delta', [0.0, -0.1, 1.0, 1.5, math.inf, math.nan])
def test_a_power_sum_surface_refuses_delta_outside_0_1(delta: float) -> None:
    with pytest.raises(LawError, match='delta'):
        PowerSumSurface((PowerTerm(1.0, 1.5, 0.5),), delta, 'x')


@pytest.mark.parametrize('term', [(0.0, 1.5, 0.5), (-1.0, 1.5, 0.5), (1.0, 0.0, 0.5),
                                  (1.0, -0.5, 0.5), (1.0, 1.5, 0.0), (1.0, 1.5, -0.5),
                                  (math.inf, 1.5, 0.5), (1.0, math.inf, 0.5),
                                  (1.0, 1.5, math.nan)])
def test_a_power_sum_surface_refuses_a_term_not_finite_and_positive(
        term: tuple[float, float, float]) -> None:
    with pytest.raises(LawError, match='finite and > 0'):
        PowerSumSurface((PowerTerm(1.0, 1.2, 0.8), PowerTerm(*term)), 0.1, 'x')
    PowerSumSurface((PowerTerm(1.0, 1.2, 0.8), PowerTerm(0.1, 0.1, 0.1)), 0.999, 'x')


# --- the model-based baselines ----------------------------------------------------------------

def matvec(H: list[list[float]], v: list[float]) -> list[float]:
    return [sum(H[i][j] * v[j] for j in range(len(v))) for i in range(len(H))]


def random_inputs(seed: int, n: int = 4) -> dict[str, list]:
    rng = random.Random(seed)
    A = [[rng.uniform(-1, 1) for _ in range(n)] for _ in range(n)]
    H = [[sum(A[k][i] * A[k][j] for k in range(n)) + (2.0 if i == j else 0.0)
          for j in range(n)] for i in range(n)]
    vec = lambda s=1.0: [rng.uniform(-s, s) for _ in range(n)]  # noqa: E731
    return {'q': vec(), 'qdot': vec(), 'q_d': vec(), 'qdot_d': vec(), 'qddot_d': vec(3.0),
            'H0': H, 'C0qdot': vec(5.0)}


def step(law: object, x: dict[str, list]) -> object:
    args = [np.array(x[k]) for k in ('q', 'qdot', 'q_d', 'qdot_d', 'qddot_d', 'H0', 'C0qdot')]
    return law.step(*args, 0.001)  # type: ignore[attr-defined]


def joint_scales(seed: int, n: int = 4) -> tuple[list[float], list[float]]:
    """Per-joint scales kappa_i, rho_i: all 1 (the scalar law) for seed 0, else seeded."""
    if seed == 0:
        return [1.0] * n, [1.0] * n
    rng = random.Random(100 + seed)
    return [rng.uniform(0.2, 5.0) for _ in range(n)], [rng.uniform(0.2, 5.0) for _ in range(n)]


@pytest.mark.parametrize('seed', range(5))
def test_linear_boundary_layer_matches_the_scalar_reference(seed: int) -> None:
    x = random_inputs(seed)
    g = LinearBoundaryLayerGains(lam=3.0 + seed, K=2.0 + seed, phi=0.05 * (seed + 1))
    kappa, rho = joint_scales(seed)
    law = LinearBoundaryLayerController(g, 4) if seed == 0 else \
        LinearBoundaryLayerController(g, 4, tuple(kappa), tuple(rho))
    out = step(law, x)
    n = 4
    e1 = [x['q'][i] - x['q_d'][i] for i in range(n)]
    e2 = [x['qdot'][i] - x['qdot_d'][i] for i in range(n)]
    lam = [g.lam * kappa[i] for i in range(n)]
    s = [e2[i] + lam[i] * e1[i] for i in range(n)]
    sat = [max(-1.0, min(1.0, si / g.phi)) for si in s]
    u_eq = [c + h for c, h in zip(x['C0qdot'], matvec(x['H0'], [x['qddot_d'][i] - lam[i] * e2[i]
                                                                 for i in range(n)]),
                                  strict=True)]
    u_sw = [-h for h in matvec(x['H0'], [g.K * rho[i] * sat[i] for i in range(n)])]
    assert_close(out.s, s, 's')  # type: ignore[attr-defined]
    assert_close(out.s_bar, s, 's_bar')  # type: ignore[attr-defined]
    assert_close(out.u_eq, u_eq, 'u_eq')  # type: ignore[attr-defined]
    assert_close(out.u_sw, u_sw, 'u_sw')  # type: ignore[attr-defined]
    assert_close(out.tau, [a + b for a, b in zip(u_eq, u_sw, strict=True)], 'tau')  # type: ignore[attr-defined]
    assert not out.u_ad.any() and not out.c_hat.any()  # type: ignore[attr-defined]
    q2 = sum(v * v for v in x['q'])
    v2 = sum(v * v for v in x['qdot'])
    assert_close(out.Theta, [1.0, q2, v2 * v2], 'Theta')  # type: ignore[attr-defined]


@pytest.mark.parametrize('seed', range(5))
def test_computed_torque_pd_matches_the_scalar_reference(seed: int) -> None:
    x = random_inputs(10 + seed)
    g = ComputedTorquePdGains(kp=50.0 + 7 * seed, kd=9.0 + seed)
    kappa, _ = joint_scales(seed)
    law = ComputedTorquePdController(g, 4) if seed == 0 else \
        ComputedTorquePdController(g, 4, tuple(kappa))
    out = step(law, x)
    n = 4
    e1 = [x['q'][i] - x['q_d'][i] for i in range(n)]
    e2 = [x['qdot'][i] - x['qdot_d'][i] for i in range(n)]
    kp = [g.kp * kappa[i] ** 2 for i in range(n)]  # (joint i's bandwidth times kappa_i)
    kd = [g.kd * kappa[i] for i in range(n)]
    u_eq = [c + h for c, h in zip(x['C0qdot'], matvec(x['H0'], x['qddot_d']), strict=True)]
    u_sw = [-h for h in matvec(x['H0'], [kd[i] * e2[i] + kp[i] * e1[i] for i in range(n)])]
    s = [e2[i] + kp[i] / kd[i] * e1[i] for i in range(n)]
    assert_close(out.u_eq, u_eq, 'u_eq')  # type: ignore[attr-defined]
    assert_close(out.u_sw, u_sw, 'u_sw')  # type: ignore[attr-defined]
    assert_close(out.s, s, 's')  # type: ignore[attr-defined]
    assert_close(out.s_bar, s, 's_bar')  # type: ignore[attr-defined]
    assert_close(out.tau, [a + b for a, b in zip(u_eq, u_sw, strict=True)], 'tau')  # type: ignore[attr-defined]
    assert_close(out.e1, e1, 'e1')  # type: ignore[attr-defined]
    assert_close(out.e2, e2, 'e2')  # type: ignore[attr-defined]


@pytest.mark.parametrize('record', [LinearBoundaryLayerGains(), ComputedTorquePdGains()])
def test_baseline_gains_are_immutable_records(record: object) -> None:
    """Like Gains: a law's gains change only by assigning a new, validated record."""
    import dataclasses

    name = dataclasses.fields(record)[0].name  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(record, name, 1.0)


def test_the_baselines_default_gains_are_the_documented_ones() -> None:
    """docs/comparison.md: lam = 8 1/s, K = 5 rad/s^2, phi = 0.02 rad/s; kp = 100, kd = 20."""
    assert LinearBoundaryLayerGains() == LinearBoundaryLayerGains(lam=8.0, K=5.0, phi=0.02)
    assert ComputedTorquePdGains() == ComputedTorquePdGains(kp=100.0, kd=20.0)


@pytest.mark.parametrize('seed', range(4))
def test_a_largest_error_of_exactly_one_radian_takes_the_mid_exponent(seed: int) -> None:
    rng = random.Random(200 + seed)
    terms = [(rng.uniform(0.2, 2.0), rng.uniform(1.2, 2.5), rng.uniform(0.3, 0.95)),
             (rng.uniform(0.2, 2.0), rng.uniform(1.0, 2.5), 1.0)]
    e1 = [1.0, -1.0] + [rng.choice([-1, 1]) * rng.uniform(0.01, 0.99) for _ in range(3)]
    e2 = [rng.uniform(-1.0, 1.0) for _ in range(5)]
    surface = PowerSumSurface(tuple(PowerTerm(*t) for t in terms), 0.005, 'test')
    got = surface.evaluate(np.array(e1), np.array(e2))
    ref = power_sum_reference(terms, 0.005, e1, e2)
    for key in ('s', 's_bar', 'phi_dot'):
        assert_close(getattr(got, key), ref[key], key)


@pytest.mark.parametrize('name', SURFACES)
def test_a_comparison_surface_at_zero_error_with_a_velocity_matches_the_reference(
        name: str) -> None:
    """e1_i = 0 exactly while e2_i != 0: a linear term's slope there is 1 (Ni's and Cao's
    small-error exponent), a term below 1 takes the switch; both against the scalar form."""
    g = make_gains({'k_a': 1.3, 'k_b': 0.7, 'alpha1': 1.3, 'beta1': 0.85, 'delta': 0.05})
    e1 = [0.0, 0.5, -1.5, -0.0, 0.2 * g.delta, 1.0, -0.3]
    e2 = [0.7, -0.2, 0.3, -1.1, 0.4, 0.1, 0.9]
    got = SURFACES[name](g).evaluate(np.array(e1), np.array(e2))
    ref = power_sum_reference(expected_terms(name, g), g.delta, e1, e2)
    for key in ('s', 's_bar', 'phi_dot'):
        assert_close(getattr(got, key), ref[key], f'{name} {key}')
    assert got.switched.dtype == np.bool_ and got.switched.tolist() == ref['switched']


@pytest.mark.parametrize('option', ['lam', 'K', 'phi'])
@pytest.mark.parametrize('value', [-1.0, 0.0])
def test_a_baseline_option_not_above_zero_is_refused(option: str, value: float) -> None:
    with pytest.raises(LawError, match=option):
        LinearBoundaryLayerGains().replace({option: value})


def test_the_adaptive_option_is_read_by_its_name_however_the_key_was_made() -> None:
    """A scenario's option keys come from a YAML file, not from source literals: the key is
    compared by value (a key built at run time is not the interned literal)."""
    from fftsm_controller.law.plugins import make_comparison_law

    key = ''.join(['adap', 'tive'])
    law = make_comparison_law('ni', make_gains({}), 7, {key: False})
    assert law.adaptive is False  # type: ignore[attr-defined]
    assert make_comparison_law('cao', make_gains({}), 7, {key: True}).adaptive  # type: ignore


@pytest.mark.parametrize('kappa', [(2.0, 3.0, 1.5, 4.0, 1.01, 2.5, 7.0),  # all above 1
                                   (0.3, 1.0, 2.0, 0.5, 1.0, 4.0, 0.9), (2.5,), (2.0,),
                                   (0.5,), (0.9, 1.0, 0.2, 1.0, 0.7, 0.4, 1.0)])  # none above
@pytest.mark.parametrize('name', SURFACES)
def test_a_comparison_surface_scales_each_joints_terms_by_its_k_joint(
        name: str, kappa: tuple[float, ...]) -> None:
    """k_joint: joint i's terms take kappa_i times their gains (s, s_bar and phi_dot alike):
    the scalar reference with each element's gains scaled."""
    rng = random.Random(len(kappa) + sum(kappa))
    g = make_gains({'k_a': 1.3, 'k_b': 0.7, 'alpha1': 1.5, 'beta1': 0.85, 'delta': 0.05,
                    'k_joint': kappa})
    surface = SURFACES[name](g)
    assert surface.kappa == kappa
    e1, e2 = random_errors(rng, surface, g.delta)
    got = surface.evaluate(np.array(e1), np.array(e2))
    scales = kappa * 7 if len(kappa) == 1 else kappa
    ref: dict[str, list] = {'s': [], 's_bar': [], 'phi_dot': [], 'switched': []}
    for i, (x, v) in enumerate(zip(e1, e2, strict=True)):
        terms = [(k * scales[i], p_large, p_small)
                 for k, p_large, p_small in expected_terms(name, g)]
        for key, values in power_sum_reference(terms, g.delta, [x], [v]).items():
            ref[key] += values
    for key in ('s', 's_bar', 'phi_dot'):
        assert_close(getattr(got, key), ref[key], f'{name} {key} kappa={kappa}')
    assert got.switched.dtype == np.bool_ and got.switched.tolist() == ref['switched']
