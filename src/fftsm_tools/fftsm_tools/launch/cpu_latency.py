"""A PM QoS CPU wake-up latency request for the length of a run (``/dev/cpu_dma_latency``).

While the file is held open with a value of 0 us written to it, the kernel keeps every CPU out
of idle states that take longer than that to leave: an idle CPU polls instead of halting. It is
the request that cyclictest and real-time Linux tuning guides make. On this VM a halted vCPU
costs each wake-up a VM exit and comes back with cold caches: a lockstep step went from about
520 to about 400 us with the request held (docs/performance.md). The price is CPUs that spin
while idle, so ``fftsm run`` holds it only while it runs (``--no-rt-tuning`` skips it).
"""

from __future__ import annotations

import os
import struct
from types import TracebackType

DEVICE = '/dev/cpu_dma_latency'


class CpuLatencyRequest:
    """``with CpuLatencyRequest(0) as reason:`` holds the request; ``reason`` is '' when it is
    in force, else why not (no such device, not allowed). Nothing is changed on failure."""

    def __init__(self, max_us: int = 0, device: str = DEVICE) -> None:
        if isinstance(max_us, bool) or not isinstance(max_us, int) or max_us < 0:
            raise ValueError(f'max_us must be an integer >= 0, got {max_us!r}')
        self.max_us = max_us
        self.device = device
        self._fd: int | None = None

    def __enter__(self) -> str:
        try:
            fd = os.open(self.device, os.O_WRONLY)
        except OSError as err:
            return f'no CPU wake-up latency request ({self.device}: {err.strerror})'
        try:
            os.write(fd, struct.pack('i', self.max_us))
        except OSError as err:
            os.close(fd)
            return f'no CPU wake-up latency request ({self.device}: {err.strerror})'
        self._fd = fd
        return ''

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._fd is not None:
            os.close(self._fd)  # the kernel drops the request with the last open file
            self._fd = None


def current_limit_us(device: str = DEVICE) -> int | None:
    """The latency limit in force (us), or None if it cannot be read."""
    try:
        with open(device, 'rb') as f:
            data = f.read(4)
    except OSError:
        return None
    return int(struct.unpack('i', data)[0]) if len(data) == 4 else None
