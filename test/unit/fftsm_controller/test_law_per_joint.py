"""Per-joint gains (docs/control_law.md, "Per-joint gains"): ``k_joint`` scales joint i's
surface gains and ``gamma_joint`` its reaching law, each against another computation of the
same quantity; the paper's law is their one-entry case. (Numpy and the law only.)"""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_controller.law.batch import LawBatch
from fftsm_controller.law.control import NfsmsController
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.plugins import make_comparison_law
from fftsm_controller.law.surface import NfsmsSurface

N = 6
PAPER = Gains.paper()


def _inputs(seed: int, scale: float = 0.3) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(N, N))
    H0 = A @ A.T + 3 * np.eye(N)
    q = rng.normal(size=N)
    return (q, rng.normal(size=N), q + rng.normal(size=N) * scale, rng.normal(size=N),
            rng.normal(size=N), H0, rng.normal(size=N))


def test_one_entry_of_one_is_the_paper_law_bit_for_bit() -> None:
    ones = PAPER.replace({'k_joint': [1.0] * N, 'gamma_joint': [1.0] * N})
    for seed in range(3):
        args = _inputs(seed)
        a = NfsmsController(PAPER, N).step(*args, 1e-3)
        b = NfsmsController(ones, N).step(*args, 1e-3)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_a_common_surface_scale_is_the_scalar_law_with_scaled_surface_gains() -> None:
    c = 3.5
    scaled = PAPER.replace({'k_joint': [c]})
    scalar = PAPER.replace({'k_a': PAPER.k_a * c, 'k_b': PAPER.k_b * c})
    for seed in range(3):
        args = _inputs(seed)
        a = NfsmsController(scaled, N).step(*args, 1e-3)
        b = NfsmsController(scalar, N).step(*args, 1e-3)
        np.testing.assert_array_equal(a.tau, b.tau)
        np.testing.assert_array_equal(a.s, b.s)


def test_each_joints_surface_scale_scales_its_error_part_of_s() -> None:
    kappa = np.array([0.5, 1.0, 2.0, 4.0, 0.1, 10.0])
    rng = np.random.default_rng(7)
    e1, e2 = rng.normal(size=N) * 0.05, rng.normal(size=N)
    base = NfsmsSurface(PAPER).evaluate(e1, e2)
    scaled = NfsmsSurface(PAPER.replace({'k_joint': list(kappa)})).evaluate(e1, e2)
    # s = e2 + kappa_i N (k_a Sc + k_b Sz): the error part scales, N and the exponents do not
    np.testing.assert_allclose(scaled.s - e2, kappa * (base.s - e2), rtol=1e-13)
    np.testing.assert_allclose(scaled.phi_dot, kappa * base.phi_dot, rtol=1e-13)
    assert scaled.N == base.N


def test_each_joints_reaching_scale_scales_its_reaching_acceleration() -> None:
    rho = np.array([0.5, 1.0, 2.0, 4.0, 0.1, 10.0])
    args = _inputs(11)
    H0 = args[5]
    base = NfsmsController(PAPER, N, adaptive=False).step(*args, 1e-3)
    scaled = NfsmsController(PAPER.replace({'gamma_joint': list(rho)}), N,
                             adaptive=False).step(*args, 1e-3)
    # u_sw = -H0 N_s R (gamma terms): H0^-1 u_sw is the reaching acceleration, joint by joint
    np.testing.assert_allclose(np.linalg.solve(H0, scaled.u_sw),
                               rho * np.linalg.solve(H0, base.u_sw), rtol=1e-10)
    np.testing.assert_array_equal(scaled.u_eq, base.u_eq)
    np.testing.assert_array_equal(scaled.s, base.s)


def test_a_per_joint_gain_of_another_length_is_refused_with_n() -> None:
    with pytest.raises(LawError, match=r'k_joint=\[1.0, 2.0\]: expected one entry .* n = 6'):
        NfsmsController(PAPER.replace({'k_joint': [1.0, 2.0]}), N)
    law = NfsmsController(PAPER, N)
    with pytest.raises(LawError, match=r'gamma_joint=.*n = 6'):
        law.gains = PAPER.replace({'k_joint': [2.0], 'gamma_joint': [1.0] * 7})
    assert law.gains is PAPER  # (refused whole: the law keeps its gains and computes with them)
    args = _inputs(1)
    np.testing.assert_array_equal(law.step(*args, 1e-3).tau,
                                  NfsmsController(PAPER, N).step(*args, 1e-3).tau)


def test_a_per_joint_gain_is_n_read_only_values() -> None:
    """One entry for every joint, or n: n values, which cannot be changed in place (the law
    computes with them as they were when its gains were set)."""
    from fftsm_controller.law.surface import per_joint

    for values, want in (((2.0,), [2.0] * N), (tuple(range(1, N + 1)), list(range(1, N + 1)))):
        vector = per_joint(values, N, 'k_joint')
        assert vector.dtype == np.float64 and vector.tolist() == want
        with pytest.raises(ValueError, match='read-only'):
            vector[0] = 9.0


def test_a_batch_of_per_joint_laws_steps_as_each_law_alone() -> None:
    gains = [PAPER, PAPER.replace({'k_joint': [1, 2, 3, 4, 5, 6]}),
             PAPER.replace({'gamma_joint': [6, 5, 4, 3, 2, 1], 'k_joint': [0.5]})]
    batch = LawBatch([NfsmsController(g, N) for g in gains])
    singles = [NfsmsController(g, N) for g in gains]
    for seed in range(3):
        rows = [_inputs(seed * 10 + r) for r in range(3)]
        stacked = [np.stack([row[i] for row in rows]) for i in range(7)]
        out = batch.step(*stacked, 1e-3)
        for r, single in enumerate(singles):
            expected = single.step(*rows[r], 1e-3)
            np.testing.assert_array_equal(out.tau[r], expected.tau)
            np.testing.assert_array_equal(out.s[r], expected.s)


@pytest.mark.parametrize('law', ['classic_fixed_time', 'ni', 'cao'])
def test_the_comparison_surfaces_scale_their_error_part_per_joint_too(law: str) -> None:
    kappa = np.array([0.5, 1.0, 2.0, 4.0, 0.1, 10.0])
    args = _inputs(5, scale=0.05)
    base = make_comparison_law(law, PAPER, N).step(*args, 1e-3)
    scaled = make_comparison_law(law, PAPER.replace({'k_joint': list(kappa)}), N).step(
        *args, 1e-3)
    e2 = args[1] - args[3]
    np.testing.assert_allclose(scaled.s - e2, kappa * (base.s - e2), rtol=1e-12)
