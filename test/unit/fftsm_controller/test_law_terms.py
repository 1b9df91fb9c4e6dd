"""Every term of the law, eqs. (7)-(24), against a second computation written straight from
docs/control_law.md: plain scalar Python per element (math, lists), no helper shared with the
production code. Seeded random states on both exponent branches (||e1|| > 1, < 1), exactly at
the switch (||e1|| = 1), with elements inside, at and outside delta and one at zero; to 1e-12
relative. A broken term of the law must fail here."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from fftsm_controller.law.control import NfsmsController
from fftsm_controller.law.gains import Gains, make_gains
from fftsm_controller.law.surface import NfsmsSurface

N = 7
RTOL = 1e-12


# --- the reference computation (docs/control_law.md, sections 2-4) -----------------------------


def sgn(x: float) -> float:
    return 1.0 if x > 0 else -1.0 if x < 0 else 0.0


def sig(x: float, p: float) -> float:
    return abs(x) ** p * sgn(x)


def norm(v: list[float]) -> float:
    return math.sqrt(sum(x * x for x in v))


def fast_factor(x_norm: float, m: float, n: float, r: float) -> float:
    return 1.0 + 2.0 / math.pi * m * math.atan(n * x_norm ** r)


def exponents(e1_norm: float, alpha: float, beta: float) -> tuple[float, float]:
    """(1 + 2 sigma, 2 lambda - 1) from the paper's sigma and lambda with sgn(||e1|| - 1)."""
    sg = sgn(e1_norm - 1.0)
    sigma = alpha / 2 * (1 + sg) + (beta - 1) / 2 * (1 - sg)
    lam = (2 * beta + alpha) / 2 + (2 - 2 * beta + alpha) / 2 * sg
    return 1 + 2 * sigma, 2 * lam - 1


def reference(g: Gains, q: list[float], qdot: list[float], q_d: list[float],
              qdot_d: list[float], qddot_d: list[float], H0: list[list[float]],
              C0qdot: list[float], c_hat: list[float], dt: float) -> dict[str, Any]:
    n = len(q)
    e1 = [q[i] - q_d[i] for i in range(n)]
    e2 = [qdot[i] - qdot_d[i] for i in range(n)]
    ne1 = norm(e1)
    pc, pz = exponents(ne1, g.alpha1, g.beta1)
    b, d = g.beta1, g.delta
    l1 = (2 * b - 3) * (b - 2) * d ** (2 * b - 2)
    l2 = -(2 * b - 2) * (2 * b - 4) * d ** (2 * b - 3)
    l3 = (b - 1) * (2 * b - 3) * d ** (2 * b - 4)
    g1 = (4 * b - 5) * (2 * b - 3) * d ** (4 * b - 4)
    g2 = -(4 * b - 4) * (4 * b - 6) * d ** (4 * b - 5)
    g3 = (2 * b - 2) * (4 * b - 5) * d ** (4 * b - 6)
    Nf = fast_factor(ne1, g.s_m, g.s_n, g.s_r)
    if ne1 > 0:
        dot = sum(e1[i] * e2[i] for i in range(n))
        N_dot = (2 / math.pi * g.s_m * g.s_n * g.s_r * ne1 ** (g.s_r - 1) * dot / ne1
                 / (1 + g.s_n ** 2 * ne1 ** (2 * g.s_r)))
    else:
        N_dot = 0.0
    s_bar, Sc, Sz, Sc_dot, Sz_dot, switched = [], [], [], [], [], []
    for i in range(n):
        e, v = e1[i], e2[i]
        sb = v + Nf * (g.k_a * sig(e, pc) + g.k_b * sig(e, pz))
        sw = sb != 0 and abs(e) < d
        s_bar.append(sb)
        switched.append(sw)
        if sw:
            Sc.append(l1 * e + l2 * e * e * sgn(e) + l3 * e ** 3)
            Sz.append(g1 * e + g2 * e * e * sgn(e) + g3 * e ** 3)
            Sc_dot.append((l1 + 2 * l2 * abs(e) + 3 * l3 * e * e) * v)
            Sz_dot.append((g1 + 2 * g2 * abs(e) + 3 * g3 * e * e) * v)
        else:
            Sc.append(sig(e, pc))
            Sz.append(sig(e, pz))
            Sc_dot.append(pc * abs(e) ** (pc - 1) * v if e != 0 else 0.0)
            Sz_dot.append(pz * abs(e) ** (pz - 1) * v if e != 0 else 0.0)
    s = [e2[i] + Nf * (g.k_a * Sc[i] + g.k_b * Sz[i]) for i in range(n)]
    phi_dot = [Nf * (g.k_a * Sc_dot[i] + g.k_b * Sz_dot[i]) + N_dot * (g.k_a * Sc[i]
                                                                       + g.k_b * Sz[i])
               for i in range(n)]

    def times_h0(x: list[float]) -> list[float]:
        return [sum(H0[i][j] * x[j] for j in range(n)) for i in range(n)]

    u_eq = [C0qdot[i] + y for i, y in
            enumerate(times_h0([qddot_d[i] - phi_dot[i] for i in range(n)]))]
    ps, pw = exponents(ne1, g.alpha2, g.beta2)  # switched on ||e1||, as printed (misprint 6)
    ns = norm(s)
    Ns = fast_factor(ns, g.ss_m, g.ss_n, g.ss_r)
    reach1 = [g.gamma1 * sig(x, ps) for x in s]
    reach2 = [g.gamma2 * sig(x, pw) for x in s]
    reach3 = [g.gamma3 * x for x in s]
    u_sw = [-y for y in times_h0([Ns * (reach1[i] + reach2[i] + reach3[i]) for i in range(n)])]
    Theta = [1.0, norm(q) ** 2, norm(qdot) ** 4]
    # Eq. (24) integrated over dt with Theta and ||s|| held (the zero-order hold).
    c_new = [c_hat[m] + (Theta[m] * ns ** 2 / (2 * g.eps_n ** 2 * g.upsilon[m]) - c_hat[m])
             * (1 - math.exp(-g.eta[m] * g.upsilon[m] * dt)) for m in range(3)]
    ad = sum(c_new[m] * Theta[m] for m in range(3)) / (2 * g.eps_n ** 2)
    u_ad = [-y for y in times_h0([ad * x for x in s])]
    tau = [u_eq[i] + u_sw[i] + u_ad[i] for i in range(n)]
    return dict(e1=e1, e2=e2, s=s, s_bar=s_bar, Sc=Sc, Sz=Sz, Sc_dot=Sc_dot, Sz_dot=Sz_dot,
                N=Nf, N_dot=N_dot, switched=switched, phi_dot=phi_dot, u_eq=u_eq, u_sw=u_sw,
                u_ad=u_ad, tau=tau, c_hat=c_new, Theta=Theta, Ns=Ns, ps=ps, pw=pw, pc=pc, pz=pz)


