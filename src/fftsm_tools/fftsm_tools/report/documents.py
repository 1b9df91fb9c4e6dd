"""The JSON documents of a report (``metrics.json``, ``report.json``) and the names of its bags
(docs/reports.md "What DIR holds")."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fftsm_tools.report.model import BagReport


def run_names(paths: Sequence[Path]) -> list[str]:
    """Labels of the bags: the bag's name, with its parent's where names repeat."""
    names = [p.stem if p.suffix == '.mcap' else p.name for p in paths]
    if len(set(names)) == len(names):
        return names
    full = [f'{p.resolve().parent.name}/{name}' for p, name in zip(paths, names, strict=True)]
    return full if len(set(full)) == len(full) else [f'{i + 1}:{x}' for i, x in enumerate(full)]


def file_name(name: str) -> str:
    """``name`` with what a file name should not hold replaced by ``_``."""
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', name)


def metrics_document(report: BagReport) -> dict[str, Any]:
    """The ``metrics.json`` mapping of one bag (the keys of ``fftsm simulate``'s, and 'bag')."""
    return {'scenario': report.scenario, 'bag': str(report.path), **report.metrics}


def details_document(report: BagReport) -> dict[str, Any]:
    """The ``report.json`` mapping of one bag: counts, coverage, notes, parameter changes."""
    return {
        'bag': str(report.path), 'states': int(report.series['t'].size),
        'topics': report.topics, 'coverage': report.coverage, 'notes': list(report.notes),
        'completeness': (report.completeness.as_dict() if report.completeness is not None
                         else None),
        'metric_rows': report.metric_rows,
        'description': report.description.as_dict(),
        'timing': {node: t.statistics for node, t in report.timing.items()},
        'parameter_changes': [{'t': ch.t, 'log_time_ns': ch.log_time_ns, 'node': ch.node,
                               'name': ch.name, 'value': ch.value} for ch in report.changes],
    }
