"""The NFSMS control law, eqs. (20)-(23), and the adaptive law, eq. (24) (CONTROL_LAW.md 3-4).

The nominal model terms arrive as arrays: ``H0`` (n x n, kg*m^2) and ``C0qdot`` (n, N*m). Torques
are in N*m, angles in rad, rates in rad/s, time in s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.surface import NfsmsSurface, exponent_switch, n_factor, sig

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]


class LawOutput(NamedTuple):
    """One control step: the torque and every part of it (arrays are fresh, never reused)."""

    tau: Vector  #: total joint torque, eq. (20) (N*m)
    u_eq: Vector  #: equivalent control, eq. (21) (N*m)
    u_sw: Vector  #: switching (reaching) control, eq. (22) (N*m)
    u_ad: Vector  #: adaptive control, eq. (23) (N*m)
    e1: Vector  #: position error q - q_d (rad)
    e2: Vector  #: velocity error qdot - qdot_d (rad/s)
    s: Vector  #: NFSMS, eq. (7) (rad/s)
    s_bar: Vector  #: unswitched surface, eq. (16) (rad/s)
    c_hat: Vector  #: adaptive estimates after this step's update, eq. (24)
    Theta: Vector  #: regressor [1, ||q||^2, ||qdot||^4] of eq. (23)


def regressor(q: Vector, qdot: Vector) -> Vector:
    r"""The regressor of eq. (23) as Assumption 1 implies it (misprint 4).

    .. math:: \Theta = [1,\ \|q\|^2,\ \|\dot q\|^4]^T
    """
    qq = float(q @ q)
    vv = float(qdot @ qdot)
    return np.array([1.0, qq, vv * vv])


def adaptive_update(c_hat: Vector, Theta: Vector, s_norm2: float, gains: Gains,
                    dt: float) -> Vector:
    r"""Integrate the adaptive law eq. (24) over ``dt`` with ``Theta`` and ``||s||^2`` held.

    .. math::
        \dot{\hat c}_m = \eta\left(\frac{\Theta \|s\|^2}{2\varepsilon_N^2}
                         - \upsilon \hat c_m\right)

    For held inputs this is a linear ODE per component (rate ``r = eta_i upsilon_i``) with the
    exact solution used here (zero-order-hold discretisation, exact for any ``dt >= 0``):

    .. math::
        \hat c(t+dt) = \hat c(t) + \left(\frac{\Theta_i \|s\|^2}{2\varepsilon_N^2\upsilon_i}
                       - \hat c(t)\right)\left(1 - e^{-r\,dt}\right)
    """
    eta = np.asarray(gains.eta)
    ups = np.asarray(gains.upsilon)
    target = Theta * s_norm2 / (2.0 * gains.eps_n ** 2 * ups)
    result: Vector = c_hat + (target - c_hat) * -np.expm1(-eta * ups * dt)
    return result


class NfsmsController:
    """The adaptive NFSMS controller: eqs. (20)-(24) with the adaptive estimates as its state.

    ``step`` is the one update path: it validates its inputs, then computes the torque for the
    given state and reference and advances ``c_hat`` by that step's ``dt``. A gains set given to
    :attr:`gains` takes effect at the next ``step``.
    """

    def __init__(self, gains: Gains, n_joints: int = 7,
                 c_hat0: Vector | None = None) -> None:
        if n_joints < 1:
            raise LawError(f'n_joints must be >= 1, got {n_joints!r}')
        self.n = n_joints
        self._c_hat0 = self._checked_c_hat(c_hat0)
        self._c_hat = self._c_hat0.copy()
        self.gains = gains

    @property
    def gains(self) -> Gains:
        """The gains in use (assigning a new set takes effect at the next step)."""
        return self._gains

    @gains.setter
    def gains(self, gains: Gains) -> None:
        if not isinstance(gains, Gains):
            raise LawError(f'gains must be a Gains record, got {type(gains).__name__}')
        self._gains = gains
        self._surface = NfsmsSurface(gains)

    @property
    def c_hat(self) -> Vector:
        """A copy of the adaptive estimates of ``[c1^2, c2^2, c3^2]`` (eq. (24))."""
        return self._c_hat.copy()

    def reset(self, c_hat0: Vector | None = None) -> None:
        """Return the adaptive state to ``c_hat0`` (default: the constructor's, else 0)."""
        if c_hat0 is not None:
            self._c_hat0 = self._checked_c_hat(c_hat0)
        self._c_hat = self._c_hat0.copy()

    @staticmethod
    def _checked_c_hat(c_hat0: Vector | None) -> Vector:
        if c_hat0 is None:
            return np.zeros(3)
        value = np.array(c_hat0, dtype=np.float64)
        if value.shape != (3,) or not np.isfinite(value).all():
            raise LawError(f'c_hat0 must be 3 finite numbers, got {c_hat0!r}')
        return value

    def _check(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
               H0: Matrix, C0qdot: Vector, dt: float) -> None:
        n = self.n
        for name, x in (('q', q), ('qdot', qdot), ('q_d', q_d), ('qdot_d', qdot_d),
                        ('qddot_d', qddot_d), ('C0qdot', C0qdot)):
            if np.shape(x) != (n,):
                raise LawError(f'{name} must have shape ({n},), got {np.shape(x)}')
        if np.shape(H0) != (n, n):
            raise LawError(f'H0 must have shape ({n}, {n}), got {np.shape(H0)}')
        if not math.isfinite(dt) or dt < 0.0:
            raise LawError(f'dt must be finite and >= 0 s, got {dt!r}')
        for name, x in (('q', q), ('qdot', qdot), ('q_d', q_d), ('qdot_d', qdot_d),
                        ('qddot_d', qddot_d), ('C0qdot', C0qdot), ('H0', H0)):
            if not np.isfinite(x).all():
                raise LawError(f'{name} must be finite, got {np.asarray(x)!r}')

    def step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
             H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        r"""One control step: eqs. (20)-(23), then eq. (24) advanced by ``dt`` (s).

        .. math::
            \tau = u_{eq} + u_{sw} + u_{ad} \qquad \text{eq. (20)}

            u_{eq} = C_0\dot q + H_0\left(\ddot q_d - N(e_1)(k_a\dot S_c + k_b\dot S_z)
                     - \dot N(e_1)(k_a S_c + k_b S_z)\right) \qquad \text{eq. (21)}

            u_{sw} = -H_0 N_s(s)\left(\gamma_1 \mathrm{sig}^{p_s}(s)
                     + \gamma_2 \mathrm{sig}^{p_w}(s) + \gamma_3 s\right) \qquad \text{eq. (22)}

            u_{ad} = -H_0 \frac{\hat c_m^T\Theta}{2\varepsilon_N^2} s \qquad \text{eq. (23)}

        ``(p_s, p_w)`` switch on ``||e1||`` as printed (misprint 6). The adaptive estimates are
        first advanced over the step that ends now (``dt`` since the previous step, with this
        step's ``Theta`` and ``||s||`` held), and ``u_ad`` uses the advanced value; ``dt = 0``
        leaves them unchanged, so a repeated call returns the same command.

        Raises:
            LawError: wrong shapes, non-finite inputs, ``dt < 0``; the state is untouched.
        """
        self._check(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        g = self._gains
        e1 = q - q_d
        e2 = qdot - qdot_d
        surf = self._surface.evaluate(e1, e2)
        s = surf.s
        s_norm2 = float(s @ s)
        ps, pw = exponent_switch(math.sqrt(float(e1 @ e1)), g.alpha2, g.beta2)
        Ns = n_factor(math.sqrt(s_norm2), g.ss_m, g.ss_n, g.ss_r)
        reach = Ns * (g.gamma1 * sig(s, ps) + g.gamma2 * sig(s, pw) + g.gamma3 * s)

        Theta = regressor(q, qdot)
        c_hat = adaptive_update(self._c_hat, Theta, s_norm2, g, dt)
        ad_gain = float(c_hat @ Theta) / (2.0 * g.eps_n ** 2)

        u_eq = C0qdot + H0 @ (qddot_d - surf.phi_dot)
        u_sw = -(H0 @ reach)
        u_ad = -(H0 @ (ad_gain * s))
        tau = u_eq + u_sw + u_ad
        if not np.isfinite(tau).all():
            raise LawError(f'the law produced a non-finite torque {tau!r} for e1={e1!r}, '
                           f'e2={e2!r}')
        self._c_hat = c_hat
        return LawOutput(tau, u_eq, u_sw, u_ad, e1, e2, s, surf.s_bar, c_hat.copy(), Theta)
