"""numba's ``njit`` for the per-element kernels of the law, the nominal model and the plant,
typed for mypy (docs/performance.md). Here, in the package both nodes import, so that the
controller and the simulator share one definition.

The law works on vectors of 7 elements. A numpy expression costs about 1 us of call overhead
whatever its size, and the law has some sixty of them, so the kernels are compiled loops over
the elements instead. Each kernel is written equation by equation; the classes around them
keep the checks, the errors and the records.

A compiled power never raises, where Python's ``float ** float`` raises ``OverflowError``: the
scalar powers of the law (``||e1||^s_r`` and the like) go through :func:`power`, which raises
as Python does, so that a state too far out for the gains is a ``LawError`` as before.

``cache=True``: the machine code is kept in ``__pycache__`` beside the module, so that a process
loads it instead of compiling it (a fraction of a second, against about a second). Where that
directory is not writable numba compiles in memory and says so once. Division keeps Python's
error model: a division by zero raises ``ZeroDivisionError``, which the law turns into a
``LawError``, as it did before the kernels.

In a process that chose plain Python (:func:`fftsm_msgs_py.kernel_mode.interpret`, before
this module is imported: the launcher of ``fftsm run``, which only validates), every kernel is
its function unchanged and numba is never imported.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar, cast

from fftsm_msgs_py import kernel_mode

_F = TypeVar('_F', bound=Callable[..., object])

#: The kernels of this process are plain Python (fixed when this module is first imported).
INTERPRETED = kernel_mode.decide()


def kernel(function: _F) -> _F:
    """``numba.njit(cache=True)`` of ``function``, with its signature kept for type checking
    (``function`` itself where the process interprets its kernels)."""
    if INTERPRETED:
        return function
    import numba

    return cast(_F, numba.njit(cache=True)(function))


@kernel
def power(x: float, y: float) -> float:
    """``x ** y`` that raises ``OverflowError`` where Python's float power does (a finite
    ``x`` and a result too large for a float), inside the kernels."""
    result: float = x ** y
    if math.isinf(result) and math.isfinite(x) and math.isfinite(y) and x != 0.0:
        raise OverflowError("(34, 'Numerical result out of range')")
    return result


def kernel_for(signatures: Callable[[], list[object]]) -> Callable[[_F], _F]:
    """:func:`kernel` compiled for exactly ``signatures()`` (numba types, made only where the
    kernels are compiled) when it is defined, not at its first call: for a kernel the 1 kHz
    loops call with several array types."""
    def decorate(function: _F) -> _F:
        if INTERPRETED:
            return function
        import numba

        return cast(_F, numba.njit(signatures(), cache=True)(function))
    return decorate
