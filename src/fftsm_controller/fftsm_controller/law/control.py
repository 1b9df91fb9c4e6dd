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
from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.surface import (
    _PHI_DOT,
    _S,
    _S_BAR,
    NfsmsSurface,
    _nfsms_kernel,
    exponent_table,
    n_factor,
    per_joint,
    sig,
    switched_exponents,
)
from fftsm_msgs_py.finite import all_finite
from fftsm_msgs_py.jit import kernel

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


def check_step_shapes(n: int, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector,
                      qddot_d: Vector, H0: Matrix, C0qdot: Vector, dt: float,
                      rows: int | None = None) -> None:
    """The shape and ``dt`` checks of every law's ``step`` (with ``rows``: of a batch's,
    every array with that many rows first).

    Raises:
        LawError: naming the first offending input (shape, then ``dt``).
    """
    vector = (n,) if rows is None else (rows, n)
    matrix = (n, n) if rows is None else (rows, n, n)
    try:  # (arrays: one comparison each; anything else takes the loop below)
        fine = (q.shape == vector and qdot.shape == vector and q_d.shape == vector
                and qdot_d.shape == vector and qddot_d.shape == vector
                and C0qdot.shape == vector and H0.shape == matrix)
    except AttributeError:
        fine = False
    if not fine:
        for name, x in (('q', q), ('qdot', qdot), ('q_d', q_d), ('qdot_d', qdot_d),
                        ('qddot_d', qddot_d), ('C0qdot', C0qdot)):
            if np.shape(x) != vector:
                raise LawError(f'{name} must have shape {vector}, got {np.shape(x)}')
        if np.shape(H0) != matrix:
            raise LawError(f'H0 must have shape {matrix}, got {np.shape(H0)}')
    if not math.isfinite(dt) or dt < 0.0:
        raise LawError(f'dt must be finite and >= 0 s, got {dt!r}')


def check_step_finite(q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
                      H0: Matrix, C0qdot: Vector) -> None:
    """Raise :class:`LawError` naming the first input of ``step`` that is not finite."""
    for name, x in (('q', q), ('qdot', qdot), ('q_d', q_d), ('qdot_d', qdot_d),
                    ('qddot_d', qddot_d), ('C0qdot', C0qdot), ('H0', H0)):
        if not np.isfinite(x).all():
            raise LawError(f'{name} must be finite, got {np.asarray(x)!r}')


def check_step_inputs(n: int, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector,
                      qddot_d: Vector, H0: Matrix, C0qdot: Vector, dt: float) -> None:
    """The boundary checks of every law's ``step``: shapes, ``dt``, finiteness.

    Raises:
        LawError: naming the first offending input (shape, then ``dt``, then finiteness).
    """
    check_step_shapes(n, q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
    check_step_finite(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot)


def check_torque(tau: Vector, e1: Vector, e2: Vector) -> None:
    """Raise :class:`LawError` if the torque ``tau`` (N*m) is not finite."""
    if not all_finite(tau):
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
    def gains(self, gains: Gains) -> None:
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
    (:class:`NfsmsController`, adaptive or not): their gains' constants and their adaptive
    states are stacked, and every row is computed by the same compiled kernels as a single
    run's step, so row r equals what run r's own controller gives, bit for bit. A row that
    fails gets the :class:`LawError` its own controller would raise (``failed``) and keeps its
    state; the other rows go on.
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
        """A copy of every run's adaptive estimates, shape (batch, 3)."""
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


def batchable(law: object) -> bool:
    """Whether :class:`LawBatch` can step ``law`` (an NFSMS controller, adaptive or not)."""
    return isinstance(law, AdaptiveSlidingModeController) and \
        isinstance(law._surface, NfsmsSurface)
