"""Smooth error trajectories e1(t) = a sin(w t) + b, e2 = de1/dt, for the finite-difference
checks of the surfaces' analytic derivatives (test_law.py, test_comparison.py)."""

from __future__ import annotations

from typing import Any

import numpy as np

#: The amplitude scale of each regime: below |e1| = 1, above it, and near the switch at delta.
REGIME_SCALES = {'small': 0.1, 'large': 1.5, 'switched': 0.01}


def error_trajectory(t: float, a: np.ndarray, w: np.ndarray, b: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(e1, e2) at ``t`` (s): e1 = a sin(w t) + b and its time derivative."""
    return a * np.sin(w * t) + b, a * w * np.cos(w * t)


def trajectory_parameters(rng: np.random.Generator, regime: str, n: int) -> tuple[Any, Any, Any]:
    """(a, w, b) of ``n`` joints drawn for ``regime`` (:data:`REGIME_SCALES`), b of either sign."""
    scale = REGIME_SCALES[regime]
    a = scale * rng.uniform(0.5, 1.0, n)
    w = rng.uniform(0.5, 2.0, n)
    b = scale * rng.uniform(1.2, 2.0, n) * rng.choice([-1, 1], n)
    return a, w, b
