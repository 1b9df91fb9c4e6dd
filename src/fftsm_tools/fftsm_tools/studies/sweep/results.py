"""What a study leaves in its directory: one record per run (``runs/<id>.json``), the table
(``results.csv``), the summary (``summary.json``), and the checks that keep two studies from
mixing in one directory.
"""

from __future__ import annotations

import csv
import json
import os
import re
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fftsm_tools.studies.sweep.errors import SweepError
from fftsm_tools.studies.sweep.runs import RUN_FORMAT
from fftsm_tools.studies.sweep.spec import Study, metric_names

RESULTS_CSV = 'results.csv'
SPEC_YAML = 'spec.yaml'
SUMMARY_JSON = 'summary.json'
RUNS_DIR = 'runs'
_ERROR_CELL_CHARS = 300


@dataclass
class StudyOutcome:
    """What :func:`run_study` did: runs in the study, computed now, reused from ``runs/``."""

    out: Path
    runs: int
    executed: int
    reused: int
    ok: int
    failed: int  #: runs with status error (or not computed)
    wall_s: float
    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    diverged: int = 0  #: runs with status diverged


def write_json(path: Path, data: Any) -> None:
    """Write atomically: a reader sees the old file or the whole new one, never half."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + '\n', encoding='utf-8')
    os.replace(tmp, path)


def read_record(path: Path, expected_id: str) -> dict[str, Any] | None:
    try:
        record = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get('id') != expected_id or \
            record.get('format') != RUN_FORMAT or \
            record.get('status') not in ('ok', 'error', 'diverged'):
        return None
    return record


def check_study_dir(out: Path, name: str) -> None:
    """``out`` is new, empty, or this study's own directory (a resume); else SweepError: a
    directory that holds another study, or files no study wrote, would mix with the results.
    """
    if out.exists() and not out.is_dir():
        raise SweepError(f'--out {str(out)!r} is a file, not a directory')
    if not out.is_dir() or not any(out.iterdir()):
        return
    try:
        existing = yaml.safe_load((out / SPEC_YAML).read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError, UnicodeDecodeError):
        existing = None
    owner = existing.get('study') if isinstance(existing, dict) else None
    if owner is None:
        raise SweepError(f'--out {str(out)!r} is not empty and holds no study ({SPEC_YAML} '
                         'is missing): choose a new or empty directory')
    if owner != name:
        raise SweepError(f'--out {str(out)!r} holds the study {owner!r}, not {name!r}: resume '
                         'it with its own spec, or choose another directory')


def table_rows(study: Study, records: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per run in study order: inputs, derived inputs, every metric, status, error
    (a run with no record is an error row: not computed)."""
    names = metric_names()
    rows = []
    for run in study.runs:
        record = records.get(run.run_id)
        metrics = dict(record['metrics']) if record is not None else {}
        error = 'not computed' if record is None else record.get('error')
        row: dict[str, Any] = {'run': run.index, 'id': run.run_id, **run.inputs,
                               'e1_0_norm_rad': run.e1_0_norm,
                               'theorem1_sliding_bound_s': run.sliding_bound,
                               'theorem1_reaching_bound_s': run.reaching_bound}
        row.update({name: metrics.get(name) for name in names})
        row['status'] = 'error' if record is None else record['status']
        row['error_time_s'] = None if record is None else record.get('error_time_s')
        row['error'] = error
        rows.append(row)
    return rows


def _cell(value: Any, column: str) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int | float | str):
        text = repr(value) if isinstance(value, float) else str(value)
        if column == 'error':
            text = ' '.join(text.split())
            if len(text) > _ERROR_CELL_CHARS:
                text = text[:_ERROR_CELL_CHARS - 3] + '...'
        return text
    return json.dumps(value, separators=(',', ':'))


