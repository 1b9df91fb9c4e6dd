"""The true plant: a free-floating space manipulator integrated with Pinocchio.

The model is docs/control_law.md section 5.

Full model: a free-flyer base (6 DoF, unactuated) and the arm joints, no gravity. With
generalized velocity v = (v_b, qdot), Pinocchio's mass matrix M and bias b (nonLinearEffects):

.. math::

    M_{bb} a_b + M_{bm} \\ddot q + b_b = 0, \\qquad
    M_{mb} a_b + M_{mm} \\ddot q + b_m = \\tau + d

solved each stage with the articulated-body algorithm (ABA). Conventions (docs/plant.md):

* configuration x = (base position m, base quaternion [qx qy qz qw], q rad), Pinocchio's
  free-flyer layout; velocity v = (base twist in the base frame [vx vy vz m/s, wx wy wz rad/s],
  qdot rad/s); joint vectors are ordered as ``joint_names``;
* the configuration is stepped with ``pin.integrate`` (SE(3) exponential on the base);
* torques tau and d (N*m) are held constant over a call to :meth:`FreeFloatingPlant.step`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.finite import all_finite
from fftsm_msgs_py.free_flyer import arm_mismatch, free_flyer_model
from fftsm_msgs_py.jit import kernel
from fftsm_sim.errors import SimError
from fftsm_sim.uncertainty import Uncertainty

#: Integrators of :class:`FreeFloatingPlant` (choice and measurements: docs/plant.md).
INTEGRATORS: tuple[str, ...] = ('semi_implicit_euler', 'rk4')
#: The default integrator, chosen by accuracy per cost at dt = 1 ms (docs/plant.md).
DEFAULT_INTEGRATOR: str = 'rk4'
#: Base twist dimension and the free-flyer configuration size.
_NB = 6
_NQB = 7
_BASE_IDENTITY = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def build_free_floating_model(urdf: str, joint_names: Sequence[str] = JOINT_NAMES) -> pin.Model:
    """Parse ``urdf`` (XML text) under a free-flyer root joint, with zero gravity.

    Raises:
        SimError: if the URDF does not parse, or its moving joints are not exactly
            ``joint_names`` (each one-DoF).
    """
    try:
        model = free_flyer_model(urdf, 'the URDF')
        missing, extra = arm_mismatch(model, joint_names)
    except InterfaceError as err:
        raise SimError(str(err)) from err
    if missing or extra:
        raise SimError(
            f'the URDF joints must be exactly {list(joint_names)!r}: '
            f'missing {missing!r}, unexpected {extra!r}'
        )
    return model


@kernel
def _stage(k_prev: NDArray[np.float64], a_prev: NDArray[np.float64], v: NDArray[np.float64],
           c: float, dx: NDArray[np.float64], vel: NDArray[np.float64]) -> None:
    """One RK4 stage's inputs: the tangent step ``dx = c k_prev`` and ``vel = v + c a_prev``."""
    for j in range(v.shape[0]):
        dx[j] = k_prev[j] * c
        vel[j] = a_prev[j] * c + v[j]


