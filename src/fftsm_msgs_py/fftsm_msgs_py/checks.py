"""The checks the message codecs share (``codecs`` for message objects, ``cdr`` for bytes):
finite vectors of a given length, joint names mapped to the contract's order, unit
quaternions. Each raises :class:`~fftsm_msgs_py.errors.InterfaceError` naming what is wrong.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fftsm_msgs_py.errors import InterfaceError

Vector = NDArray[np.float64]
#: :func:`fftsm_msgs_py.finite.all_finite`, imported at the first check: the nodes import that
#: module themselves (its kernels are compiled as it loads), and the bag tools, which decode
#: without checking, load without it (half a second of numba here).
_all_finite: Callable[[Vector], bool] | None = None

#: Tolerance on | ||quaternion|| - 1 | for base orientations.
QUATERNION_NORM_TOL = 1e-6


def vector(x: ArrayLike, n: int | None, what: str) -> Vector:
    """A finite float64 vector of length ``n`` (any length if None), else InterfaceError."""
    try:
        v = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InterfaceError(f'{what} is not a numeric vector: {x!r}') from err
    if v.ndim != 1:
        raise InterfaceError(f'{what} must be a vector, got shape {v.shape!r}')
    if n is not None and v.shape[0] != n:
        raise InterfaceError(f'{what} has {v.shape[0]} values, expected {n}')
    check_finite(v, what, None)
    return v


def _load_all_finite() -> Callable[[Vector], bool]:
    global _all_finite
    from fftsm_msgs_py.finite import all_finite

    _all_finite = all_finite
    return all_finite


def check_finite(v: Vector, what: str, names: Sequence[str] | None) -> None:
    if (_all_finite or _load_all_finite())(v):  # the hot path: one compiled loop
        return
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        i = int(bad[0])
        where = f'{names[i]!r}' if names is not None else f'index {i}'
        raise InterfaceError(f'{what} is not finite at {where}: {float(v[i])!r}')


@lru_cache(maxsize=64)
def index_map(msg_names: tuple[str, ...], joint_names: tuple[str, ...]) -> NDArray[np.intp]:
    """Indices into the message arrays, in ``joint_names`` order (validated once per layout)."""
    if len(set(msg_names)) != len(msg_names):
        dup = sorted({n for n in msg_names if msg_names.count(n) > 1})
        raise InterfaceError(f'joint state names repeat: {dup!r}')
    unknown = [n for n in msg_names if n not in joint_names]
    if unknown:
        raise InterfaceError(
            f'joint state has unknown joints {unknown!r}; expected {joint_names!r}'
        )
    missing = [n for n in joint_names if n not in msg_names]
    if missing:
        raise InterfaceError(f'joint state lacks joints {missing!r}')
    where = {n: i for i, n in enumerate(msg_names)}
    return np.array([where[n] for n in joint_names], dtype=np.intp)


def unit_quaternion(x: ArrayLike, what: str) -> Vector:
    v = vector(x, 4, what)
    norm = float(np.linalg.norm(v))
    if abs(norm - 1.0) > QUATERNION_NORM_TOL:
        raise InterfaceError(f'{what} must be a unit quaternion (x, y, z, w), norm is {norm!r}')
    return v
