"""One cheap finiteness test for the 1 kHz paths (no ROS imports)."""

from __future__ import annotations

import math
from typing import TypeGuard

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.jit import kernel_for

#: numpy's float64 dtype: an array of it has this very object as its ``dtype`` (an ``is`` test).
FLOAT64 = np.dtype(np.float64)


def _finite_loop(v: NDArray[np.float64]) -> bool:
    """True when every entry of the vector ``v`` is finite (stops at the first that is not)."""
    for j in range(v.shape[0]):
        if not math.isfinite(v[j]):
            return False
    return True


#: The float64 vectors the codecs and models pass: contiguous or strided, writable or read-only
#: (a message's buffer). Compiled (or loaded from the cache) when this module is imported, so
#: that no first message of a 1 kHz loop pays for it; any other type is numpy's.
def _vector_signatures() -> list[object]:
    import numba

    return [numba.types.boolean(numba.types.Array(numba.types.float64, 1, layout,
                                                  readonly=readonly))
            for layout in ('C', 'A') for readonly in (False, True)]


_finite_vector = kernel_for(_vector_signatures)(_finite_loop)


def all_finite(v: NDArray[np.float64]) -> bool:
    """True when every entry of the float64 array ``v`` is finite.

    A vector goes through one compiled loop: 0.15 us for 7 entries, against 0.34 us for the
    BLAS product ``v . 0`` this used before and 1.4 us for ``np.isfinite(v).all()``, and no
    warning for an infinite entry. Any other shape goes to numpy.
    """
    if v.ndim == 1 and v.dtype is FLOAT64:
        return bool(_finite_vector(v))
    return bool(np.isfinite(v).all())


def finite_vector(v: object, n: int) -> TypeGuard[NDArray[np.float64]]:
    """True when ``v`` is already what the 1 kHz paths take: a float64 ndarray of shape
    ``(n,)`` with every entry finite (one compiled loop). False for anything else, which the
    caller then converts and checks in full, for the message."""
    return (isinstance(v, np.ndarray) and v.dtype is FLOAT64 and v.shape == (n,)
            and bool(_finite_vector(v)))
