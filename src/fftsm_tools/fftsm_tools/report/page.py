"""The report's HTML page (``index.html``), from the template ``templates/index.html``
(Jinja2, every value escaped): what the bags hold of their runs, the metrics, the parameter
changes, the recording and the plots (docs/reports.md "Reading the page")."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

from fftsm_tools.analysis.metrics import flatten_metrics
from fftsm_tools.recording.description import differences
from fftsm_tools.report.documents import metrics_document
from fftsm_tools.report.model import REPLAY, BagReport, format_value
from fftsm_tools.report.timing import STATISTICS, TIMING_FIGURE

TEMPLATES = Path(__file__).resolve().parent / 'templates'
#: Settling times and the tolerance (in ``tolerances``) they settle to, with its unit.
_SETTLING = {'settling_time_s.position': ('position_rad', 'rad'),
             'settling_time_s.velocity': ('velocity_rad_s', 'rad/s')}


@lru_cache(maxsize=1)
def _template() -> Any:
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True,
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    return env.get_template('index.html')


def cell_text(value: Any) -> str:
    """A metric's value as the page writes it (``n/a`` for none)."""
    if value is None:
        return 'n/a'
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else str(value)
    return str(value)


def _cell(key: str, flat: Mapping[str, Any], blank: Mapping[str, str]) -> dict[str, str]:
    if key in blank:
        return {'kind': 'nc', 'text': blank[key]}
    value = flat.get(key)
    if value is None and key in _SETTLING and key in flat:
        tol_key, unit = _SETTLING[key]
        tol = flat.get(f'tolerances.{tol_key}')
        return {'kind': 'ns', 'text': 'did not settle' + (
            f' (tolerance {tol:g} {unit})' if isinstance(tol, int | float) else '')}
    return {'kind': '', 'text': cell_text(value)}


def missed_text(report: BagReport) -> str | None:
    """``N missed control step(s) of M (P %)``: the simulator's count, when the bag has it."""
    missed = report.metrics.get('missed_steps')
    if missed is None:
        return None
    steps = report.sim_steps
    if not steps:
        return f'{missed} missed control step(s)'
    return f'{missed} missed control step(s) of {steps} ({100.0 * missed / steps:.2f} %)'


def _run_facts(name: str, report: BagReport) -> dict[str, Any]:
    """What one bag says of its run, for the page."""
    d = report.description
    return {'name': name, 'facts': sorted(d.facts.items()),
            'versions': ', '.join(f'{k} {v}' for k, v in sorted(d.versions.items())),
            'parameters': [{'node': node, 'rows': [(k, format_value(v))
                                                    for k, v in sorted(p.items())]}
                           for node, p in sorted(d.parameters.items())],
            'unknown': sorted(d.unknown_parameters.items()), 'other': sorted(d.other.items())}


def _timing_rows(reports: Mapping[str, BagReport]) -> list[dict[str, Any]]:
    return [{'bag': n, 'node': node, 'quantity': q,
             'cells': [stats.get(s, 'n/a') for s in STATISTICS]}
            for n, r in reports.items() for node, t in r.timing.items()
            for q, stats in t.statistics.items()]


def index_html(reports: Mapping[str, BagReport], images: Sequence[str]) -> str:
    """The report page of ``reports`` (bag name -> report) showing ``images`` (file names)."""
    names = list(reports)
    docs = {n: metrics_document(r) for n, r in reports.items()}
    blank = {n: d.get('not_computable') or {} for n, d in docs.items()}
    flat = {n: flatten_metrics({k: v for k, v in d.items() if k != 'not_computable'})
            for n, d in docs.items()}
    keys = list(dict.fromkeys(k for f in flat.values() for k in f if k != 'bag'))
    bags = []
    for n, r in reports.items():
        c = r.completeness
        bags.append({
            'name': n, 'path': str(r.path), 'scenario': r.scenario,
            'states': int(r.series['t'].size),
            'verdict': None if c is None else ('complete' if c.complete else 'INCOMPLETE'),
            'said': [] if c is None else (c.sentences() or ['every state of the run']),
            'missed': missed_text(r)})
    changes = sorted(((ch, n) for n, r in reports.items() for ch in r.changes),
                     key=lambda x: x[0].t)
    topics = sorted({t for r in reports.values() for t in r.topics})

    return str(_template().render(
        bags=bags,
        replay=REPLAY if REPLAY in images else None,
        metric_rows=[{'key': k, 'cells': [_cell(k, flat[n], blank[n]) for n in names]}
                     for k in keys],
        rows_used=[{'name': n, 'key': k, 'rows': v}
                   for n, r in reports.items() for k, v in r.metric_rows.items()],
        changes=[{'t': f'{ch.t:.3f}', 'bag': n, 'node': ch.node, 'name': ch.name,
                  'value': format_value(ch.value)} for ch, n in changes],
        topic_rows=[{'topic': t, 'counts': [reports[n].topics.get(t, 0) for n in names]}
                    for t in topics],
        notes=[{'name': n, 'text': note} for n, r in reports.items() for note in r.notes],
        runs=[_run_facts(n, r) for n, r in reports.items() if not r.description.empty],
        differences=differences({n: r.description for n, r in reports.items()}),
        several=len(reports) > 1,
        timing_columns=[s.replace('_us', ' (us)').replace('_', ' ') for s in STATISTICS],
        timing_rows=_timing_rows(reports),
        timing_figure=TIMING_FIGURE if TIMING_FIGURE in images else None,
        missed=[{'name': n, 'text': missed_text(r) or 'missed control steps not known (no '
                 'simulator status in the bag)'} for n, r in reports.items()],
        figures=[src for src in images if src not in (REPLAY, TIMING_FIGURE)]))
