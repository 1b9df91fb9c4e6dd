"""The boundary checks of every law's step, built-in or plug-in (docs/benchmark.md, "The
interface"): the shapes of the state, reference and nominal terms, ``dt``, finiteness, the
torque, and the number of joints. Each raises :class:`~fftsm_controller.law.errors.LawError`
naming the first offending input.
"""

from __future__ import annotations

import math
import operator

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError
from fftsm_msgs_py.finite import all_finite

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]


def check_step_shapes(n: int, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector,
                      qddot_d: Vector, H0: Matrix, C0qdot: Vector, dt: float,
                      rows: int | None = None) -> None:
    """The shape and ``dt`` (s) checks of every law's ``step`` (with ``rows``: of a batch's,
    every array with that many rows first); ``q`` in rad, ``qdot`` in rad/s, ``H0`` and
    ``C0qdot`` the nominal terms of eq. (20)'s model.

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
    """Raise :class:`LawError` naming the first input of ``step`` that is not finite (the
    state in rad and rad/s, the reference, and the nominal terms of eq. (20))."""
    for name, x in (('q', q), ('qdot', qdot), ('q_d', q_d), ('qdot_d', qdot_d),
                    ('qddot_d', qddot_d), ('C0qdot', C0qdot), ('H0', H0)):
        if not np.isfinite(x).all():
            raise LawError(f'{name} must be finite, got {np.asarray(x)!r}')


def check_step_inputs(n: int, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector,
                      qddot_d: Vector, H0: Matrix, C0qdot: Vector, dt: float) -> None:
    """The boundary checks of every law's ``step``: shapes, ``dt`` (s), finiteness (the
    state in rad and rad/s, the nominal terms of eq. (20)).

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
