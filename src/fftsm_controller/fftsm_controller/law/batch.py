"""The NFSMS controllers of several runs stepped together (batched studies,
docs/performance.md): :class:`LawBatch` runs every row through the single controller's own
compiled step (:mod:`~fftsm_controller.law.control_kernels`), so each row equals its run's
own controller bit for bit; :func:`batchable` and :data:`BATCHABLE_LAWS` say which laws it
can step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.control import AdaptiveSlidingModeController
from fftsm_controller.law.control_kernels import (
    _E1,
    _E2,
    _LAW_ROWS,
    _SURFACE,
    _TAU,
    _nfsms_law_rows,
)
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.step_checks import check_step_finite, check_step_shapes, check_torque
from fftsm_controller.law.surface import _S, NfsmsSurface

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]


class BatchOutput(NamedTuple):
    """One control step of a batch of runs (row r is run r; arrays are fresh)."""

    tau: Matrix  #: total joint torque, eq. (20) (N*m), shape (batch, n)
    e1: Matrix  #: position error (rad)
    e2: Matrix  #: velocity error (rad/s)
    s: Matrix  #: the NFSMS value, eq. (7) (rad/s)
    c_hat: Matrix  #: adaptive estimates after the step, eq. (24), shape (batch, 3)
    failed: dict[int, LawError]  #: the rows whose step failed, with the error a run gives


class LawBatch:
    """The NFSMS controllers of several runs stepped together, eqs. (7)-(24) on arrays with a
    leading run axis (batched studies, docs/performance.md).

    Built from the runs' own :class:`AdaptiveSlidingModeController` s on the NFSMS surface
    (:class:`~fftsm_controller.law.control.NfsmsController`, adaptive or not): their gains'
    constants and their adaptive states (attributes the law package shares) are stacked, and
    every row is computed by the same compiled kernels as a single run's step, so row r equals
    what run r's own controller gives, bit for bit. A row that fails gets the
    :class:`LawError` its own controller would raise (``failed``) and keeps its state; the
    other rows go on.
    """

    def __init__(self, controllers: Sequence[object]) -> None:
        if not controllers:
            raise LawError('a law batch needs at least one law')
        laws: list[AdaptiveSlidingModeController] = []
        surfaces: list[NfsmsSurface] = []
        for law in controllers:
            if not batchable(law):
                raise LawError(f'{type(law).__name__} cannot be batched: only the NFSMS '
                               f'controllers can')
            assert isinstance(law, AdaptiveSlidingModeController)  # (batchable says so)
            assert isinstance(law._surface, NfsmsSurface)
            laws.append(law)
            surfaces.append(law._surface)
        self.n = laws[0].n
        if any(law.n != self.n for law in laws):
            raise LawError('the laws of a batch must have one number of joints')
        self._laws = tuple(laws)
        self._constants = np.stack([law._constants for law in laws])
        self._surface_constants = np.stack([surface.constants for surface in surfaces])
        self._kappa = np.stack([law._kappa for law in laws])
        self._rho = np.stack([law._rho for law in laws])
        self._adaptive = np.array([law.adaptive for law in laws], dtype=np.bool_)
        self._neg_rate = np.stack([law._neg_rate for law in laws])
        self._c_hat = np.stack([law._c_hat for law in laws])
        self._decay_dt = math.nan
        self._decay = np.zeros_like(self._c_hat)

    @property
    def size(self) -> int:
        """The number of runs (rows)."""
        return len(self._laws)

    @property
    def c_hat(self) -> Matrix:
        r"""A copy of every run's adaptive estimates :math:`\hat c_1^2, \hat c_2^2, \hat c_3^2`
        (eq. (24)), shape (batch, 3)."""
        return self._c_hat.copy()

    def step(self, q: Matrix, qdot: Matrix, q_d: Matrix, qdot_d: Matrix, qddot_d: Matrix,
             H0: NDArray[np.float64], C0qdot: Matrix, dt: float) -> BatchOutput:
        """:meth:`AdaptiveSlidingModeController.step` of every row, with one ``dt`` (s).

        Arrays have shape (batch, n), ``H0`` (batch, n, n).

        Raises:
            LawError: wrong shapes or ``dt``, for the whole batch (a failing row is reported
                in ``failed`` instead).
        """
        size, n = self.size, self.n
        check_step_shapes(n, q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt, rows=size)
        if dt != self._decay_dt:
            self._decay = -np.expm1(self._neg_rate * dt)
            self._decay_dt = dt
        # (NaN where a failing row leaves its outputs unwritten, so that nothing of it can
        # pass for a result.)
        out = np.full((size, _LAW_ROWS, n), np.nan)
        switched = np.empty((size, n), dtype=np.bool_)
        c_new = np.full((size, 3), np.nan)
        Theta = np.empty((size, 3))
        norms = np.full(size, np.nan)
        args = (q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot)
        failed: dict[int, LawError] = {}
        try:
            _nfsms_law_rows(*args, self._c_hat, self._decay, self._adaptive, self._constants,
                            self._surface_constants, self._kappa, self._rho, out, switched,
                            c_new, Theta, norms)
        except ArithmeticError:  # some row's gains cannot evaluate its state: find which
            for r in range(size):
                one = slice(r, r + 1)
                try:
                    _nfsms_law_rows(q[one], qdot[one], q_d[one], qdot_d[one], qddot_d[one],
                                    H0[one], C0qdot[one], self._c_hat[one],
                                    self._decay[one], self._adaptive[one],
                                    self._constants[one], self._surface_constants[one],
                                    self._kappa[one], self._rho[one], out[one],
                                    switched[one], c_new[one], Theta[one], norms[one])
                except ArithmeticError as err:
                    e1 = q[r] - q_d[r]
                    failed[r] = LawError(f'the law cannot be evaluated with these gains '
                                         f'({type(err).__name__}: {err}); got e1={e1!r}')
        tau = out[:, _TAU]
        e1, e2 = out[:, _E1], out[:, _E2]
        # Rows with a non-finite input (their sum of squares) or torque, besides those that
        # failed already: each checked as its single run checks it, for its message.
        suspect = ~(np.isfinite(norms) & np.isfinite(tau).all(axis=1))
        suspect[list(failed)] = False
        for row in np.flatnonzero(suspect):
            i = int(row)
            try:
                if not math.isfinite(norms[i]):
                    check_step_finite(*(x[i] for x in args))
                check_torque(tau[i], e1[i], e2[i])
            except LawError as err:
                failed[i] = err
        if failed:
            keep = np.ones(size, dtype=np.bool_)
            keep[list(failed)] = False
            self._c_hat[keep] = c_new[keep]
        else:
            self._c_hat = c_new
        return BatchOutput(tau, e1, e2, out[:, _SURFACE + _S], c_new.copy(), failed)

    def keep(self, rows: Sequence[int]) -> None:
        """Keep only ``rows`` (in this order): the batch goes on without the others."""
        index = np.asarray(rows, dtype=np.intp)
        self._laws = tuple(self._laws[i] for i in index)
        for name in ('_constants', '_surface_constants', '_kappa', '_rho', '_adaptive',
                     '_neg_rate', '_c_hat', '_decay'):
            setattr(self, name, getattr(self, name)[index])


#: The laws, by name, whose built law is :func:`batchable` (an NFSMS controller: the proposed
#: law and ``nfsms_no_adaptive``): which runs can share a batch, known before any law is built
#: (``fftsm_tools.headless.batch.batch_key``; ``test_batch.py`` checks the two agree
#: on every law there is).
BATCHABLE_LAWS: tuple[str, ...] = ('nfsms', 'nfsms_no_adaptive')


def batchable(law: object) -> bool:
    """Whether :class:`LawBatch` can step ``law`` (an NFSMS controller, adaptive or not)."""
    return isinstance(law, AdaptiveSlidingModeController) and \
        isinstance(law._surface, NfsmsSurface)