# --- states ------------------------------------------------------------------------------------


def _state(rng: np.random.Generator, case: str, g: Gains) -> dict[str, Any]:
    q_d = rng.uniform(-1.0, 1.0, N)
    e1 = {'large': rng.uniform(-1.5, 1.5, N), 'small': rng.uniform(-0.3, 0.3, N),
          'unit': np.array([0.6, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0])}[case]
    if case == 'small':  # elements inside delta, exactly at it, and exactly zero
        q_d[1:5] = 0.0  # so that q - q_d is exactly these e1
        e1[1] = 0.4 * g.delta
        e1[2] = -0.7 * g.delta
        e1[3] = g.delta
        e1[4] = 0.0
    qdot_d = rng.uniform(-1.0, 1.0, N)
    e2 = rng.uniform(-0.5, 0.5, N)
    if case == 'small':
        e2[4] = 0.0  # e1_4 = e2_4 = 0: s_bar_4 = 0, the power branch with a zero rate
    a = rng.normal(size=(N, N))
    return dict(q=q_d + e1 if case != 'unit' else e1.copy(), q_d=q_d if case != 'unit'
                else np.zeros(N), qdot=qdot_d + e2, qdot_d=qdot_d,
                qddot_d=rng.uniform(-2.0, 2.0, N), H0=a @ a.T + N * np.eye(N),
                C0qdot=rng.normal(size=N))