@kernel
def _matvec(J: NDArray[np.float64], x: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out = J x`` (the stage's configuration rate in the tangent space at the start point)."""
    n = x.shape[0]
    for i in range(J.shape[0]):
        acc = 0.0
        for j in range(n):
            acc += J[i, j] * x[j]
        out[i] = acc


@kernel
def _combine(ks: NDArray[np.float64], acc: NDArray[np.float64], h: float,
             dx: NDArray[np.float64], v: NDArray[np.float64]) -> None:
    """The RK4 sums: ``dx = h/6 (k1 + 2 k2 + 2 k3 + k4)`` and ``v += h/6 (a1 + 2 a2 + 2 a3 +
    a4)``, each term in the order of the numpy expression it replaces."""
    sixth = h / 6.0
    for j in range(v.shape[0]):
        dx[j] = ((((ks[1, j] + ks[2, j]) * 2.0) + ks[0, j]) + ks[3, j]) * sixth
        v[j] += ((((acc[1, j] + acc[2, j]) * 2.0) + acc[0, j]) + acc[3, j]) * sixth


def _index(indices: Sequence[int]) -> slice | NDArray[np.intp]:
    """A slice when ``indices`` are consecutive and increasing, else an index array."""
    if all(b == a + 1 for a, b in zip(indices, indices[1:], strict=False)):
        return slice(indices[0], indices[0] + len(indices))
    return np.asarray(indices, dtype=np.intp)


class FreeFloatingPlant:
    """The free-floating manipulator, integrated on the configuration manifold.

    Args:
        urdf: the robot description (XML text); the free-flyer root is added here.
        uncertainty: how the true plant's inertial parameters differ from the URDF (``None``:
            the plant is the URDF robot).
        integrator: ``'rk4'`` (default, Runge-Kutta-Munthe-Kaas of order 4) or
            ``'semi_implicit_euler'``; see docs/plant.md for the accuracy/cost numbers.
        substeps: integrator steps per :meth:`step` call (>= 1).
        joint_names: the arm joints, in the order of every joint vector of this class.

    Raises:
        SimError: on a bad URDF, integrator or substeps.
    """

    def __init__(self, urdf: str, uncertainty: Uncertainty | None = None, *,
                 integrator: str = DEFAULT_INTEGRATOR, substeps: int = 1,
                 joint_names: Sequence[str] = JOINT_NAMES) -> None:
        if integrator not in INTEGRATORS:
            raise SimError(f'integrator must be one of {INTEGRATORS!r}, got {integrator!r}')
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise SimError(f'substeps must be an integer >= 1, got {substeps!r}')
        if uncertainty is not None and not isinstance(uncertainty, Uncertainty):
            raise SimError(f'uncertainty must be an Uncertainty or None, got {uncertainty!r}')
        self._joint_names = tuple(joint_names)
        nominal = build_free_floating_model(urdf, self._joint_names)
        model = nominal if uncertainty is None else uncertainty.apply(nominal, self._joint_names)
        self._model = model
        self._data = model.createData()
        self._integrator = integrator
        self._advance = self._rk4 if integrator == 'rk4' else self._semi_implicit_euler
        self._substeps = substeps
        self._n = len(self._joint_names)
        nv = model.nv
        self._iq = _index([model.joints[model.getJointId(j)].idx_q for j in self._joint_names])
        self._iv = _index([model.joints[model.getJointId(j)].idx_v for j in self._joint_names])
        # State and preallocated work buffers (step() allocates only what pin.integrate returns).
        self._x: NDArray[np.float64] = np.array(pin.neutral(model), dtype=np.float64)
        self._v = np.zeros(nv)
        self._time = 0.0
        self._tau_full = np.zeros(nv)  # generalized force: base entries stay 0 (unactuated)
        self._u = np.zeros(self._n)
        self._dx = np.zeros(nv)
        self._acc = np.zeros((4, nv))  # stage accelerations
        self._vel = np.zeros((4, nv))  # stage velocities
        self._ks = np.zeros((4, nv))  # stage configuration rates in the tangent space at x
        self.reset(np.zeros(self._n), np.zeros(self._n))

    # -- state ---------------------------------------------------------------------------------

    def reset(self, q: ArrayLike, qdot: ArrayLike, base_twist: ArrayLike | None = None) -> None:
        """Set the state: base pose identity, joints at ``q`` (rad), ``qdot`` (rad/s), time 0.

        Args:
            q: joint positions, rad, shape (n,).
            qdot: joint velocities, rad/s, shape (n,).
            base_twist: base twist in the base frame [vx vy vz (m/s), wx wy wz (rad/s)]; ``None``
                gives the zero-momentum twist ``v_b = -M_bb^-1 M_bm qdot``.

        Raises:
            SimError: on a wrong length or a non-finite entry.
        """
        q_arr = self._vector(q, 'q', self._n)
        qdot_arr = self._vector(qdot, 'qdot', self._n)
        twist = None if base_twist is None else self._vector(base_twist, 'base_twist', _NB)
        self._x[:_NQB] = _BASE_IDENTITY
        self._x[self._iq] = q_arr
        self._v[self._iv] = qdot_arr
        if twist is None:
            self._v[:_NB] = 0.0
            M = self._mass_matrix(self._x)
            self._v[:_NB] = -np.linalg.solve(M[:_NB, :_NB], M[:_NB, :] @ self._v)
        else:
            self._v[:_NB] = twist
        self._time = 0.0

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The arm joints, in the order of every joint vector."""
        return self._joint_names

    @property
    def model(self) -> pin.Model:
        """The plant's Pinocchio model (uncertainty applied). Do not modify."""
        return self._model

    @property
    def integrator(self) -> str:
        """The integrator name (one of :data:`INTEGRATORS`)."""
        return self._integrator

    @property
    def time(self) -> float:
        """Simulated time since the last :meth:`reset`, s."""
        return self._time

    @property
    def q(self) -> NDArray[np.float64]:
        """Joint positions, rad (a copy)."""
        return np.array(self._x[self._iq])

    @property
    def qdot(self) -> NDArray[np.float64]:
        """Joint velocities, rad/s (a copy)."""
        return np.array(self._v[self._iv])

    @property
    def base_pose(self) -> pin.SE3:
        """Base pose in the world frame (a new SE3; world = base pose at reset)."""
        return pin.XYZQUATToSE3(self._x[:_NQB])

    @property
    def base_twist(self) -> NDArray[np.float64]:
        """Base twist in the base frame [vx vy vz (m/s), wx wy wz (rad/s)] (a copy)."""
        return self._v[:_NB].copy()

    @property
    def configuration(self) -> NDArray[np.float64]:
        """Full configuration [x y z (m), qx qy qz qw, q (rad)] in model order (a copy)."""
        return self._x.copy()

    @property
    def velocity(self) -> NDArray[np.float64]:
        """Full velocity [base twist, qdot] in model order (a copy)."""
        return self._v.copy()

    # -- dynamics ------------------------------------------------------------------------------

    def step(self, tau: ArrayLike, d: ArrayLike, dt: float) -> None:
        """Advance by ``dt`` seconds with joint torque ``tau`` plus disturbance ``d`` held.

        Args:
            tau: commanded joint torques, N*m, shape (n,).
            d: disturbance joint torques, N*m, shape (n,).
            dt: step, s (finite, > 0); split into ``substeps`` integrator steps.

        Raises:
            SimError: on a wrong length, a non-finite entry or a bad ``dt``.
        """
        tau_arr = self._vector(tau, 'tau', self._n)
        d_arr = self._vector(d, 'd', self._n)
        if (isinstance(dt, bool) or not isinstance(dt, (int, float))
                or not (math.isfinite(dt) and dt > 0.0)):
            raise SimError(f'dt must be a finite number of seconds > 0, got {dt!r}')
        np.add(tau_arr, d_arr, out=self._u)
        self._tau_full[self._iv] = self._u
        h = float(dt) / self._substeps
        for _ in range(self._substeps):
            self._advance(h)
        self._time += float(dt)

    def _semi_implicit_euler(self, h: float) -> None:
        """v+ = v + h a(x, v);  x+ = x (+) h v+   (symplectic Euler, first order)."""
        a = pin.aba(self._model, self._data, self._x, self._v, self._tau_full)
        np.multiply(a, h, out=self._dx)
        self._v += self._dx
        np.multiply(self._v, h, out=self._dx)
        self._x[:] = pin.integrate(self._model, self._x, self._dx)

    def _rk4(self, h: float) -> None:
        """Runge-Kutta-Munthe-Kaas of order 4 on the configuration manifold.

        The configuration is written x (+) theta with theta in the tangent space at the start
        point x; theta' = Jlog(theta) v (the dexp^-1 correction, ``pin.dDifference``), so all
        stages are integrated from x with ``pin.integrate`` and the method keeps order 4 on the
        base's SE(3) as well as on the joints.
        """
        model, data, x, v, dx = self._model, self._data, self._x, self._v, self._dx
        acc, vel, ks = self._acc, self._vel, self._ks
        tau = self._tau_full
        vel[0] = v
        ks[0] = v
        acc[0] = pin.aba(model, data, x, v, tau)
        for i, c in ((1, 0.5 * h), (2, 0.5 * h), (3, h)):
            _stage(ks[i - 1], acc[i - 1], v, c, dx, vel[i])  # the (small) vector work compiled
            xs = pin.integrate(model, x, dx)
            _matvec(pin.dDifference(model, x, xs, pin.ARG1), vel[i], ks[i])
            acc[i] = pin.aba(model, data, xs, vel[i], tau)
        # x+ = x (+) h/6 (k1 + 2 k2 + 2 k3 + k4);  v+ = v + h/6 (a1 + 2 a2 + 2 a3 + a4)
        _combine(ks, acc, h, dx, v)
        x[:] = pin.integrate(model, x, dx)

    def joint_acceleration(self, tau: ArrayLike, d: ArrayLike) -> NDArray[np.float64]:
        """Joint accelerations qddot (rad/s^2) at the current state under ``tau + d`` (N*m).

        From the full free-floating ABA (base unactuated); a new array.

        Raises:
            SimError: on a wrong length or a non-finite entry.
        """
        tau_full = np.zeros(self._model.nv)
        tau_full[self._iv] = (self._vector(tau, 'tau', self._n)
                              + self._vector(d, 'd', self._n))
        a = pin.aba(self._model, self._data, self._x, self._v, tau_full)
        return np.array(a[self._iv])

    def momentum(self) -> NDArray[np.float64]:
        """Spatial momentum of the whole system in the world frame, about the world origin.

        Returns:
            [p (kg*m/s), L (kg*m^2/s)], shape (6,): p the linear momentum, L = L_G + c x p the
            angular momentum about the origin (L_G about the CoM c). Both are conserved.
        """
        pin.computeCentroidalMomentum(self._model, self._data, self._x, self._v)
        p = self._data.hg.linear
        out = np.empty(6)
        out[:3] = p
        out[3:] = self._data.hg.angular + np.cross(self._data.com[0], p)
        return out

    def kinetic_energy(self) -> float:
        """Kinetic energy of the whole system, J."""
        return float(pin.computeKineticEnergy(self._model, self._data, self._x, self._v))

    def reduced_inertia(self) -> NDArray[np.float64]:
        """H(q) = M_mm - M_mb M_bb^-1 M_bm of the true plant at the current q, kg*m^2.

        The zero-momentum joint-space inertia (docs/control_law.md 5), shape (n, n), ordered as
        ``joint_names``; a new array.
        """
        M = self._mass_matrix(self._x)
        iv = self._iv
        M_bm = M[:_NB, iv]
        M_mm = M[iv, :][:, iv]
        H = M_mm - M_bm.T @ np.linalg.solve(M[:_NB, :_NB], M_bm)
        return 0.5 * (H + H.T)

    # -- helpers -------------------------------------------------------------------------------

    def _mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """M(x), kg and m units, with both triangles filled (CRBA's contract is the upper one)."""
        M: NDArray[np.float64] = pin.crba(self._model, self._data, x)
        lower = np.tril_indices_from(M, -1)
        M[lower] = M.T[lower]
        return M

    @staticmethod
    def _vector(value: ArrayLike, name: str, n: int) -> NDArray[np.float64]:
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise SimError(f'{name} must be {n} finite numbers, got {value!r}') from err
        if array.shape != (n,):
            raise SimError(f'{name} must have shape ({n},), got shape {array.shape}: {value!r}')
        if not all_finite(array):
            raise SimError(f'{name} must be finite, got {value!r}')
        return array
