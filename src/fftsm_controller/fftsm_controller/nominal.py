"""The controller's nominal model: zero-momentum joint-space terms H0(q), C0(q, qdot) qdot.

Built from the robot description (URDF text, the ``robot_description`` convention) under a
free-flyer root with zero gravity, never from the simulator's internals. This module uses
Pinocchio and so lives outside the ROS-free, Pinocchio-free law core (``fftsm_controller.law``),
which receives the terms as arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from fftsm_controller.errors import ModelError
from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.finite import all_finite
from fftsm_msgs_py.free_flyer import arm_mismatch, free_flyer_model
from fftsm_msgs_py.jit import kernel

_NB = 6  # base twist size (free-flyer root)
_NQB = 7  # free-flyer configuration size [x y z qx qy qz qw]


@kernel
def _reduce_inertia(M: NDArray[np.float64], perm: NDArray[np.intp], qdot: NDArray[np.float64],
                    X: NDArray[np.float64], v: NDArray[np.float64], H0: NDArray[np.float64]
                    ) -> None:
    """The zero-momentum reduction of CRBA's ``M`` (upper triangle filled): ``X = M_bb^-1 M_bm``
    (by Cholesky: M_bb is the base's spatial inertia, symmetric positive definite), the base
    twist ``v_b = -X qdot`` into ``v`` with ``v_m = qdot``, and ``H0 = M_mm - M_mb X`` made exactly
    symmetric. ``perm[k]``: the model-order arm index of joint k (H0 and qdot in joint order)."""
    nb = 6
    n = perm.shape[0]
    # Cholesky factor L of M_bb (M_bb = L L^T), from the upper triangle M[j, i], j <= i.
    L = np.zeros((nb, nb))
    for i in range(nb):
        for j in range(i + 1):
            acc = M[j, i]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if acc <= 0.0:
                    acc = np.nan  # not positive definite: non-finite terms the law refuses
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    # X = M_bb^-1 M_bm, column by column (forward, then back substitution).
    for c in range(n):
        col = nb + c
        y = np.empty(nb)
        for i in range(nb):
            acc = M[i, col]
            for k in range(i):
                acc -= L[i, k] * y[k]
            y[i] = acc / L[i, i]
        for i in range(nb - 1, -1, -1):
            acc = y[i]
            for k in range(i + 1, nb):
                acc -= L[k, i] * X[k, c]
            X[i, c] = acc / L[i, i]
    # v = [-X qdot_m; qdot_m], qdot_m the velocities in model order.
    for c in range(n):
        v[nb + c] = 0.0
    for k in range(n):
        v[nb + perm[k]] = qdot[k]
    for i in range(nb):
        acc = 0.0
        for c in range(n):
            acc += X[i, c] * v[nb + c]
        v[i] = -acc
    # W = M_mm - M_bm^T X (model order), H0 = (W + W^T) / 2 in joint order.
    W = np.empty((n, n))
    for r in range(n):
        for c in range(n):
            lo, hi = (r, c) if r <= c else (c, r)
            acc = 0.0
            for k in range(nb):
                acc += M[k, nb + r] * X[k, c]
            W[r, c] = M[nb + lo, nb + hi] - acc
    for a in range(n):
        for b in range(n):
            ra, rb = perm[a], perm[b]
            H0[a, b] = 0.5 * (W[ra, rb] + W[rb, ra])


@kernel
def _reduce_bias(b: NDArray[np.float64], X: NDArray[np.float64], perm: NDArray[np.intp],
                 C0qdot: NDArray[np.float64]) -> None:
    """``C0 qdot = b_m - X^T b_b`` (joint order) from the bias ``b`` at the zero-momentum twist."""
    nb = 6
    for k in range(perm.shape[0]):
        c = perm[k]
        acc = 0.0
        for i in range(nb):
            acc += X[i, c] * b[i]
        C0qdot[k] = b[nb + c] - acc


class NominalModel:
    """The reduced free-floating model of eq. (1), ``H0(q) qddot + C0(q, qdot) qdot = tau``.

    With Pinocchio's mass matrix M and bias b (nonLinearEffects) split into base (b) and
    manipulator (m) blocks (docs/control_law.md section 5):

    .. math::

        v_b = -M_{bb}^{-1} M_{bm} \\dot q, \\qquad
        H_0 = M_{mm} - M_{mb} M_{bb}^{-1} M_{bm}, \\qquad
        C_0 \\dot q = b_m - M_{mb} M_{bb}^{-1} b_b

    evaluated at base pose identity (without gravity the terms do not depend on the base pose
    when the base velocity is expressed in the base frame) and zero total momentum.

    Build it with :meth:`from_urdf_string`. Not thread-safe: one instance per caller.
    """

    def __init__(self, model: pin.Model, joint_names: Sequence[str] | None = JOINT_NAMES
                 ) -> None:
        """Wrap a free-flyer-rooted Pinocchio ``model`` whose arm joints are ``joint_names``
        (None: every joint of the model below the root, in its tree order).

        Raises:
            ModelError: if the root is not a free flyer, or the moving joints are not exactly
                ``joint_names`` (each one-DoF).
        """
        names = tuple(model.names)[2:] if joint_names is None else tuple(joint_names)
        try:
            missing, extra = arm_mismatch(model, names)
        except InterfaceError as err:
            raise ModelError(str(err)) from err
        arm = list(model.names)[2:]
        if missing:
            raise ModelError(
                f'the robot description lacks the joints {missing!r} (it has {arm!r})'
            )
        if extra:
            raise ModelError(
                f'the robot description has joints {extra!r} beyond the expected {list(names)!r}'
            )
        self._model = model
        self._data = model.createData()
        self._joint_names = names
        n = len(names)
        self._n = n
        # Joint order: entry k of every joint vector is names[k]; Pinocchio orders by the tree.
        iq = [model.joints[model.getJointId(name)].idx_q for name in names]
        iv = [model.joints[model.getJointId(name)].idx_v for name in names]
        self._iq = np.asarray(iq, dtype=np.intp)
        self._perm = np.asarray(iv, dtype=np.intp) - _NB  # model-order arm index of names[k]
        # Preallocated buffers.
        self._x = pin.neutral(model)  # base pose identity, [0 0 0 0 0 0 1]
        self._v = np.zeros(model.nv)
        self._MbbinvMbm = np.zeros((_NB, n))
        self._H0 = np.zeros((n, n))  # joint_names order (returned)
        self._C0qdot = np.zeros(n)
        self.terms(np.zeros(n), np.zeros(n))  # compile the kernels now, not at the first state

    @classmethod
    def from_urdf_string(cls, urdf: str, joint_names: Sequence[str] | None = JOINT_NAMES
                         ) -> NominalModel:
        """Build the nominal model from URDF text (free-flyer root added, zero gravity).

        Args:
            urdf: the robot description, XML text.
            joint_names: the arm joints, in the order of every joint vector.

        Raises:
            ModelError: if the URDF does not parse or lacks (or adds to) ``joint_names``.
        """
        try:
            model = free_flyer_model(urdf)
        except InterfaceError as err:
            raise ModelError(str(err)) from err
        return cls(model, joint_names)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The arm joints, in the order of every joint vector."""
        return self._joint_names

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (free-flyer root, zero gravity). Do not modify."""
        return self._model

    def terms(self, q: ArrayLike, qdot: ArrayLike
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return ``(H0, C0qdot)`` at joint positions ``q`` (rad) and velocities ``qdot`` (rad/s).

        Returns:
            H0: the reduced inertia H0(q), kg*m^2, shape (n, n), symmetric positive definite.
            C0qdot: the reduced Coriolis/centrifugal torque C0(q, qdot) qdot, N*m, shape (n,).
            Both are internal buffers, overwritten by the next call: copy them to keep them.

        Raises:
            ModelError: on a wrong length or a non-finite entry.
        """
        q_arr = self._vector(q, 'q')
        qdot_arr = self._vector(qdot, 'qdot')
        model, data, x, v = self._model, self._data, self._x, self._v
        x[self._iq] = q_arr
        M = pin.crba(model, data, x)  # (its contract fills the upper triangle only)
        # M_bb^-1 M_bm (6 x n): the base's response to the joints under zero momentum; the
        # base twist v_b = -M_bb^-1 M_bm qdot; H0 = M_mm - M_mb M_bb^-1 M_bm.
        _reduce_inertia(M, self._perm, qdot_arr, self._MbbinvMbm, v, self._H0)
        b = pin.nonLinearEffects(model, data, x, v)
        # C0 qdot = b_m - (M_bb^-1 M_bm)^T b_b  (M_bb symmetric).
        _reduce_bias(b, self._MbbinvMbm, self._perm, self._C0qdot)
        return self._H0, self._C0qdot

    def _vector(self, value: ArrayLike, name: str) -> NDArray[np.float64]:
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ModelError(f'{name} must be {self._n} finite numbers, got {value!r}') from err
        if array.shape != (self._n,):
            raise ModelError(
                f'{name} must have shape ({self._n},), got shape {array.shape}: {value!r}'
            )
        if not all_finite(array):
            raise ModelError(f'{name} must be finite, got {value!r}')
        return array