def _gains(rng: np.random.Generator, case: str) -> Gains:
    """The paper's gains, and random admissible ones (every term then has its own weight)."""
    if case == 'paper':
        return Gains.paper()
    return make_gains({
        'k_a': rng.uniform(0.3, 2.0), 'k_b': rng.uniform(0.3, 2.0), 's_m': rng.uniform(0.2, 2),
        's_n': rng.uniform(0.2, 2.0), 's_r': rng.uniform(0.5, 2.0), 'delta': 10 ** rng.uniform(
            -3.5, -2), 'alpha1': rng.uniform(1.05, 2.0), 'beta1': rng.uniform(0.78, 0.97),
        'alpha2': rng.uniform(1.05, 2.0), 'beta2': rng.uniform(0.78, 0.97),
        'gamma1': rng.uniform(0.2, 2.0), 'gamma2': rng.uniform(0.2, 2.0),
        'gamma3': rng.uniform(0.2, 2.0), 'ss_m': rng.uniform(0.2, 2.0),
        'ss_n': rng.uniform(0.2, 2.0), 'ss_r': rng.uniform(0.5, 3.0),
        'eta': tuple(rng.uniform(0.1, 3.0, 3)), 'eps_n': rng.uniform(0.05, 0.5),
        'upsilon': tuple(rng.uniform(0.005, 0.5, 3))})


def _close(got: Any, want: Any, what: str) -> None:
    got = np.asarray(got, dtype=np.float64)
    want = np.asarray(want, dtype=np.float64)
    scale = float(np.max(np.abs(want))) if want.size else 0.0
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * scale, err_msg=what)


CASES = [(branch, gains, seed) for branch in ('large', 'small', 'unit')
         for gains in ('paper', 'random') for seed in range(4)]


@pytest.mark.parametrize(('branch', 'gains_case', 'seed'), CASES)
def test_every_surface_term_equals_the_scalar_computation(branch: str, gains_case: str,
                                                          seed: int) -> None:
    rng = np.random.default_rng(100 * seed + len(branch))
    g = _gains(rng, gains_case)
    x = _state(rng, branch, g)
    e1, e2 = x['q'] - x['q_d'], x['qdot'] - x['qdot_d']
    assert (np.linalg.norm(e1) > 1) if branch == 'large' else (
        np.linalg.norm(e1) < 1 if branch == 'small' else math.sqrt(float(e1 @ e1)) == 1.0)
    ref = reference(g, *(x[k].tolist() for k in ('q', 'qdot', 'q_d', 'qdot_d', 'qddot_d',
                                                 'H0', 'C0qdot')), [0.0, 0.0, 0.0], 0.0)
    terms = NfsmsSurface(g).evaluate(e1, e2)
    for key in ('s', 's_bar', 'Sc', 'Sz', 'Sc_dot', 'Sz_dot', 'N', 'N_dot', 'phi_dot'):
        _close(getattr(terms, key), ref[key], key)
    assert terms.switched.tolist() == ref['switched']
    if branch == 'small':  # both sides of delta were exercised
        assert terms.switched[1] and terms.switched[2] and not terms.switched[3]
        assert not terms.switched[4] and terms.Sc_dot[4] == 0.0


@pytest.mark.parametrize(('branch', 'gains_case', 'seed'), CASES)
def test_every_control_term_and_the_adaptive_update_equal_the_scalar_computation(
        branch: str, gains_case: str, seed: int) -> None:
    rng = np.random.default_rng(1000 + 100 * seed + len(branch))
    g = _gains(rng, gains_case)
    x = _state(rng, branch, g)
    c0 = rng.uniform(0.0, 2.0, 3)
    dt = float(rng.choice([1e-3, 0.01, 0.37]))
    law = NfsmsController(g, c_hat0=c0)
    out = law.step(**x, dt=dt)
    ref = reference(g, *(x[k].tolist() for k in ('q', 'qdot', 'q_d', 'qdot_d', 'qddot_d',
                                                 'H0', 'C0qdot')), c0.tolist(), dt)
    for key in ('e1', 'e2', 's', 's_bar', 'u_eq', 'u_sw', 'u_ad', 'tau', 'c_hat', 'Theta'):
        _close(getattr(out, key), ref[key], key)
    _close(law.c_hat, ref['c_hat'], 'c_hat kept as the state')
    # A second step with dt = 0 adapts nothing and repeats the command (eq. (24) over 0 s).
    again = law.step(**x, dt=0.0)
    _close(again.c_hat, ref['c_hat'], 'c_hat after dt = 0')
    _close(again.tau, ref['tau'], 'tau after dt = 0')


