"""The law's batch (LawBatch) against the runs' own controllers: every row's torque, surface
and adaptive state bit for bit, over steps of different dt; a row that fails gets the error its
controller raises and the others go on. (Numpy and the law only: the mutation runs use it.)"""

from __future__ import annotations

import re

import numpy as np
import pytest

from fftsm_controller.law.batch import LawBatch, batchable
from fftsm_controller.law.control import AdaptiveSlidingModeController, NfsmsController
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.plugins import make_comparison_law
from fftsm_controller.law.surface import NfsmsSurface

GAINS = Gains.paper()


def _law_inputs(rng: np.random.Generator, rows: int) -> tuple[np.ndarray, ...]:
    n = 7
    A = rng.normal(size=(rows, n, n))
    H0 = np.einsum('rij,rkj->rik', A, A) + 3 * np.eye(n)
    q = rng.normal(size=(rows, n))
    return (q, rng.normal(size=(rows, n)), q + rng.normal(size=(rows, n)) * 0.3,
            rng.normal(size=(rows, n)), rng.normal(size=(rows, n)), H0,
            rng.normal(size=(rows, n)))


def test_law_batch_rows_step_as_their_own_controllers_and_a_failing_row_stays_alone() -> None:
    gains = GAINS
    controllers = [NfsmsController(gains), NfsmsController(gains.replace({'gamma1': 4.0})),
                   NfsmsController(gains, adaptive=False),
                   NfsmsController(gains.replace({'eps_n': 1e-200}))]  # 2 eps_n^2 underflows
    singles = [NfsmsController(c.gains, adaptive=c.adaptive) for c in controllers]
    batch = LawBatch(controllers)
    rng = np.random.default_rng(3)
    for dt in (0.0, 1e-3, 1e-3, 2e-3):
        inputs = _law_inputs(rng, len(controllers))
        out = batch.step(*inputs, dt)
        assert sorted(out.failed) == [3]
        for r, single in enumerate(singles):
            row = [x[r] for x in inputs]
            if r == 3:
                with pytest.raises(LawError) as caught:
                    single.step(*row, dt)
                assert str(out.failed[3]) == str(caught.value)
                continue
            expected = single.step(*row, dt)
            np.testing.assert_array_equal(out.tau[r], expected.tau)
            np.testing.assert_array_equal(out.s[r], expected.s)
            np.testing.assert_array_equal(out.c_hat[r], expected.c_hat)
        np.testing.assert_array_equal(batch.c_hat[:3], [s.c_hat for s in singles[:3]])
        np.testing.assert_array_equal(batch.c_hat[3], np.zeros(3))  # a failed row's: kept
    batch.keep([2, 0])
    assert batch.size == 2
    inputs = _law_inputs(rng, 2)
    out = batch.step(*inputs, 1e-3)
    for r, single in zip((0, 1), (singles[2], singles[0]), strict=True):
        np.testing.assert_array_equal(out.tau[r], single.step(*[x[r] for x in inputs],
                                                              1e-3).tau)


def test_a_non_finite_input_or_torque_fails_only_its_row_with_the_single_message() -> None:
    gains = GAINS
    batch = LawBatch([NfsmsController(gains) for _ in range(3)])
    inputs = _law_inputs(np.random.default_rng(5), 3)
    inputs[6][1, 2] = np.inf  # C0qdot of row 1
    out = batch.step(*inputs, 1e-3)
    with pytest.raises(LawError) as caught:
        NfsmsController(gains).step(*[x[1] for x in inputs], 1e-3)
    assert list(out.failed) == [1] and str(out.failed[1]) == str(caught.value)


def test_the_surface_constants_cannot_be_changed_through_their_view() -> None:
    constants = NfsmsSurface(GAINS).constants
    with pytest.raises(ValueError, match='read-only'):
        constants[0] = 1.0


