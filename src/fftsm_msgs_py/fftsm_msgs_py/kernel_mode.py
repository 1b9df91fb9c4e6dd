"""Whether this process runs the kernels of :mod:`fftsm_msgs_py.jit` compiled (numba) or as the
plain Python they are written in. Decided once per process, when the first kernel module is
imported; this module imports nothing, so that a process can choose before that.

The launcher of ``fftsm run`` chooses Python: it builds the law, the nominal model and the
plant only to check a scenario and never steps them, and loading the compiled kernels (numba,
llvmlite and each kernel's cache) was about 0.6 s of the CPU its start shares with the three
nodes importing beside it (docs/performance.md, "What the start waits for"). The nodes and
every headless run keep the compiled kernels.
"""

from __future__ import annotations

_INTERPRET = False
_DECIDED = False


def interpret() -> bool:
    """Run every kernel of this process as plain Python, without importing numba. True when
    taken; False when the kernels are already compiled (:func:`decide` has been called by the
    first kernel module): the two kinds cannot call each other, so the choice stays."""
    global _INTERPRET
    if _DECIDED:
        return _INTERPRET
    _INTERPRET = True
    return True


def decide() -> bool:
    """The choice, fixed from now on (:mod:`fftsm_msgs_py.jit` calls it when imported): True
    for plain Python."""
    global _DECIDED
    _DECIDED = True
    return _INTERPRET