def test_each_reaching_term_has_its_own_weight() -> None:
    """Each gamma term, N_s and both exponents of eq. (22) move u_sw: a law without one of
    them gives another torque (so the comparison above sees every term)."""
    rng = np.random.default_rng(7)
    g = _gains(rng, 'random')
    x = _state(rng, 'small', g)
    ref = reference(g, *(x[k].tolist() for k in ('q', 'qdot', 'q_d', 'qdot_d', 'qddot_d',
                                                 'H0', 'C0qdot')), [0.0] * 3, 0.0)
    assert ref['Ns'] > 1.0 + 1e-3 and ref['ps'] != ref['pw'] != 1.0
    for name in ('gamma1', 'gamma2', 'gamma3'):
        other = make_gains({**g.as_dict(), name: getattr(g, name) * 1.5})
        changed = reference(other, *(x[k].tolist() for k in (
            'q', 'qdot', 'q_d', 'qdot_d', 'qddot_d', 'H0', 'C0qdot')), [0.0] * 3, 0.0)
        assert max(abs(a - b) for a, b in zip(changed['u_sw'], ref['u_sw'],
                                              strict=True)) > 1e-9 * max(map(abs, ref['u_sw']))


def test_the_exponents_switch_on_the_norm_of_e1_with_the_mid_values_at_one() -> None:
    g = Gains.paper()
    a1, b1 = g.alpha1, g.beta1
    assert exponents(1.5, a1, b1) == pytest.approx((1 + 2 * a1, 1 + 2 * a1), rel=1e-15)
    assert exponents(0.5, a1, b1) == pytest.approx((2 * b1 - 1, 4 * b1 - 3), rel=1e-15)
    assert exponents(1.0, a1, b1) == pytest.approx((a1 + b1, a1 + 2 * b1 - 1), rel=1e-15)


def test_the_signed_power_and_the_switch_coefficients_equal_their_formulas() -> None:
    """The helpers the kernels and the comparison surfaces build on: sig^p and the coefficients
    of the cubic that replaces it inside delta, for the NFSMS exponents (eqs. (10)-(15)) and
    others."""
    from fftsm_controller.law.surface import SwitchCoefficients, sig, switch_coefficients

    rng = np.random.default_rng(11)
    x = np.array([-2.5, -0.3, -1e-4, 0.0, 1e-4, 0.7, 3.0])
    for p in (0.5, 15 / 17, 1.0, 1.7, 3.57):
        _close(np.array([sig(v, p) for v in x]), [abs(v) ** p * sgn(v) for v in x], f'sig^{p}')
    for _ in range(20):
        beta1, delta = rng.uniform(0.76, 0.99), 10 ** rng.uniform(-4, -1)
        b, d = beta1, delta
        want = {'l': ((2 * b - 3) * (b - 2) * d ** (2 * b - 2),
                      -(2 * b - 2) * (2 * b - 4) * d ** (2 * b - 3),
                      (b - 1) * (2 * b - 3) * d ** (2 * b - 4)),
                'g': ((4 * b - 5) * (2 * b - 3) * d ** (4 * b - 4),
                      -(4 * b - 4) * (4 * b - 6) * d ** (4 * b - 5),
                      (2 * b - 2) * (4 * b - 5) * d ** (4 * b - 6))}
        _close(switch_coefficients(2 * b - 1, d), want['l'], 'l1..l3')
        _close(switch_coefficients(4 * b - 3, d), want['g'], 'g1..g3')
        c = SwitchCoefficients.from_gains(b, d)
        _close((c.l1, c.l2, c.l3, c.g1, c.g2, c.g3), want['l'] + want['g'], 'from_gains')
        # Any exponent: the cubic matches |e|^p in value, slope and curvature at delta.
        p = rng.uniform(0.3, 4.0)
        c1, c2, c3 = switch_coefficients(p, d)
        _close([c1 * d + c2 * d * d + c3 * d ** 3, c1 + 2 * c2 * d + 3 * c3 * d * d,
                2 * c2 + 6 * c3 * d], [d ** p, p * d ** (p - 1), p * (p - 1) * d ** (p - 2)],
               f'the cubic of p={p}')


@pytest.mark.parametrize('n_joints', [7.5, '7', None, 0, -3, True])
def test_a_joint_count_that_is_not_a_positive_integer_is_refused(n_joints: Any) -> None:
    from fftsm_controller.law.errors import LawError

    with pytest.raises(LawError, match='n_joints must be'):
        NfsmsController(Gains.paper(), n_joints=n_joints)
