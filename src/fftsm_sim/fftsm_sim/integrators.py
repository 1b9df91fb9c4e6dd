"""The plant's integrators (docs/plant.md, "Integrator"): Runge-Kutta-Munthe-Kaas of order 4
on the configuration manifold SE(3) x R^n, and semi-implicit Euler, for a batch of states of
one model (:class:`BatchStepper`; a single plant is a batch of one).

The accelerations come from Pinocchio's ``abaInParallel``; the small vector work around it
(the stage inputs, the tangent-space rates, the RK4 sums) is the compiled kernels of this
module, the configuration stepped by those of :mod:`fftsm_sim.lie` as ``pin.integrate`` does.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fftsm_msgs_py.jit import kernel
from fftsm_sim.errors import SimError
from fftsm_sim.lie import dexp_inv, integrate

#: Integrators of :class:`~fftsm_sim.plant.FreeFloatingPlant` (choice and measurements:
#: docs/plant.md).
INTEGRATORS: tuple[str, ...] = ('semi_implicit_euler', 'rk4')
#: The default integrator, chosen by accuracy per cost at dt = 1 ms (docs/plant.md).
DEFAULT_INTEGRATOR: str = 'rk4'

#: The blocks of BatchStepper's work array: stage accelerations, stage velocities, stage
#: configuration rates (in the tangent space at x) and the tangent step (stage 0 only).
_ACC, _VEL, _KS, _DX = range(4)


@kernel
def _pose_free(X: NDArray[np.float64], XS: NDArray[np.float64]) -> None:
    """``XS[r]`` = ``X[r]`` with the base pose at identity, for every row.

    Without gravity the accelerations (base twist rate in the base frame, joint rates) do not
    depend on the base pose, and the ABA is evaluated there: its world-convention rounding
    then does not grow with the base's distance from the origin."""
    for r in range(X.shape[0]):
        XS[r, 0] = XS[r, 1] = XS[r, 2] = XS[r, 3] = XS[r, 4] = XS[r, 5] = 0.0
        XS[r, 6] = 1.0
        for j in range(7, X.shape[1]):
            XS[r, j] = X[r, j]


@kernel
def _first_stage(work: NDArray[np.float64], X: NDArray[np.float64], V: NDArray[np.float64],
                 XS: NDArray[np.float64]) -> None:
    """RK4's first stage of every state of a batch: its rate ``k1 = v`` (into ``work``'s
    _KS block) and its configuration ``x`` with the base pose at identity (:func:`_pose_free`)."""
    for r in range(X.shape[0]):
        for j in range(V.shape[1]):
            work[_KS, 0, r, j] = V[r, j]
    _pose_free(X, XS)


@kernel
def _stage(k_prev: NDArray[np.float64], a_prev: NDArray[np.float64], v: NDArray[np.float64],
           c: float, x: NDArray[np.float64], dx: NDArray[np.float64],
           vel: NDArray[np.float64], xs: NDArray[np.float64], ks: NDArray[np.float64]) -> None:
    """One RK4 stage of one state: the tangent step ``dx = c k_prev``, the stage velocity
    ``vel = v + c a_prev``, the stage configuration ``xs = x (+) dx`` with its base pose at
    identity (:func:`_pose_free`: only the joints of ``x (+) dx`` are needed) and its rate
    ``ks`` in the tangent space at ``x`` (``dDifference(x, x (+) dx) vel``,
    :func:`~fftsm_sim.lie.dexp_inv`)."""
    for j in range(v.shape[0]):
        dx[j] = k_prev[j] * c
        vel[j] = a_prev[j] * c + v[j]
    xs[0] = xs[1] = xs[2] = xs[3] = xs[4] = xs[5] = 0.0
    xs[6] = 1.0
    for j in range(7, x.shape[0]):
        xs[j] = x[j] + dx[j - 1]
    dexp_inv(dx, vel, ks)


@kernel
def _stages(work: NDArray[np.float64], i: int, c: float, X: NDArray[np.float64],
            V: NDArray[np.float64], XS: NDArray[np.float64]) -> None:
    """:func:`_stage` ``i`` (1-3) for every state of a batch (row r of each array is state r).
    ``work`` holds the accelerations, stage velocities, rates and tangent steps
    (_ACC, _VEL, _KS, _DX: stage, row, entry)."""
    for r in range(X.shape[0]):
        _stage(work[_KS, i - 1, r], work[_ACC, i - 1, r], V[r], c, X[r], work[_DX, 0, r],
               work[_VEL, i, r], XS[r], work[_KS, i, r])


@kernel
def _combine(work: NDArray[np.float64], h: float, X: NDArray[np.float64],
             V: NDArray[np.float64]) -> None:
    """The RK4 sums of every state of a batch: ``dx = h/6 (k1 + 2 k2 + 2 k3 + k4)``,
    ``x = x (+) dx`` and ``v += h/6 (a1 + 2 a2 + 2 a3 + a4)``, each sum in the order of the
    numpy expression it replaced."""
    sixth = h / 6.0
    ks = work[_KS]
    acc = work[_ACC]
    for r in range(X.shape[0]):
        dx = work[_DX, 0, r]
        v = V[r]
        for j in range(v.shape[0]):
            dx[j] = ((((ks[1, r, j] + ks[2, r, j]) * 2.0) + ks[0, r, j]) + ks[3, r, j]) * sixth
            v[j] += ((((acc[1, r, j] + acc[2, r, j]) * 2.0) + acc[0, r, j]) + acc[3, r, j]) \
                * sixth
        integrate(X[r], dx, X[r])


