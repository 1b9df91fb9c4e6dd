"""The report of a bag whose run diverged (docs/reports.md): ``diverged at t = ...`` with the
reason where an interrupted run's report says only that it was interrupted, and every metric
that the states before the divergence can give.

The divergence is the controller's own (its last ``/diagnostics`` status in the bag, the
``diverged_*`` values of ``fftsm_msgs_py.divergence``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from fftsm_msgs_py.divergence import Divergence
from fftsm_tools.analysis.coverage import RunFacts, assess, blank_metrics
from fftsm_tools.analysis.metrics import compute_metrics

if TYPE_CHECKING:
    from fftsm_tools.report.model import BagReport


def bag_divergence(controller_counters: Mapping[str, str] | None) -> Divergence | None:
    """The run's divergence, as the controller's last status in the bag records it.

    (The rows of a bag are not checked with ``check_series`` here: after the controller stops,
    the simulator steps on with held and then zero torque, so the torque of a bag's row is not
    the one the controller refused to send; the controller's own record is exact.)"""
    return Divergence.from_fields(controller_counters) if controller_counters else None


def with_divergence(report: BagReport, controller_counters: Mapping[str, str] | None,
                    sim_counters: Mapping[str, str] | None) -> BagReport:
    """``report`` (a :class:`~fftsm_tools.report.BagReport`) as it is when its run did not
    diverge; else with the metrics of the states before the divergence (settling times
    ``'diverged'``, the divergence under ``divergence``; no missed steps: the simulator counts
    them to the end, after the divergence too), its completeness judged over those states and
    the divergence line among its notes."""
    from fftsm_tools.report.series import effort_limits

    divergence = bag_divergence(controller_counters)
    if divergence is None:
        return report
    s = report.series
    before = s['t'] < divergence.t
    rows = before & np.all(np.isfinite(s['e1']) & np.isfinite(s['e2'])
                           & np.isfinite(s['tau']), axis=1)
    if np.count_nonzero(rows) < 1:
        return report
    quat = None
    if 'base_quaternion' in s:
        q_rows = s['base_quaternion']
        quat = q_rows[before & np.all(np.isfinite(q_rows), axis=1)]
    limits = effort_limits(report.urdf, report.joint_names) if report.urdf else None
    metrics = compute_metrics(s['t'][rows], s['e1'][rows], s['e2'][rows], s['tau'][rows],
                              base_quat_xyzw=quat, effort_limit=limits)
    stamps = [round(t * 1e9) for t in s['t'][before]]
    facts = RunFacts.from_counters(sim_counters)
    # The run to judge ends at the divergence: its states before it, by their stamps.
    completeness = assess(stamps, RunFacts(dt_s=facts.dt_s))
    completeness = dataclasses.replace(completeness, interrupted=divergence.line())
    metrics = blank_metrics(metrics, completeness.not_computable)
    metrics['settling_time_s'] = {'position': 'diverged', 'velocity': 'diverged'}
    metrics['rms_after_settling'] = {'position': None, 'velocity': None}
    metrics['divergence'] = divergence.as_dict()
    old = report.completeness.sentences() if report.completeness is not None else []
    notes = [n for n in report.notes if n not in old and 'not computable (' not in n
             and not n.startswith('metrics over the ')]
    used = int(np.count_nonzero(rows))
    notes.append(f'metrics over the {used} states before the divergence (those with e1, e2 '
                 'and tau known)')
    notes += completeness.sentences()
    notes += [f'{metric}: not computable ({reason})'
              for metric, reason in completeness.not_computable.items()]
    metric_rows = {key: (f'{used} states before the divergence at t = {divergence.t:.3f} s'
                         if key not in ('base_attitude_drift_rad', 'missed_steps') else value)
                   for key, value in report.metric_rows.items()}
    return dataclasses.replace(report, metrics=metrics, completeness=completeness,
                               notes=tuple(notes), metric_rows=metric_rows)