def test_law_batch_refuses_what_it_cannot_step() -> None:
    gains = GAINS
    cao = make_comparison_law('cao', gains, 7)
    assert not batchable(cao) and batchable(NfsmsController(gains))
    with pytest.raises(LawError, match='cannot be batched'):
        LawBatch([NfsmsController(gains), cao])
    with pytest.raises(LawError, match='at least one'):
        LawBatch([])
    with pytest.raises(LawError, match=r'H0 must have shape \(2, 7, 7\)'):
        batch = LawBatch([NfsmsController(gains)] * 2)
        q = np.zeros((2, 7))
        batch.step(q, q, q, q, q, np.zeros((2, 7)), q, 1e-3)


def test_a_non_finite_torque_from_finite_inputs_fails_only_its_row() -> None:
    """Errors of 1e100 rad: every input's square is finite, the torque is not (the signed
    powers overflow), as in a run that blows up; and after a row the law cannot evaluate
    (row 0), so that one failure does not hide the next."""
    underflow = GAINS.replace({'eps_n': 1e-200})
    batch = LawBatch([NfsmsController(underflow)] + [NfsmsController(GAINS) for _ in range(3)])
    inputs = _law_inputs(np.random.default_rng(6), 4)
    inputs[0][2] = 1e100  # q of row 2
    out = batch.step(*inputs, 1e-3)
    assert sorted(out.failed) == [0, 2]
    for row, gains, match in ((0, underflow, 'cannot be evaluated'),
                              (2, GAINS, 'non-finite torque')):
        with pytest.raises(LawError, match=match) as caught:
            NfsmsController(gains).step(*[x[row] for x in inputs], 1e-3)
        assert str(out.failed[row]) == str(caught.value)


def test_law_batch_refuses_mixed_joint_counts_and_any_wrong_shape() -> None:
    for sizes in ((6, 7), (7, 6)):
        with pytest.raises(LawError, match='one number of joints'):
            LawBatch([NfsmsController(GAINS, n) for n in sizes])
    batch = LawBatch([NfsmsController(GAINS)] * 2)
    good = _law_inputs(np.random.default_rng(8), 2)
    for index, shape in ((0, (3, 7)), (3, (1, 7)), (6, (2, 8)), (1, (2, 6))):
        inputs = list(good)
        inputs[index] = np.zeros(shape)
        with pytest.raises(LawError, match=re.escape(f'must have shape (2, 7), got {shape}')):
            batch.step(*inputs, 1e-3)
    for shape in ((3, 7, 7), (2, 6, 7)):
        inputs = list(good)
        inputs[5] = np.zeros(shape)
        with pytest.raises(LawError, match=re.escape(f'H0 must have shape (2, 7, 7), got '
                                                     f'{shape}')):
            batch.step(*inputs, 1e-3)
    for dt in (-0.5, -2.0, np.nan, np.inf):
        with pytest.raises(LawError, match='dt must be finite and >= 0 s'):
            batch.step(*good, dt)
    one = LawBatch([NfsmsController(GAINS, 6)])  # a batch of one, of 6 joints
    assert (one.size, one.n) == (1, 6)


class _Wrapped:
    """The NFSMS surface behind an object that is not one: the controller takes the path of
    every other surface (its evaluate, then the reaching and adaptive kernel)."""

    def __init__(self, gains: Gains) -> None:
        self._inner = NfsmsSurface(gains)

    def evaluate(self, e1: np.ndarray, e2: np.ndarray) -> object:
        return self._inner.evaluate(e1, e2)


def test_the_one_call_nfsms_step_equals_the_surface_then_the_laws() -> None:
    """The controller's two paths (the one-call kernel of the NFSMS surface, and any
    surface's evaluate followed by the reaching and adaptive kernel) give the same step."""
    gains = GAINS.replace({'delta': 0.05})
    fused = NfsmsController(gains)
    generic = AdaptiveSlidingModeController(gains, _Wrapped, 7)
    rng = np.random.default_rng(12)
    for dt in (0.0, 1e-3, 1e-3):
        inputs = [x[0] for x in _law_inputs(rng, 1)]
        a, b = fused.step(*inputs, dt), generic.step(*inputs, dt)
        for name, x, y in zip(a._fields, a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=name)
    bad = [x[0] for x in _law_inputs(rng, 1)]
    bad[6] = np.full(7, np.nan)
    for law in (fused, generic):
        with pytest.raises(LawError, match='C0qdot must be finite'):
            law.step(*bad, 1e-3)
