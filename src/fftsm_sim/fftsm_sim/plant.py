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
* the configuration is stepped as ``pin.integrate`` does (SE(3) exponential on the base),
  by the compiled kernels of :mod:`fftsm_sim.lie`, with the integrators of
  :mod:`fftsm_sim.integrators` (the model is :mod:`fftsm_sim.plant_model`'s);
* torques tau and d (N*m) are held constant over a call to :meth:`FreeFloatingPlant.step`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_msgs_py.finite import FLOAT64, all_finite
from fftsm_msgs_py.free_flyer import joint_index
from fftsm_msgs_py.jit import kernel
from fftsm_sim.errors import SimError
from fftsm_sim.integrators import DEFAULT_INTEGRATOR, INTEGRATORS, BatchStepper
from fftsm_sim.plant_model import plant_model
from fftsm_sim.uncertainty import Uncertainty

#: Base twist dimension and the free-flyer configuration size.
_NB = 6
_NQB = 7
_BASE_IDENTITY = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


@kernel
def _load_torques(tau: NDArray[np.float64], d: NDArray[np.float64],
                  index: NDArray[np.intp], TAU: NDArray[np.float64]) -> bool:
    """``TAU[index[j]] = tau[j] + d[j]`` for every joint j, when ``tau`` and ``d`` have
    ``index``'s length and every entry of both is finite (True); else False (``TAU`` may then
    be half written)."""
    n = index.shape[0]
    if tau.shape[0] != n or d.shape[0] != n:
        return False
    for j in range(n):
        if not (math.isfinite(tau[j]) and math.isfinite(d[j])):
            return False
        TAU[index[j]] = tau[j] + d[j]
    return True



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
        armature: the joints' reflected rotor inertias, kg*m^2 (``None``: the URDF's, zero),
            added to the model (Pinocchio's ``armature``: its ABA and CRBA include it).

    Raises:
        SimError: on a bad URDF, integrator or substeps.
    """

    def __init__(self, urdf: str, uncertainty: Uncertainty | None = None, *,
                 integrator: str = DEFAULT_INTEGRATOR, substeps: int = 1,
                 joint_names: Sequence[str] = JOINT_NAMES,
                 armature: Sequence[float] | None = None) -> None:
        if integrator not in INTEGRATORS:
            raise SimError(f'integrator must be one of {INTEGRATORS!r}, got {integrator!r}')
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise SimError(f'substeps must be an integer >= 1, got {substeps!r}')
        if uncertainty is not None and not isinstance(uncertainty, Uncertainty):
            raise SimError(f'uncertainty must be an Uncertainty or None, got {uncertainty!r}')
        self._joint_names = tuple(joint_names)
        model = plant_model(urdf, uncertainty, self._joint_names, armature)
        self._model = model
        self._data = model.createData()
        self._integrator = integrator
        self._stepper = BatchStepper(model, 1, integrator)
        self._substeps = substeps
        self._n = len(self._joint_names)
        nv = model.nv
        joints = [model.joints[model.getJointId(j)] for j in self._joint_names]
        self._iq = joint_index([joint.idx_q for joint in joints])
        self._iv = joint_index([joint.idx_v for joint in joints])
        self._iv_array = np.array([joint.idx_v for joint in joints], dtype=np.intp)
        # The state, a batch of one for the stepper: _x and _v are row 0 of _X and _V.
        self._X = np.array(pin.neutral(model), dtype=np.float64).reshape(1, model.nq)
        self._V = np.zeros((1, nv))
        self._x: NDArray[np.float64] = self._X[0]
        self._v: NDArray[np.float64] = self._V[0]
        self._time = 0.0
        self._TAU = np.zeros((1, nv))  # generalized force: base entries stay 0 (unactuated)
        self._tau_full = self._TAU[0]
        self._x_view, self._v_view = self._x.view(), self._v.view()
        self._x_view.flags.writeable = False
        self._v_view.flags.writeable = False
        self._u = np.zeros(self._n)
        # One step now compiles the kernels (or loads them from numba's cache), so that the
        # first step of a run, in real time too, does not pay for it; reset undoes it.
        self.step(self._u, self._u, 1e-3)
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
        """Full velocity [base twist (m/s, rad/s), qdot (rad/s)] in model order (a copy)."""
        return self._v.copy()

    def state_views(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Read-only views of :attr:`configuration` (base position m, quaternion, q rad) and
        :attr:`velocity` (base twist m/s and rad/s, qdot rad/s) (no copies: for a recorder that
        copies them out at once; the next step changes them)."""
        return self._x_view, self._v_view

    # -- dynamics ------------------------------------------------------------------------------

    def step(self, tau: ArrayLike, d: ArrayLike, dt: float,
             external: NDArray[np.float64] | None = None) -> None:
        """Advance by ``dt`` seconds with joint torque ``tau`` plus disturbance ``d`` held.

        Args:
            tau: commanded joint torques, N*m, shape (n,).
            d: disturbance joint torques, N*m, shape (n,).
            dt: step, s (finite, > 0); split into ``substeps`` integrator steps.
            external: a generalized force held over the step besides (model's velocity
                order, base twist entries first: a push, :class:`~fftsm_sim.actuation.Pushes`),
                or None.

        Raises:
            SimError: on a wrong length, a non-finite entry or a bad ``dt``.
        """
        # The loops' case in one compiled call: float64 vectors of finite entries. Anything
        # else goes through the conversions and checks that name what is wrong.
        if not (isinstance(tau, np.ndarray) and isinstance(d, np.ndarray)
                and tau.dtype is FLOAT64 and d.dtype is FLOAT64 and tau.ndim == 1 and d.ndim == 1
                and _load_torques(tau, d, self._iv_array, self._tau_full)):
            tau_arr = self._vector(tau, 'tau', self._n)
            d_arr = self._vector(d, 'd', self._n)
            np.add(tau_arr, d_arr, out=self._u)
            self._tau_full[self._iv] = self._u
        if (isinstance(dt, bool) or not isinstance(dt, (int, float))
                or not (math.isfinite(dt) and dt > 0.0)):
            raise SimError(f'dt must be a finite number of seconds > 0, got {dt!r}')
        h = float(dt) / self._substeps
        if external is not None:
            self._tau_full += external
        for _ in range(self._substeps):
            self._stepper.step(self._X, self._V, self._TAU, h)
        if external is not None:
            self._tau_full[:_NB] = 0.0  # (the base stays unactuated after the push)
        self._time += float(dt)

    def joint_acceleration(self, tau: ArrayLike, d: ArrayLike) -> NDArray[np.float64]:
        """Joint accelerations qddot (rad/s^2) at the current state under ``tau + d`` (N*m).

        From the full free-floating ABA (base unactuated); a new array.

        Raises:
            SimError: on a wrong length or a non-finite entry.
        """
        tau_full = np.zeros(self._model.nv)
        tau_full[self._iv] = (self._vector(tau, 'tau', self._n)
                              + self._vector(d, 'd', self._n))
        a = np.empty((1, self._model.nv))
        self._stepper.accelerations(self._X, self._V, tau_full.reshape(1, -1), a)
        return np.array(a[0, self._iv])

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


class PlantBatch:
    """Several plants of one model stepped together (batched studies, docs/performance.md).

    ``template`` gives the model (its uncertainty applied), the joints, the integrator and the
    substeps, and computes each row's initial state (:meth:`reset`); the rows then step
    through the same :class:`BatchStepper` as a single plant, so row r equals a
    :class:`FreeFloatingPlant` started from row r's state, bit for bit.
    """

    def __init__(self, template: FreeFloatingPlant, size: int, threads: int = 1) -> None:
        self._template = template
        self._threads = threads  # of the accelerations (BatchStepper)
        self._stepper = BatchStepper(template.model, size, template.integrator, threads)
        self.X = np.tile(template._x, (size, 1))  #: configurations, one row per plant
        self.V = np.tile(template._v, (size, 1))  #: velocities, one row per plant
        self._TAU = np.zeros((size, template.model.nv))

    @property
    def size(self) -> int:
        """The number of plants (rows)."""
        return int(self.X.shape[0])

    @property
    def model(self) -> pin.Model:
        """The plants' Pinocchio model. Do not modify."""
        return self._template.model

    def reset(self, row: int, q: ArrayLike, qdot: ArrayLike,
              base_twist: ArrayLike | None = None) -> None:
        """:meth:`FreeFloatingPlant.reset` of one row (the template plant computes it): ``q``
        in rad, ``qdot`` in rad/s, ``base_twist`` in m/s and rad/s."""
        self._template.reset(q, qdot, base_twist)
        self.X[row] = self._template._x
        self.V[row] = self._template._v

    @property
    def q(self) -> NDArray[np.float64]:
        """Joint positions of every plant, rad, shape (batch, n) (a copy)."""
        return np.array(self.X[:, self._template._iq])

    @property
    def qdot(self) -> NDArray[np.float64]:
        """Joint velocities of every plant, rad/s, shape (batch, n) (a copy)."""
        return np.array(self.V[:, self._template._iv])

    def step(self, tau: NDArray[np.float64], d: NDArray[np.float64], dt: float,
             external: NDArray[np.float64] | None = None) -> None:
        """:meth:`FreeFloatingPlant.step` of every row: ``tau`` and ``d`` (N*m) are finite
        arrays of shape (batch, n) (the caller checks them), ``dt`` > 0 s; ``external`` the
        rows' generalized forces besides, shape (batch, nv), or None."""
        template = self._template
        if external is None:
            self._TAU[:, :_NB] = 0.0  # (after a push)
            self._TAU[:, template._iv] = tau + d
        else:
            self._TAU[:] = external
            self._TAU[:, template._iv] += tau + d
        h = float(dt) / template._substeps
        for _ in range(template._substeps):
            self._stepper.step(self.X, self.V, self._TAU, h)

    def keep(self, rows: Sequence[int]) -> None:
        """Keep only ``rows`` (in this order): the batch goes on without the others."""
        index = np.asarray(rows, dtype=np.intp)
        self.X = self.X[index]
        self.V = self.V[index]
        self._TAU = self._TAU[index]
        self._stepper = BatchStepper(self.model, len(index), self._template.integrator,
                                     self._threads)
