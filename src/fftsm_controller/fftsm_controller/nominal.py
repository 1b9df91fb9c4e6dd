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
from fftsm_msgs_py.finite import all_finite, finite_vector
from fftsm_msgs_py.free_flyer import arm_mismatch, free_flyer_model, joint_index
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


@kernel
def _reduce_inertias(M: NDArray[np.float64], perm: NDArray[np.intp], qdot: NDArray[np.float64],
                     X: NDArray[np.float64], v: NDArray[np.float64], H0: NDArray[np.float64]
                     ) -> None:
    """:func:`_reduce_inertia` for every state of a batch (row r of each array is state r)."""
    for r in range(M.shape[0]):
        _reduce_inertia(M[r], perm, qdot[r], X[r], v[r], H0[r])


@kernel
def _reduce_biases(b: NDArray[np.float64], X: NDArray[np.float64], perm: NDArray[np.intp],
                   C0qdot: NDArray[np.float64]) -> None:
    """:func:`_reduce_bias` for every state of a batch (row r of each array is state r)."""
    for r in range(b.shape[0]):
        _reduce_bias(b[r], X[r], perm, C0qdot[r])


class _Buffers:
    """The work buffers of :class:`NominalModel` for a batch of ``size`` states."""

    def __init__(self, model: pin.Model, n: int, size: int) -> None:
        # Base pose identity, [0 0 0 0 0 0 1], in every row; the arm angles are set per call.
        self.x = np.tile(pin.neutral(model), (size, 1))
        self.qdot = np.zeros((size, n))
        self.v = np.zeros((size, model.nv))  # the zero-momentum velocity of each state
        self.zero = np.zeros((size, model.nv))
        self.bias = np.zeros((size, model.nv))
        self.MbbinvMbm = np.zeros((size, _NB, n))
        self.H0 = np.zeros((size, n, n))  # joint_names order (returned)
        self.C0qdot = np.zeros((size, n))
        # Batches: CRBA's matrix of each state (copied out of Data), and the rows of x.
        self.M = None if size == 1 else np.zeros((size, model.nv, model.nv))
        self.rows = list(self.x)
        # One state: the rows of state 0, made once (views cost a little each, every step).
        self.one = (self.x[0], self.qdot[0], self.v[0], self.zero[0], self.MbbinvMbm[0],
                    self.H0[0], self.C0qdot[0])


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
    :meth:`terms` evaluates one state, :meth:`batch_terms` many; one state is a batch of one.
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
        # (a slice where the joints are consecutive in the configuration, as in a chain)
        self._iq: slice | NDArray[np.intp] = joint_index(iq)
        self._perm = np.asarray(iv, dtype=np.intp) - _NB  # model-order arm index of names[k]
        self._pool = pin.ModelPool(model, 1)
        self._buffers: dict[int, _Buffers] = {}
        self._one = self._buffers_for(1)
        self._H0, self._C0qdot = self._one.one[5:]  # what terms returns
        self.terms(np.zeros(n), np.zeros(n))  # compile the kernels now, not at the first state

    def _buffers_for(self, size: int) -> _Buffers:
        """The work buffers of a batch of ``size`` states (kept while the batch keeps its
        size; those of one state always)."""
        buffers = self._buffers.get(size)
        if buffers is None:
            buffers = _Buffers(self._model, self._n, size)
            self._buffers = {k: v for k, v in self._buffers.items() if k == 1}
            self._buffers[size] = buffers
        return buffers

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
        n = self._n
        if not (finite_vector(q, n) and finite_vector(qdot, n)):  # (the 1 kHz case first)
            q, qdot = self._vector(q, 'q'), self._vector(qdot, 'qdot')
        self._one.one[0][self._iq] = q
        self._evaluate_one(qdot)
        return self._H0, self._C0qdot

    def batch_terms(self, q: NDArray[np.float64], qdot: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`terms` of every row of ``q`` and ``qdot`` (shape (batch, n), finite: the
        caller checks them, :meth:`check_state` names a bad row's value).

        Returns:
            H0: shape (batch, n, n); C0qdot: shape (batch, n). Internal buffers, overwritten
            by the next call of the same batch size.
        """
        buffers = self._buffers_for(q.shape[0])
        buffers.x[:, self._iq] = q
        if buffers.M is None:  # a batch of one
            self._evaluate_one(qdot[0])
        else:
            buffers.qdot[:] = qdot
            self._evaluate(buffers)
        return buffers.H0, buffers.C0qdot

    def check_state(self, q: ArrayLike, qdot: ArrayLike) -> None:
        """Raise the :class:`ModelError` that :meth:`terms` raises for this state, if any."""
        self._vector(q, 'q')
        self._vector(qdot, 'qdot')

    def _evaluate_one(self, qdot: NDArray[np.float64]) -> None:
        """H0 and C0qdot of the one state in the buffers of one (its ``x`` set), at ``qdot``.

        M_bb^-1 M_bm (6 x n) is the base's response to the joints under zero momentum; the
        base twist v_b = -M_bb^-1 M_bm qdot; H0 = M_mm - M_mb M_bb^-1 M_bm (CRBA's contract
        fills the upper triangle only). Then the bias b = C(x, v) v at that twist (RNEA with
        zero acceleration, no gravity) and C0 qdot = b_m - (M_bb^-1 M_bm)^T b_b. Pinocchio's
        own buffers go straight into the reductions: no copies."""
        model, data, perm = self._model, self._data, self._perm
        x, _, v, zero, X, H0, C0qdot = self._one.one
        M = pin.crba(model, data, x)
        _reduce_inertia(M, perm, qdot, X, v, H0)
        bias = pin.rnea(model, data, x, v, zero)  # (= rneaInParallel's, bit for bit)
        _reduce_bias(bias, X, perm, C0qdot)

    def _evaluate(self, b: _Buffers) -> None:
        """:meth:`_evaluate_one` for every state of the batch ``b`` (its ``x`` and ``qdot``
        set), with the batch's Pinocchio calls."""
        model, data, perm, M = self._model, self._data, self._perm, b.M
        assert M is not None  # (a batch of more than one state)
        # Pinocchio has no parallel CRBA: a call a state, then one kernel call for all.
        for r, x in enumerate(b.rows):
            M[r] = pin.crba(model, data, x)
        _reduce_inertias(M, perm, b.qdot, b.MbbinvMbm, b.v, b.H0)
        pin.rneaInParallel(1, self._pool, b.x.T, b.v.T, b.zero.T, b.bias.T)
        _reduce_biases(b.bias, b.MbbinvMbm, perm, b.C0qdot)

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
