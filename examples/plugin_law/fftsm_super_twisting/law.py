r"""A super-twisting sliding-mode law (Levant's second-order sliding mode) as an fftsm plug-in.

.. math::
    s = e_2 + \lambda e_1, \qquad
    \tau = C_0\dot q + H_0\left(\ddot q_d - \lambda e_2 + v\right), \\
    v = -k_1 |s|^{1/2} \operatorname{sign}(s) + w, \qquad \dot w = -k_2 \operatorname{sign}(s)

element-wise, ``e1 = q - q_d`` (rad), ``e2 = qdot - qdot_d`` (rad/s). On the nominal model the
surface obeys :math:`\dot s = v + \rho` with :math:`\rho` the model error and the disturbance as
an acceleration: with :math:`|\dot\rho| \le L` the gains :math:`k_2 > L`, :math:`k_1 \approx
1.5\sqrt{L}` bring ``s`` and :math:`\dot s` to 0 in finite time, with a continuous torque (the
sign acts through the integral ``w``); then ``e1`` decays as :math:`e^{-\lambda t}`.

``w`` (rad/s^2) is advanced over the step that ends now (explicit Euler with this step's
``sign(s)`` and ``dt`` s, the way the paper's law advances its adaptive estimates), then used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.control import LawOutput, regressor
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import SearchRange
from fftsm_controller.law.step_checks import check_step_inputs, check_torque, checked_n_joints

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]


@dataclass(frozen=True)
class SuperTwistingGains:
    """The gains of :class:`SuperTwistingController` (each finite and > 0).

    Defaults for the paper scenario: ``ln(100)/lam = 0.58 s`` from 0.1 rad to 1e-3 rad on the
    surface; ``k2 = 11`` and ``k1 = 1.5 sqrt(10) ~ 4.7`` for a perturbation rate up to
    ``L = 10 rad/s^3``. The ``search`` metadata is ``fftsm tune``'s range (log scale).
    """

    #: surface slope lambda (1/s)
    lam: float = field(default=8.0, metadata={'search': SearchRange(0.1, 1000.0, tuned=True)})
    #: gain of the square-root term (rad^0.5 s^-1.5)
    k1: float = field(default=4.7, metadata={'search': SearchRange(0.01, 1e3, tuned=True)})
    #: gain of the integral term (rad/s^3)
    k2: float = field(default=11.0, metadata={'search': SearchRange(0.01, 1e4, tuned=True)})

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, float | int) and math.isfinite(value) and value > 0.0):
                raise LawError(f'{f.name}={value!r} must be a finite number > 0')


class SuperTwistingController:
    """Super-twisting sliding-mode control on the linear surface s = e2 + lam e1.

    In :class:`LawOutput`: ``u_eq = C0qdot + H0 (qddot_d - lam e2)``, ``u_sw = H0 v``,
    ``u_ad = 0``, ``s_bar = s``, ``c_hat = 0`` (no adaptive estimates), ``Theta`` the
    regressor of eq. (23) for reference.
    """

    #: The gains record type (the plug-in interface: fftsm_controller.law.plugins.LawPlugin).
    gains_type = SuperTwistingGains

    def __init__(self, gains: SuperTwistingGains | None = None, n_joints: int = 7) -> None:
        self.n = checked_n_joints(n_joints)
        self.gains = SuperTwistingGains() if gains is None else gains
        self._w: Vector = np.zeros(self.n)

    @property
    def gains(self) -> SuperTwistingGains:
        """The gains in use (assigning a new set takes effect at the next step)."""
        return self._gains

    @gains.setter
    def gains(self, gains: object) -> None:  # (as ControlLaw's: any object, checked)
        if not isinstance(gains, SuperTwistingGains):
            raise LawError(f'gains must be a SuperTwistingGains record, got '
                           f'{type(gains).__name__}')
        self._gains = gains

    @property
    def w(self) -> Vector:
        """The integral term w (rad/s^2), a copy."""
        return self._w.copy()

    def reset(self) -> None:
        """w back to 0."""
        self._w = np.zeros(self.n)

    def step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
             H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        """One control step (``dt`` s since the previous one; 0 at the first).

        Raises:
            LawError: wrong shapes, non-finite inputs, ``dt < 0``; ``w`` is then untouched.
        """
        check_step_inputs(self.n, q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        g = self._gains
        e1 = q - q_d
        e2 = qdot - qdot_d
        s = e2 + g.lam * e1
        sign_s = np.sign(s)
        w = self._w - g.k2 * dt * sign_s
        v = -g.k1 * np.sqrt(np.abs(s)) * sign_s + w
        u_eq = C0qdot + H0.dot(qddot_d - g.lam * e2)
        u_sw = H0.dot(v)
        tau = u_eq + u_sw
        check_torque(tau, e1, e2)
        self._w = w
        return LawOutput(tau, u_eq, u_sw, np.zeros(self.n), e1, e2, s, s.copy(), np.zeros(3),
                         regressor(q, qdot))
