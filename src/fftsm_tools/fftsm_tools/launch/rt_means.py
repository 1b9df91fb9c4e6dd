"""Which of the real-time means a run can use here, in one line for ``fftsm run``'s start.

The means (docs/performance.md, "Real time without privileges"): SCHED_FIFO for both nodes
(CAP_SYS_NICE or an rtprio limit), idle CPUs that poll (``/dev/cpu_dma_latency``, see
:mod:`fftsm_tools.launch.cpu_latency`), and what needs no privilege: CPU affinity, the
recorder below the nodes (``nice``) and timer slack 1 ns. The line says what the missing ones
cost in missed steps, as measured on the 2-core development VM.
"""

from __future__ import annotations

import os

#: Missed steps of recorded 30 s real-time runs on the 2-core VM (docs/performance.md, "Real
#: time, third round"): with every means, and without SCHED_FIFO and idle polling (load average
#: 1-3; many more under a heavier load).
MISSED_WITH_ALL = '0.2-1.5 %'
MISSED_WITHOUT_PRIVILEGES = '3-6 %'


def fifo_refusal() -> str:
    """'' when this process may use SCHED_FIFO, else why not. Tries it on the calling thread
    for an instant (priority 1) and puts the thread back."""
    try:
        before = os.sched_getscheduler(0)
        param = os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError as err:
        return f'not allowed: {err.strerror}'
    except OSError as err:
        return f'not available: {err.strerror}'
    os.sched_setscheduler(0, before, param)
    return ''


def means_line(tuned: bool, fifo_why_not: str, polling_why_not: str) -> str:
    """The start line of a real-time run: the means in use, the ones missing and their cost.
    ``tuned`` False: --no-rt-tuning (none of them)."""
    if not tuned:
        return ('real-time means: none (--no-rt-tuning: no SCHED_FIFO, no idle polling, no '
                'pinning); a recorded run may miss several % of its steps')
    privileged = (('SCHED_FIFO', fifo_why_not), ('idle CPUs polling', polling_why_not))
    used = [name for name, why_not in privileged if not why_not]
    used += ['timer slack 1 ns', 'recorder below the nodes (nice)']
    missing = [f'{name} ({why_not})' for name, why_not in privileged if why_not]
    cost = (f'expect {MISSED_WITH_ALL} missed steps' if not missing else
            f'expect {MISSED_WITHOUT_PRIVILEGES} missed steps instead of {MISSED_WITH_ALL}')
    return (f'real-time means: {", ".join(used)}'
            + (f'; not available: {", ".join(missing)}' if missing else '') + f'; {cost}')