def write_results(study: Study, rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """``results.csv``: the study's columns, floats at full precision (``repr``)."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    with tmp.open('w', encoding='utf-8', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(study.columns)
        for row in rows:
            writer.writerow([_cell(row.get(column), column) for column in study.columns])
    os.replace(tmp, path)


def read_results(path: Path) -> list[dict[str, str]]:
    """``results.csv`` as a list of rows (column -> cell text)."""
    with path.open(encoding='utf-8', newline='') as stream:
        return list(csv.DictReader(stream))


def _stats(values: Sequence[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {'min': min(values), 'median': statistics.median(values), 'max': max(values)}


def _settled(rows: Iterable[Mapping[str, Any]], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r['status'] == 'ok' and r[key] is not None]


def summarize(study: Study, rows: Sequence[Mapping[str, Any]], outcome: StudyOutcome
              ) -> dict[str, Any]:
    """``summary.json``: counts, metric statistics over ok runs, settling time per factor
    value, the Theorem 1 bounds and how the measured settling times compare with them."""
    ok = [r for r in rows if r['status'] == 'ok']
    positions = 'settling_time_s.position'
    velocities = 'settling_time_s.velocity'
    metrics: dict[str, Any] = {}
    for name in study.metrics:
        values = [r[name] for r in ok if isinstance(r[name], int | float)
                  and not isinstance(r[name], bool)]
        metrics[name] = {'stats': _stats(values), 'missing': len(ok) - len(values)}
    by_factor: dict[str, Any] = {}
    for column in study.input_columns:
        groups: dict[str, list[Mapping[str, Any]]] = {}
        for row in rows:
            groups.setdefault(_cell(row[column], column), []).append(row)
        by_factor[column] = {
            value: {'runs': len(group), 'ok': sum(r['status'] == 'ok' for r in group),
                    'settled': len(_settled(group, positions)),
                    'settling_time_s.position': _stats(_settled(group, positions)),
                    'settling_time_s.velocity': _stats(_settled(group, velocities))}
            for value, group in groups.items()}
    sliding = sorted({r['theorem1_sliding_bound_s'] for r in rows
                      if r['theorem1_sliding_bound_s'] is not None})
    reaching = sorted({r['theorem1_reaching_bound_s'] for r in rows
                       if r['theorem1_reaching_bound_s'] is not None})
    worst = max(_settled(rows, positions), default=None)
    totals = [float(r['theorem1_sliding_bound_s']) + float(r['theorem1_reaching_bound_s'])
              for r in ok if r['theorem1_sliding_bound_s'] is not None
              and r['theorem1_reaching_bound_s'] is not None]
    errors: dict[str, int] = {}
    for row in rows:
        if row['status'] == 'error':
            text = ' '.join(str(row['error']).split())
            first = re.split(r', got | for |array\(|\[', text)[0].strip()
            errors[first] = errors.get(first, 0) + 1
    e1_0 = [r['e1_0_norm_rad'] for r in rows]
    return {
        'study': study.name, 'base': study.base, 'runs': outcome.runs, 'ok': outcome.ok,
        'failed': outcome.failed, 'diverged': outcome.diverged, 'executed': outcome.executed,
        'reused': outcome.reused,
        'wall_s': outcome.wall_s,
        'never_settled': {key: sum(r[key] is None for r in ok) for key in (positions,
                                                                           velocities)},
        'initial_error_norm_rad': {'min': min(e1_0), 'max': max(e1_0)},
        'metrics': metrics,
        'by_factor': by_factor,
        'theorem1': {
            'sliding_bound_s': sliding, 'reaching_bound_s': reaching,
            'max_settling_time_s.position': worst,
            'max_settling_over_sliding_plus_reaching': None if worst is None or not totals
            else worst / min(totals),
            'note': 'bounds of eq. (6) for the surface (k_a, k_b, 2 alpha1, 2 beta1 - 1) and '
                    'the nominal reaching law (gamma1, gamma2, 2 alpha2, 2 beta2 - 1), in '
                    'continuous time, to zero error; see docs/sweeps.md',
        },
        'errors': errors,
    }