@kernel
def _euler(A: NDArray[np.float64], h: float, DX: NDArray[np.float64], X: NDArray[np.float64],
           V: NDArray[np.float64]) -> None:
    """Semi-implicit Euler of every state of a batch: ``v += h a``, ``x = x (+) h v``."""
    for r in range(X.shape[0]):
        for j in range(V.shape[1]):
            V[r, j] += A[r, j] * h
            DX[r, j] = V[r, j] * h
        integrate(X[r], DX[r], X[r])


class BatchStepper:
    """The integrators of :class:`~fftsm_sim.plant.FreeFloatingPlant` for a batch of ``size``
    states of one model: row r of ``X`` (configurations), ``V`` (velocities) and ``TAU``
    (generalized forces) is state r, and :meth:`step` advances them all in place.

    The accelerations come from Pinocchio's ``abaInParallel`` over the batch, on ``threads``
    threads (its world convention, at base pose identity: :func:`_pose_free`); the rest is
    the compiled kernels of this module. A single plant is a batch of one.
    """

    def __init__(self, model: pin.Model, size: int, integrator: str = DEFAULT_INTEGRATOR,
                 threads: int = 1) -> None:
        if integrator not in INTEGRATORS:
            raise SimError(f'integrator must be one of {INTEGRATORS!r}, got {integrator!r}')
        self.model = model
        self.integrator = integrator
        self.threads = max(1, min(threads, size))
        self._pool = pin.ModelPool(model, self.threads)
        self._work = np.zeros((4, 4, size, model.nv))  # _ACC, _VEL, _KS, _DX; stage; row
        self._XS = np.zeros((size, model.nq))  # a stage's configurations
        # The column-major views abaInParallel takes, made once: stage i's (XS, vel, acc).
        self._stage_views = [(self._XS.T, self._work[_VEL, i].T, self._work[_ACC, i].T)
                             for i in range(4)]
        self._io: tuple[NDArray[np.float64], ...] = ()  # the last (V, TAU) and their views

    def accelerations(self, X: NDArray[np.float64], V: NDArray[np.float64],
                      TAU: NDArray[np.float64], out: NDArray[np.float64]) -> None:
        """``out[r] = aba(X[r], V[r], TAU[r])`` for every row (:func:`_pose_free`): the
        free-floating dynamics' accelerations (base m/s^2 and rad/s^2, joints rad/s^2) for the
        torques ``TAU`` (N*m)."""
        _pose_free(X, self._XS)
        self._aba(self._XS, V, TAU, out)

    def _aba(self, XS: NDArray[np.float64], V: NDArray[np.float64], TAU: NDArray[np.float64],
             out: NDArray[np.float64]) -> None:
        """``out[r] = aba(XS[r], V[r], TAU[r])`` (``XS`` with every base pose at identity)."""
        pin.abaInParallel(self.threads, self._pool, XS.T, V.T, TAU.T, out.T)

    def step(self, X: NDArray[np.float64], V: NDArray[np.float64], TAU: NDArray[np.float64],
             h: float) -> None:
        """Advance every state by ``h`` seconds with ``TAU`` held (the chosen integrator)."""
        if self.integrator == 'rk4':
            self._rk4(X, V, TAU, h)
        else:
            acc = self._work[_ACC, 0]
            self.accelerations(X, V, TAU, acc)
            _euler(acc, h, self._work[_DX, 0], X, V)

    def _rk4(self, X: NDArray[np.float64], V: NDArray[np.float64], TAU: NDArray[np.float64],
             h: float) -> None:
        """Runge-Kutta-Munthe-Kaas of order 4 on the configuration manifold.

        The configuration is written x (+) theta with theta in the tangent space at the start
        point x; theta' = Jlog(theta) v (the dexp^-1 correction, ``pin.dDifference``), so all
        stages are integrated from x and the method keeps order 4 on the base's SE(3) as well
        as on the joints.
        """
        work, XS, views, threads, pool = (self._work, self._XS, self._stage_views,
                                          self.threads, self._pool)
        io = self._io
        if not io or io[0] is not V or io[1] is not TAU:  # (the caller's arrays: views once)
            io = self._io = (V, TAU, V.T, TAU.T)
        TAU_T = io[3]
        aba = pin.abaInParallel
        _first_stage(work, X, V, XS)
        xs_t, _, acc_t = views[0]
        aba(threads, pool, xs_t, io[2], TAU_T, acc_t)
        half = 0.5 * h
        for i, c in ((1, half), (2, half), (3, h)):
            _stages(work, i, c, X, V, XS)
            xs_t, vel_t, acc_t = views[i]
            aba(threads, pool, xs_t, vel_t, TAU_T, acc_t)
        # x+ = x (+) h/6 (k1 + 2 k2 + 2 k3 + k4);  v+ = v + h/6 (a1 + 2 a2 + 2 a3 + a4)
        _combine(work, h, X, V)

