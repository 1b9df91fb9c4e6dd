"""The NFSMS control law, eqs. (20)-(23), and the adaptive law, eq. (24) (docs/control_law.md 3-4).

The nominal model terms arrive as arrays: ``H0`` (n x n, kg*m^2) and ``C0qdot`` (n, N*m). Torques
are in N*m, angles in rad, rates in rad/s, time in s.

The reaching law (22) and the adaptive law (23)-(24) do not depend on the surface beyond its
value ``s`` and the rate ``phi_dot`` of its error part, so they are written once, in
:class:`AdaptiveSlidingModeController`, for any surface ``s = e2 + phi(e1)``;
:class:`NfsmsController` is that controller on the NFSMS of eq. (7). The comparison laws of
:mod:`fftsm_controller.law.comparison` put other surfaces into the same controller.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.surface import NfsmsSurface, exponent_switch, n_factor, scalar_array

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
    s: Vector  #: sliding variable: the NFSMS of eq. (7) for the proposed law (rad/s)
    s_bar: Vector  #: the surface without its switch, eq. (16) (rad/s)
    c_hat: Vector  #: adaptive estimates after this step's update, eq. (24)
    Theta: Vector  #: regressor [1, ||q||^2, ||qdot||^4] of eq. (23)


class SurfaceEvaluation(Protocol):
    """What the reaching and adaptive laws need of a surface evaluation."""

    @property
    def s(self) -> Vector:
        """The surface value ``s = e2 + phi(e1)`` (rad/s)."""
        ...

    @property
    def s_bar(self) -> Vector:
        """The surface without its singularity-free switch (rad/s)."""
        ...

    @property
    def phi_dot(self) -> Vector:
        """The time derivative of ``phi(e1)`` along ``e1_dot = e2`` (rad/s^2)."""
        ...


class SlidingSurface(Protocol):
    """A sliding surface ``s = e2 + phi(e1)`` (the NFSMS, or a comparison surface)."""

    def evaluate(self, e1: Vector, e2: Vector) -> SurfaceEvaluation:
        """The surface and the rate of its error part at ``(e1 rad, e2 rad/s)``."""
        ...


#: Builds the surface for a gains set (called again whenever the gains change).
SurfaceFactory = Callable[[Gains], SlidingSurface]


def regressor(q: Vector, qdot: Vector) -> Vector:
    r"""The regressor of eq. (23) as Assumption 1 implies it (misprint 4).

    .. math:: \Theta = [1,\ \|q\|^2,\ \|\dot q\|^4]^T
    """
    qq = float(q.dot(q))
    vv = float(qdot.dot(qdot))
    return np.array([1.0, qq, vv * vv])


def check_step_inputs(n: int, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector,
                      qddot_d: Vector, H0: Matrix, C0qdot: Vector, dt: float) -> None:
    """The boundary checks of every law's ``step``: shapes, ``dt``, finiteness.

    Raises:
        LawError: naming the first offending input (shape, then ``dt``, then finiteness).
    """
    vectors = (('q', q), ('qdot', qdot), ('q_d', q_d), ('qdot_d', qdot_d),
               ('qddot_d', qddot_d), ('C0qdot', C0qdot))
    # One sum of squares is finite when every entry is (it can overflow only for entries
    # beyond 1e154, which the exact check below then lets through); the exact per-input
    # check runs only when it is not. (ndarray methods: half the cost of np.shape/np.dot.)
    total = 0.0
    for name, x in vectors:
        if type(x) is np.ndarray:
            if x.shape != (n,):
                raise LawError(f'{name} must have shape ({n},), got {x.shape}')
            total += x.dot(x)
        else:
            if np.shape(x) != (n,):
                raise LawError(f'{name} must have shape ({n},), got {np.shape(x)}')
            total += np.dot(x, x)
    if np.shape(H0) != (n, n):
        raise LawError(f'H0 must have shape ({n}, {n}), got {np.shape(H0)}')
    if not math.isfinite(dt) or dt < 0.0:
        raise LawError(f'dt must be finite and >= 0 s, got {dt!r}')
    flat = np.asarray(H0).reshape(-1)
    if math.isfinite(total + flat.dot(flat)):
        return
    for name, x in (*vectors, ('H0', H0)):
        if not np.isfinite(x).all():
            raise LawError(f'{name} must be finite, got {np.asarray(x)!r}')


def check_torque(tau: Vector, e1: Vector, e2: Vector) -> None:
    """Raise :class:`LawError` if the torque ``tau`` (N*m) is not finite."""
    if not math.isfinite(float(tau.dot(tau))) and not np.isfinite(tau).all():
        raise LawError(f'the law produced a non-finite torque {tau!r} for e1={e1!r}, '
                       f'e2={e2!r}')


def checked_n_joints(n_joints: int) -> int:
    """``n_joints`` if it is an integer >= 1, else :class:`LawError`."""
    try:
        n = operator.index(n_joints)
    except TypeError as err:
        raise LawError(f'n_joints must be an integer >= 1, got {n_joints!r}') from err
    if isinstance(n_joints, bool) or n < 1:
        raise LawError(f'n_joints must be >= 1, got {n_joints!r}')
    return n


class AdaptiveSlidingModeController:
    """Eqs. (20)-(24) on any surface ``s = e2 + phi(e1)``, the adaptive estimates as its state.

    ``surface`` builds the surface from the gains (:class:`~.surface.NfsmsSurface` gives the
    paper's controller, :class:`NfsmsController`). With ``adaptive=False`` the adaptive term
    is off: ``u_ad = 0`` and ``c_hat`` stays at its initial value.

    ``step`` is the one update path: it validates its inputs, then computes the torque for the
    given state and reference and advances ``c_hat`` by that step's ``dt``. A gains set given to
    :attr:`gains` takes effect at the next ``step``.
    """

    def __init__(self, gains: Gains, surface: SurfaceFactory, n_joints: int = 7,
                 c_hat0: Vector | None = None, adaptive: bool = True) -> None:
        self.n = checked_n_joints(n_joints)
        self.adaptive = bool(adaptive)
        self._surface_factory = surface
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
        g = gains
        surface = self._surface_factory(g)
        # Derived constants of eqs. (22)-(24) (each the same expression the equations give).
        self._p_reach = (exponent_switch(2.0, g.alpha2, g.beta2),  # ||e1|| > 1
                         exponent_switch(0.5, g.alpha2, g.beta2),  # ||e1|| < 1
                         exponent_switch(1.0, g.alpha2, g.beta2))  # ||e1|| == 1
        self._gamma = tuple(scalar_array(x) for x in (g.gamma1, g.gamma2, g.gamma3))
        self._two_eps2 = 2.0 * g.eps_n ** 2
        self._target_den = 2.0 * g.eps_n ** 2 * np.asarray(g.upsilon)
        self._neg_rate = -np.asarray(g.eta) * np.asarray(g.upsilon)
        self._decay_dt = math.nan  # dt of the cached decay factor 1 - exp(-eta upsilon dt)
        self._decay = np.zeros(3)
        self._gains = g
        self._surface = surface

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

    def _adapted(self, Theta: Vector, s_norm2: float, dt: float) -> Vector:
        r"""Integrate the adaptive law eq. (24) over ``dt`` with ``Theta`` and ``||s||^2`` held.

        .. math::
            \dot{\hat c}_m = \eta\left(\frac{\Theta \|s\|^2}{2\varepsilon_N^2}
                             - \upsilon \hat c_m\right)

        For held inputs this is a linear ODE per component (rate ``r = eta_i upsilon_i``) with
        the exact solution used here (zero-order hold, exact for any ``dt >= 0``):

        .. math::
            \hat c(t+dt) = \hat c(t) + \left(\frac{\Theta_i \|s\|^2}
                           {2\varepsilon_N^2\upsilon_i} - \hat c(t)\right)
                           \left(1 - e^{-r\,dt}\right)
        """
        if dt != self._decay_dt:
            self._decay = -np.expm1(self._neg_rate * dt)
            self._decay_dt = dt
        c_hat = self._c_hat
        result: Vector = c_hat + (Theta * s_norm2 / self._target_den - c_hat) * self._decay
        return result

    def step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
             H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        r"""One control step: eqs. (20)-(23), then eq. (24) advanced by ``dt`` (s).

        .. math::
            \tau = u_{eq} + u_{sw} + u_{ad} \qquad \text{eq. (20)}

            u_{eq} = C_0\dot q + H_0\left(\ddot q_d - \dot\phi(e_1, e_2)\right),\quad
            \dot\phi = N(e_1)(k_a\dot S_c + k_b\dot S_z) + \dot N(e_1)(k_a S_c + k_b S_z)
            \qquad \text{eq. (21)}

            u_{sw} = -H_0 N_s(s)\left(\gamma_1 \mathrm{sig}^{p_s}(s)
                     + \gamma_2 \mathrm{sig}^{p_w}(s) + \gamma_3 s\right) \qquad \text{eq. (22)}

            u_{ad} = -H_0 \frac{\hat c_m^T\Theta}{2\varepsilon_N^2} s \qquad \text{eq. (23)}

        (``phi_dot`` is the surface's: the NFSMS form above for :class:`NfsmsController`.)
        ``(p_s, p_w)`` switch on ``||e1||`` as printed (misprint 6). The adaptive estimates are
        first advanced over the step that ends now (``dt`` since the previous step, with this
        step's ``Theta`` and ``||s||`` held), and ``u_ad`` uses the advanced value; ``dt = 0``
        leaves them unchanged, so a repeated call returns the same command.

        Raises:
            LawError: wrong shapes, non-finite inputs, ``dt < 0``; the state is untouched.
        """
        check_step_inputs(self.n, q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        try:
            return self._step(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        except ArithmeticError as err:  # extreme but admissible gains (e.g. eps_n^2 == 0)
            raise LawError(f'the law cannot be evaluated with these gains '
                           f'({type(err).__name__}: {err}); got e1={q - q_d!r}') from err

    def _step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
              H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        """The body of :meth:`step` after its checks; the adaptive state changes last."""
        g = self._gains
        e1 = q - q_d
        e2 = qdot - qdot_d
        surf = self._surface.evaluate(e1, e2)
        s = surf.s
        s_norm2 = float(s.dot(s))
        norm_e1 = math.sqrt(float(e1.dot(e1)))
        large, small, unit = self._p_reach
        ps, pw = large if norm_e1 > 1.0 else small if norm_e1 < 1.0 else unit
        Ns = n_factor(math.sqrt(s_norm2), g.ss_m, g.ss_n, g.ss_r)
        gamma1, gamma2, gamma3 = self._gamma
        abs_s = np.abs(s)
        sign_s = np.sign(s)
        reach = Ns * (gamma1 * (abs_s ** ps * sign_s) + gamma2 * (abs_s ** pw * sign_s)
                      + gamma3 * s)

        Theta = regressor(q, qdot)
        u_eq = C0qdot + H0.dot(qddot_d - surf.phi_dot)
        u_sw = -H0.dot(reach)
        if self.adaptive:
            c_hat = self._adapted(Theta, s_norm2, dt)
            ad_gain = float(c_hat.dot(Theta)) / self._two_eps2
            u_ad = -H0.dot(ad_gain * s)
        else:
            c_hat = self._c_hat
            u_ad = np.zeros(self.n)
        tau = u_eq + u_sw + u_ad
        check_torque(tau, e1, e2)
        self._c_hat = c_hat
        return LawOutput(tau, u_eq, u_sw, u_ad, e1, e2, s, surf.s_bar, c_hat.copy(), Theta)


class NfsmsController(AdaptiveSlidingModeController):
    """The adaptive NFSMS controller: eqs. (20)-(24) on the surface of eq. (7).

    ``adaptive=False`` gives the proposed law without its adaptive term (``u_ad = 0``,
    ``c_hat`` constant), the comparison ``nfsms_no_adaptive``.
    """

    def __init__(self, gains: Gains, n_joints: int = 7,
                 c_hat0: Vector | None = None, adaptive: bool = True) -> None:
        super().__init__(gains, NfsmsSurface, n_joints, c_hat0, adaptive)
