"""The compiled kernels of the control law, eqs. (20)-(24) (docs/control_law.md 3-4,
docs/performance.md): the reaching and adaptive laws for any surface value, the NFSMS
controller's whole step in one call, and that step over the rows of a batch.

The kernels fill preallocated blocks whose rows and constants are named here (``_TAU`` ...,
``_PS_LARGE`` ...):
:class:`~fftsm_controller.law.control.AdaptiveSlidingModeController` sets the constants with
its gains, :class:`~fftsm_controller.law.batch.LawBatch` stacks those of many controllers.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.surface import (
    _PHI_DOT,
    _S,
    _nfsms_kernel,
    n_factor,
    sig,
    switched_exponents,
)
from fftsm_msgs_py.jit import kernel

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]


# The constants of _reaching_adaptive_kernel, in this order (set with the gains).
_PS_LARGE, _PW_LARGE, _PS_SMALL, _PW_SMALL, _PS_UNIT, _PW_UNIT, _SS_M, _SS_N, _SS_R, _GAMMA1, \
    _GAMMA2, _GAMMA3, _TWO_EPS2, _TARGET_DEN = range(14)  # _TARGET_DEN: 3 entries
_N_CONSTANTS = _TARGET_DEN + 3
#: Rows of the kernel's vector output block (LawOutput's fields).
_TAU, _U_EQ, _U_SW, _U_AD = range(4)


@kernel
def _reaching_adaptive_kernel(q: Vector, qdot: Vector, qddot_d: Vector, H0: Matrix,
                              C0qdot: Vector, e1: Vector, e2: Vector, s: Vector,
                              phi_dot: Vector, c_hat: Vector, decay: Vector, adaptive: bool,
                              c: Vector, rho: Vector, out: Matrix, c_new: Vector,
                              Theta: Vector) -> float:
    """Eqs. (20)-(24) for a surface value ``s`` and rate ``phi_dot``: fills ``out`` (rows
    _TAU, _U_EQ, _U_SW, _U_AD), ``c_new`` (the advanced estimates) and ``Theta``. ``decay`` is
    ``1 - exp(-eta upsilon dt)``; ``c`` holds the constants (_PS_LARGE ... _TARGET_DEN); joint
    j's reaching law is scaled by ``rho_j`` (``gamma_joint``, one entry a joint).
    Returns the sum of the squares of every input vector and matrix (finite when they are)."""
    n = s.shape[0]
    s_norm2 = 0.0
    e1_norm2 = 0.0
    qq = 0.0
    vv = 0.0
    rest = 0.0  # the other inputs' squares, for the finiteness check
    for i in range(n):
        s_norm2 += s[i] * s[i]
        e1_norm2 += e1[i] * e1[i]
        qq += q[i] * q[i]
        vv += qdot[i] * qdot[i]
        rest += e2[i] * e2[i] + qddot_d[i] * qddot_d[i] + C0qdot[i] * C0qdot[i]
        for j in range(n):
            rest += H0[i, j] * H0[i, j]
    # The exponents (ps, pw) of eq. (22), switched on ||e1|| as printed (misprint 6).
    ps, pw = switched_exponents(math.sqrt(e1_norm2), (c[_PS_LARGE], c[_PW_LARGE]),
                                (c[_PS_SMALL], c[_PW_SMALL]), (c[_PS_UNIT], c[_PW_UNIT]))
    # N_s(s), the fast factor of eq. (22) (n_factor).
    Ns = n_factor(math.sqrt(s_norm2), c[_SS_M], c[_SS_N], c[_SS_R])
    # The regressor of eq. (23) (misprint 4): [1, ||q||^2, ||qdot||^4].
    Theta[0], Theta[1], Theta[2] = 1.0, qq, vv * vv
    # Eq. (24) integrated over dt with Theta and ||s|| held (the exact solution, _adapted),
    # and the gain of eq. (23), c_hat^T Theta / (2 eps_N^2).
    # (A gain that underflowed to a zero denominator is an error, compiled or not.)
    if adaptive and (c[_TWO_EPS2] == 0.0 or c[_TARGET_DEN] == 0.0 or c[_TARGET_DEN + 1] == 0.0
                     or c[_TARGET_DEN + 2] == 0.0):
        raise ZeroDivisionError('float division by zero')
    ad_gain = 0.0
    for m in range(3):
        if adaptive:
            c_new[m] = c_hat[m] + (Theta[m] * s_norm2 / c[_TARGET_DEN + m] - c_hat[m]) \
                * decay[m]
            ad_gain += c_new[m] * Theta[m]
        else:
            c_new[m] = c_hat[m]
    if adaptive:
        ad_gain /= c[_TWO_EPS2]
    # The vectors H0 multiplies: qddot_d - phi_dot (eq. (21)), the reaching law of eq. (22)
    # and the adaptive direction of eq. (23).
    w = np.empty((3, n))
    gamma1, gamma2, gamma3 = c[_GAMMA1], c[_GAMMA2], c[_GAMMA3]
    for j in range(n):
        sj = s[j]
        w[0, j] = qddot_d[j] - phi_dot[j]
        w[1, j] = Ns * rho[j] * (gamma1 * sig(sj, ps) + gamma2 * sig(sj, pw) + gamma3 * sj)
        w[2, j] = ad_gain * sj
    for i in range(n):
        acc_eq = 0.0
        acc_sw = 0.0
        acc_ad = 0.0
        for j in range(n):
            h = H0[i, j]
            acc_eq += h * w[0, j]
            acc_sw += h * w[1, j]
            acc_ad += h * w[2, j]
        u_eq = C0qdot[i] + acc_eq  # eq. (21)
        u_sw = -acc_sw  # eq. (22)
        u_ad = -acc_ad if adaptive else 0.0  # eq. (23)
        out[_U_EQ, i] = u_eq
        out[_U_SW, i] = u_sw
        out[_U_AD, i] = u_ad
        out[_TAU, i] = u_eq + u_sw + u_ad  # eq. (20)
    return e1_norm2 + qq + vv + rest


#: Rows of :func:`_nfsms_law_kernel`'s block: the outputs (_TAU ... _U_AD), the errors, then
#: the surface's rows (``_SURFACE + surface._S`` ... ``_SURFACE + surface._PHI_DOT``).
_E1, _E2, _SURFACE = 4, 5, 6
_LAW_ROWS = _SURFACE + 7


@kernel
def _nfsms_law_kernel(q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
                      H0: Matrix, C0qdot: Vector, c_hat: Vector, decay: Vector, adaptive: bool,
                      c: Vector, c_surface: Vector, kappa: Vector, rho: Vector, out: Matrix,
                      switched: NDArray[np.bool_], c_new: Vector, Theta: Vector) -> float:
    """One step of the NFSMS controller in one call: ``e1 = q - q_d``, ``e2 = qdot - qdot_d``
    (rows _E1, _E2 of ``out``), the surface of eqs. (7)-(19) (``_nfsms_kernel``, rows from
    _SURFACE, constants ``c_surface``, per-joint scales ``kappa``), then eqs. (20)-(24)
    (:func:`_reaching_adaptive_kernel`, rows _TAU ... _U_AD, constants ``c``, per-joint scales
    ``rho``). Returns that kernel's sum of squares."""
    for i in range(q.shape[0]):
        out[_E1, i] = q[i] - q_d[i]
        out[_E2, i] = qdot[i] - qdot_d[i]
    e1, e2 = out[_E1], out[_E2]
    surface = out[_SURFACE:]
    _nfsms_kernel(e1, e2, c_surface, kappa, surface, switched)
    return _reaching_adaptive_kernel(q, qdot, qddot_d, H0, C0qdot, e1, e2, surface[_S],
                                     surface[_PHI_DOT], c_hat, decay, adaptive, c, rho,
                                     out[:_E1], c_new, Theta)


@kernel
def _nfsms_law_rows(q: Matrix, qdot: Matrix, q_d: Matrix, qdot_d: Matrix, qddot_d: Matrix,
                    H0: NDArray[np.float64], C0qdot: Matrix, c_hat: Matrix, decay: Matrix,
                    adaptive: NDArray[np.bool_], c: Matrix, c_surface: Matrix,
                    kappa: Matrix, rho: Matrix, out: NDArray[np.float64],
                    switched: NDArray[np.bool_], c_new: Matrix, Theta: Matrix,
                    norms: Vector) -> None:
    """:func:`_nfsms_law_kernel` for every row of a batch (row r of each array is run r;
    ``norms[r]`` is its return value)."""
    for r in range(q.shape[0]):
        norms[r] = _nfsms_law_kernel(q[r], qdot[r], q_d[r], qdot_d[r], qddot_d[r], H0[r],
                                     C0qdot[r], c_hat[r], decay[r], adaptive[r], c[r],
                                     c_surface[r], kappa[r], rho[r], out[r], switched[r],
                                     c_new[r], Theta[r])

