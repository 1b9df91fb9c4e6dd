"""CPU-bound processes beside the stack, for the load tests and benchmarks (bounded in time)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

_SPIN = ('import time\nend = time.monotonic() + {seconds}\n'
         'while time.monotonic() < end:\n    pass\n')


@contextmanager
def cpu_hogs(count: int, seconds: float = 120.0) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``count`` processes that each spin one CPU for at most ``seconds``; ended on exit."""
    procs = [subprocess.Popen([sys.executable, '-c', _SPIN.format(seconds=seconds)],
                              stdin=subprocess.DEVNULL) for _ in range(count)]
    try:
        yield procs
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()
