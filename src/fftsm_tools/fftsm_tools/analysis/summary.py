"""The one line a run ends with (``fftsm run``, docs/reports.md): its settling times, peak
torque and missed steps, from the report's metrics, or, without a bag, what the simulator's
diagnostics give and a plain word for what they cannot."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: The simulator's last log line gives its counters at the end of the run.
_FINAL_COUNTERS = re.compile(r'duration reached at t = [^:]*: (.*)$', re.M)


def unrecorded_summary(sim_counters: Mapping[str, str] | None, sim_log: Path | None) -> str:
    """The summary line of a run without a bag (``--no-record``): the missed steps from the
    simulator's diagnostics at the end of the run (the launcher's subscription), else from its
    final log line; the settling times and the peak torque plainly not computable."""
    missed = None
    if sim_counters is not None and sim_counters.get('finished') == '1':
        missed = sim_counters.get('missed_commands')
    if missed is None and sim_log is not None:
        try:
            found = _FINAL_COUNTERS.findall(sim_log.read_text(encoding='utf-8', errors='replace'))
        except OSError:
            found = []
        counters = dict(item.split(' ', 1) for item in found[-1].split(', ')
                        if ' ' in item) if found else {}
        missed = counters.get('missed_commands')
    if missed is None and sim_counters is not None and 'missed_commands' in sim_counters:
        missed = (f'unknown (at least {sim_counters["missed_commands"]}, at sim t = '
                  f'{float(sim_counters.get("sim_time_s", "nan")):.2f} s)')
    return ('settling time not computable, peak torque not computable (no bag: --no-record; '
            'they are computed from the recorded states and commands); missed steps '
            f'{"unknown" if missed is None else missed}')


def summary_line(metrics: Mapping[str, Any]) -> str:
    """The run's settling times, peak torque and missed steps in words: ``did not settle``
    (with the tolerance) for a None settling time, ``not computable`` (with the reason) for a
    metric the bag cannot give."""
    blank = metrics.get('not_computable') or {}
    tolerances = metrics.get('tolerances') or {}

    def settling(kind: str, unit: str) -> str:
        key = f'settling_time_s.{kind}'
        if key in blank:
            return f'{kind} not computable ({blank[key]})'
        value = metrics['settling_time_s'][kind]
        if isinstance(value, str):  # ('diverged')
            return f'{kind} {value}'
        if value is None:
            tol = tolerances.get(f'{kind}_{unit}')
            return f'{kind} did not settle (tolerance {tol:g} {unit.replace("_", "/")})' \
                if tol is not None else f'{kind} did not settle'
        return f'{kind} {value:.3f} s'

    peak = ('not computable' if 'peak_torque_Nm' in blank or metrics['peak_torque_Nm'] is None
            else f'{metrics["peak_torque_Nm"]:.0f} N*m')
    missed = metrics.get('missed_steps')
    return (f'settling time {settling("position", "rad")}, {settling("velocity", "rad_s")}; '
            f'peak torque {peak}; missed steps {"unknown" if missed is None else missed}')
