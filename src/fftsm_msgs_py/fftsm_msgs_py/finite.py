"""One cheap finiteness test for the 1 kHz paths (no ROS imports)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_ZEROS: dict[int, NDArray[np.float64]] = {}


def all_finite(v: NDArray[np.float64]) -> bool:
    """True when every entry of the float64 vector ``v`` is finite.

    ``v . 0`` is exactly 0 then, and NaN when an entry is NaN or infinite: one BLAS call
    (0.4 us for 7 entries, against 1.4 us for ``np.isfinite(v).all()``), and no overflow for
    large finite entries, unlike a sum of squares. An infinite entry makes numpy warn
    'invalid value encountered in dot'; that input is refused anyway.
    """
    zeros = _ZEROS.get(v.size)
    if zeros is None:
        zeros = _ZEROS.setdefault(v.size, np.zeros(v.size))
    return bool(v.dot(zeros) == 0.0)
