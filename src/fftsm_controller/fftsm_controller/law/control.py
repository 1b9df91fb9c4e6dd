"""The NFSMS control law, eqs. (20)-(23), and the adaptive law, eq. (24) (docs/control_law.md 3-4).

The nominal model terms arrive as arrays: ``H0`` (n x n, kg*m^2) and ``C0qdot`` (n, N*m). Torques
are in N*m, angles in rad, rates in rad/s, time in s.

The reaching law (22) and the adaptive law (23)-(24) do not depend on the surface beyond its
value ``s`` and the rate ``phi_dot`` of its error part, so they are written once, in
:class:`AdaptiveSlidingModeController`, for any surface ``s = e2 + phi(e1)``;
:class:`NfsmsController` is that controller on the NFSMS of eq. (7). The comparison laws of
:mod:`fftsm_controller.law.comparison` put other surfaces into the same controller. The
compiled step is :mod:`~fftsm_controller.law.control_kernels`, the input checks
:mod:`~fftsm_controller.law.step_checks`, the batch of many runs' controllers
:mod:`~fftsm_controller.law.batch`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.control_kernels import (
    _E1,
    _E2,
    _GAMMA1,
    _GAMMA2,
    _GAMMA3,
    _LAW_ROWS,
    _N_CONSTANTS,
    _PS_LARGE,
    _PW_UNIT,
    _SS_M,
    _SS_N,
    _SS_R,
    _SURFACE,
    _TARGET_DEN,
    _TAU,
    _TWO_EPS2,
    _U_AD,
    _U_EQ,
    _U_SW,
    _nfsms_law_kernel,
    _reaching_adaptive_kernel,
)
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.step_checks import (
    check_step_finite,
    check_step_shapes,
    check_torque,
    checked_n_joints,
)
from fftsm_controller.law.surface import _S, _S_BAR, NfsmsSurface, exponent_table, per_joint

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
        self._switched = np.empty(self.n, dtype=np.bool_)  # the kernel's scratch, every step
        self.gains = gains
        self._compile()

    def _compile(self) -> None:
        """Run the kernels once on zeros, so that they are compiled (or loaded from numba's
        cache: about 0.2 s) now, not at the first state. Nothing of the law changes."""
        z = np.zeros(self.n)
        try:
            surf = self._surface.evaluate(z, z)
            _reaching_adaptive_kernel(z, z, z, np.eye(self.n), z, z, z, surf.s, surf.phi_dot,
                                      self._c_hat.copy(), np.zeros(3), self.adaptive,
                                      self._constants, self._rho, np.empty((4, self.n)),
                                      np.empty(3), np.empty(3))
            if self._nfsms_constants is not None:
                _nfsms_law_kernel(z, z, z, z, z, np.eye(self.n), z, self._c_hat.copy(),
                                  np.zeros(3), self.adaptive, self._constants,
                                  self._nfsms_constants, self._kappa, self._rho,
                                  np.empty((_LAW_ROWS, self.n)),
                                  np.empty(self.n, dtype=np.bool_), np.empty(3), np.empty(3))
        except ArithmeticError:  # gains the law cannot evaluate: step says so, with the state
            pass

    @property
    def gains(self) -> Gains:
        """The gains in use (assigning a new set takes effect at the next step)."""
        return self._gains

    @gains.setter
    def gains(self, gains: object) -> None:  # (any object: one that is not a Gains is refused)
        if not isinstance(gains, Gains):
            raise LawError(f'gains must be a Gains record, got {type(gains).__name__}')
        g = gains
        surface = self._surface_factory(g)
        # The per-joint scales (one entry for every joint, or n): refused here, with n, before
        # anything of the law changes.
        kappa = per_joint(g.k_joint, self.n, 'k_joint')
        rho = per_joint(g.gamma_joint, self.n, 'gamma_joint')
        # Derived constants of eqs. (22)-(24) (each the same expression the equations give).
        k = np.empty(_N_CONSTANTS)
        # The exponents (ps, pw) of eq. (22) for ||e1|| > 1, < 1 and == 1.
        k[_PS_LARGE:_PW_UNIT + 1] = exponent_table(g.alpha2, g.beta2)
        k[_SS_M], k[_SS_N], k[_SS_R] = g.ss_m, g.ss_n, g.ss_r
        k[_GAMMA1], k[_GAMMA2], k[_GAMMA3] = g.gamma1, g.gamma2, g.gamma3
        k[_TWO_EPS2] = 2.0 * g.eps_n ** 2
        k[_TARGET_DEN:] = 2.0 * g.eps_n ** 2 * np.asarray(g.upsilon)
        self._constants = k
        self._neg_rate = -np.asarray(g.eta) * np.asarray(g.upsilon)
        self._decay_dt = math.nan  # dt of the cached decay factor 1 - exp(-eta upsilon dt)
        self._decay = np.zeros(3)
        self._gains = g
        self._surface = surface
        self._kappa, self._rho = kappa, rho
        # The NFSMS surface's constants: its steps take the one-call kernel.
        self._nfsms_constants = surface.constants if isinstance(surface, NfsmsSurface) \
            else None

    @property
    def c_hat(self) -> Vector:
        """A copy of the adaptive estimates of ``[c1^2, c2^2, c3^2]`` (eq. (24))."""
        return self._c_hat.copy()

    def reset(self, c_hat0: Vector | None = None) -> None:
        """Return the adaptive state of eq. (24) to ``c_hat0`` (default: the
        constructor's, else 0)."""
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

    def _decay_factor(self, dt: float) -> Vector:
        r"""``1 - exp(-eta_i upsilon_i dt)``: the factor of the adaptive law eq. (24) over ``dt``.

        .. math::
            \dot{\hat c}_m = \eta\left(\frac{\Theta \|s\|^2}{2\varepsilon_N^2}
                             - \upsilon \hat c_m\right)

        For ``Theta`` and ``||s||`` held over the step this is a linear ODE per component (rate
        ``r = eta_i upsilon_i``) with the exact solution the kernel applies (zero-order hold,
        exact for any ``dt >= 0``):

        .. math::
            \hat c(t+dt) = \hat c(t) + \left(\frac{\Theta_i \|s\|^2}
                           {2\varepsilon_N^2\upsilon_i} - \hat c(t)\right)
                           \left(1 - e^{-r\,dt}\right)
        """
        if dt != self._decay_dt:
            self._decay = -np.expm1(self._neg_rate * dt)
            self._decay_dt = dt
        return self._decay

    def step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
             H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        r"""One control step: eqs. (20)-(23), then eq. (24) advanced by ``dt`` (s).

        .. math::
            \tau = u_{eq} + u_{sw} + u_{ad} \qquad \text{eq. (20)}

            u_{eq} = C_0\dot q + H_0\left(\ddot q_d - \dot\phi(e_1, e_2)\right),\quad
            \dot\phi = N(e_1)(k_a\dot S_c + k_b\dot S_z) + \dot N(e_1)(k_a S_c + k_b S_z)
            \qquad \text{eq. (21)}

            u_{sw} = -H_0 N_s(s) R\left(\gamma_1 \mathrm{sig}^{p_s}(s)
                     + \gamma_2 \mathrm{sig}^{p_w}(s) + \gamma_3 s\right) \qquad \text{eq. (22)}

            u_{ad} = -H_0 \frac{\hat c_m^T\Theta}{2\varepsilon_N^2} s \qquad \text{eq. (23)}

        (``phi_dot`` is the surface's: the NFSMS form above for :class:`NfsmsController`.)
        ``R = diag(rho)`` holds the per-joint reaching scales of ``gamma_joint`` (the identity
        for the paper's law; docs/control_law.md, "Per-joint gains"), and the surface's
        ``k_a, k_b`` are scaled per joint by ``k_joint`` alike.
        ``(p_s, p_w)`` switch on ``||e1||`` as printed (misprint 6). The adaptive estimates are
        first advanced over the step that ends now (``dt`` since the previous step, with this
        step's ``Theta`` and ``||s||`` held), and ``u_ad`` uses the advanced value; ``dt = 0``
        leaves them unchanged, so a repeated call returns the same command.

        Raises:
            LawError: wrong shapes, non-finite inputs, ``dt < 0``; the state is untouched.
        """
        check_step_shapes(self.n, q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        try:
            return self._step(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        except ArithmeticError as err:  # extreme but admissible gains (e.g. eps_n^2 == 0)
            raise LawError(f'the law cannot be evaluated with these gains '
                           f'({type(err).__name__}: {err}); got e1={q - q_d!r}') from err

    def _step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
              H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        """The body of :meth:`step` after its shape checks; the adaptive state changes last.

        The finiteness of the inputs comes from the kernel's sum of their squares (a
        non-finite input makes it non-finite); only then are they checked one by one, for the
        message (a sum that overflowed on finite inputs beyond 1e154 passes that check).
        The NFSMS surface is evaluated in the same kernel call (:func:`_nfsms_law_kernel`),
        any other surface by its ``evaluate`` first."""
        decay = self._decay_factor(dt) if self.adaptive else self._decay
        n = self.n
        c_hat = np.empty(3)
        Theta = np.empty(3)
        if self._nfsms_constants is not None:
            out = np.empty((_LAW_ROWS, n))
            inputs_norm2 = _nfsms_law_kernel(
                q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, self._c_hat, decay, self.adaptive,
                self._constants, self._nfsms_constants, self._kappa, self._rho, out,
                self._switched, c_hat, Theta)
            e1, e2, s, s_bar = out[_E1], out[_E2], out[_SURFACE + _S], out[_SURFACE + _S_BAR]
        else:
            e1 = q - q_d
            e2 = qdot - qdot_d
            surf = self._surface.evaluate(e1, e2)
            out = np.empty((4, n))
            inputs_norm2 = _reaching_adaptive_kernel(
                q, qdot, qddot_d, H0, C0qdot, e1, e2, surf.s, surf.phi_dot, self._c_hat,
                decay, self.adaptive, self._constants, self._rho, out, c_hat, Theta)
            s, s_bar = surf.s, surf.s_bar
        if not math.isfinite(inputs_norm2):
            check_step_finite(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot)
        tau = out[_TAU]
        check_torque(tau, e1, e2)
        self._c_hat = c_hat
        return LawOutput(tau, out[_U_EQ], out[_U_SW], out[_U_AD], e1, e2, s, s_bar,
                         c_hat.copy(), Theta)


class NfsmsController(AdaptiveSlidingModeController):
    """The adaptive NFSMS controller: eqs. (20)-(24) on the surface of eq. (7).

    ``adaptive=False`` gives the proposed law without its adaptive term (``u_ad = 0``,
    ``c_hat`` constant), the comparison ``nfsms_no_adaptive``.
    """

    def __init__(self, gains: Gains, n_joints: int = 7,
                 c_hat0: Vector | None = None, adaptive: bool = True) -> None:
        super().__init__(gains, NfsmsSurface, n_joints, c_hat0, adaptive)

