"""What the simulator reports on /diagnostics, ROS-free: its counters in their order, the run's
own facts, the timing statistics and the status message (docs/faults.md, docs/reports.md).

The node publishes :func:`status_values` with :func:`status_message` every 0.5 s and at the
run's end (``fftsm_msgs_py.diagnostics.counters_message`` makes the message); a report reads
them back from the bag, ``fftsm run`` its progress.
"""

from __future__ import annotations

from collections.abc import Mapping

from fftsm_msgs_py.loop_timing import LoopTiming
from fftsm_sim.run_end import RunEnd
from fftsm_sim.stepping import StepProtocol

#: The order of the counters in /diagnostics and the final log line.
COUNTER_ORDER = ('steps', 'missed_commands', 'rejected_commands', 'watchdog_trips',
                 'state_resends', 'stale_commands', 'recorder_holds', 'recorder_stalls',
                 'skipped_periods')
#: The percentiles of the latency and the jitter on /diagnostics.
PERCENTILES = (50, 99)


def counters(own: Mapping[str, int], protocol: Mapping[str, int]) -> dict[str, int]:
    """The node's ``own`` counters and the stepping ``protocol``'s, in :data:`COUNTER_ORDER`
    (each name in one of them)."""
    merged = {**own, **protocol}
    return {name: merged[name] for name in COUNTER_ORDER}


def status_values(counted: Mapping[str, int], sim_time: float, dt: float, run: RunEnd,
                  protocol: StepProtocol, timing: LoopTiming, now: float) -> dict[str, object]:
    """The values of the status at ``now`` (monotonic s): the ``counted`` counters, then the
    run's facts for reports of its bag: ``sim_time`` and ``dt`` (s, as ``repr``), the planned
    end (steps, 0: unbounded) and whether it was reached, the wall time since stepping began
    (s, until the end once reached; absent before the start), the latency and jitter
    percentiles (us, ``nan`` without a sample) and the loop timing's fields."""
    values: dict[str, object] = {
        **counted, 'sim_time_s': repr(sim_time), 'dt_s': repr(dt),
        'end_step': run.end_step or 0, 'finished': int(run.finished)}
    wall = run.wall_time(now)
    if wall is not None:
        values['wall_time_s'] = f'{wall:.6f}'
    for name, ring in (('latency', protocol.latency), ('jitter', protocol.jitter)):
        found = ring.percentiles(PERCENTILES, absolute=name == 'jitter')
        for pct, value in zip(PERCENTILES, found or (None,) * len(PERCENTILES), strict=True):
            values[f'{name}_p{pct}_us'] = 'nan' if value is None else f'{value * 1e6:.1f}'
    values.update(timing.fields())
    return values


def status_message(run: RunEnd, zero_torque: bool) -> str:
    """The status's warning: the divergence, else the watchdog's zero torque, else '' (OK)."""
    return run.failure or ('watchdog: zero torque' if zero_torque else '')
