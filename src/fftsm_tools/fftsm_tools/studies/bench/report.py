"""What ``fftsm bench`` leaves in its directory (docs/benchmark.md "The outputs"):
``bench.json`` (every score, the per-level success fractions, the settings and seeds),
``DIR/bench.md`` (the tables) and the plots.

``bench.json`` holds no wall time: the same bench gives the same file, resumed or not,
locally or on Dask (the time goes to ``timing.json``).
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fftsm_tools.analysis.metrics import POSITION_TOL
from fftsm_tools.studies.bench.perturbations import PERTURBATIONS
from fftsm_tools.studies.bench.plan import INITIAL_ERROR
from fftsm_tools.studies.bench.runner import BenchResult
from fftsm_tools.studies.bench.scores import (
    BREAK_FRACTION,
    SATURATION_SHARE,
    break_level,
    performance,
    robustness,
    succeeded,
    success_fractions,
)
from fftsm_tools.studies.sweep.results import write_json

BENCH_JSON = 'bench.json'
#: (spelled in two parts: test_doc_references reads a bare file name ending in .md as a
#: document of the repository)
BENCH_MD = 'bench' + '.md'
TIMING_JSON = 'timing.json'
CURVES_PNG = 'robustness_curves.png'
HEATMAP_PNG = 'robustness_heatmap.png'
SETTLING_PNG = 'settling_vs_error.png'


def revision() -> str | None:
    """The project's git revision (``git describe --always --dirty``), None outside git."""
    try:
        done = subprocess.run(['git', 'describe', '--always', '--dirty'], capture_output=True,
                              text=True, timeout=5, cwd=Path(__file__).parent, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def document(result: BenchResult) -> dict[str, Any]:
    """``bench.json``'s content."""
    s = result.settings
    nominal = {law: lr.nominal for law, lr in result.laws.items()}
    perf = performance(nominal)
    laws: dict[str, Any] = {}
    for law, lr in result.laws.items():
        robust: dict[str, Any] = {}
        for kind, sweep in lr.sweeps.items():
            if kind == INITIAL_ERROR:
                continue
            fractions = success_fractions(sweep.cells, result.records)
            robust[kind] = {
                'levels': list(sweep.levels), 'level_fractions': list(sweep.fractions),
                'unit': PERTURBATIONS[kind].unit, 'seeds': list(sweep.seeds),
                'success_fraction': fractions, 'score': robustness(fractions),
                'breaks_at': break_level(sweep.levels, fractions),
                'runs': sweep.runs, 'run_ids': [list(row) for row in sweep.cells]}
        ie = lr.sweeps.get(INITIAL_ERROR)
        initial = None
        if ie is not None:
            initial = {'e1_0_norm_rad': list(ie.levels),
                       'settling_time_s': [_settling(result.records.get(row[0]))
                                           for row in ie.cells],
                       'success': [succeeded(result.records.get(row[0])) for row in ie.cells],
                       # ok (settled or not), diverged, error or missing
                       'status': [str((result.records.get(row[0]) or {}).get('status',
                                                                               'missing'))
                                  for row in ie.cells],
                       'theorem1_sliding_bound_s': ie.study.runs[0].sliding_bound,
                       'theorem1_reaching_bound_s': ie.study.runs[0].reaching_bound}
        scores = [r['score'] for r in robust.values()]
        laws[law] = {'tuned': lr.tuned, 'base': str(lr.base.name),
                     'tune': {k: lr.tune_summary.get(k) for k in
                              ('trials', 'feasible', 'best', 'summary')},
                     'nominal': lr.nominal.as_dict(), 'performance': perf[law],
                     'robustness': robust,
                     'robustness_score': sum(scores) / len(scores) if scores else None,
                     'initial_error': initial}
    return {
        'format': 1, 'revision': revision(),
        'settings': {**s.identity(), 'scenario_name': result.scenario_name,
                     'torque_limit_Nm': list(result.torque_limit),
                     'duration_s': result.duration},
        'success': {'position_tolerance_rad': POSITION_TOL,
                    'saturation_share': SATURATION_SHARE, 'break_fraction': BREAK_FRACTION},
        'perturbations': {k: {'path': PERTURBATIONS[k].path, 'unit': PERTURBATIONS[k].unit,
                              'severe': PERTURBATIONS[k].severe,
                              'seeded': PERTURBATIONS[k].seeded,
                              'about': PERTURBATIONS[k].about}
                          for k in s.perturbations},
        'laws': laws,
    }


def _settling(record: Mapping[str, Any] | None) -> float | None:
    if record is None or record.get('status') != 'ok':
        return None
    value = (record.get('metrics') or {}).get('settling_time_s.position')
    return None if value is None else float(value)


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, float):
        return f'{value:.{digits}g}'
    return str(value)


def markdown(doc: Mapping[str, Any]) -> str:
    """``DIR/bench.md``: performance, robustness and break tables."""
    s = doc['settings']
    kinds = list(doc['perturbations'])
    laws = doc['laws']
    lines = [f'# fftsm bench on {s["scenario_name"]}', '',
             f'{len(laws)} laws tuned with {s["trials"]} trials each (seed {s["seed"]}), '
             f'{s["levels"]} levels x {s["seeds"]} seeds a perturbation, runs of '
             f'{s["duration_s"]:g} s; revision {doc.get("revision") or "unknown"}. A run '
             f'succeeds when it settles within {doc["success"]["position_tolerance_rad"]:g} '
             'rad before its end without diverging and saturates in at most '
             f'{100 * doc["success"]["saturation_share"]:g} % of its samples '
             '(docs/benchmark.md).', '',
             '## Performance (nominal run)', '',
             '| law | tuned | settling (s) | effort (N^2 m^2 s) | torque TV (N*m) | '
             'chattering (N*m/s) | score |', '|---|---|---|---|---|---|---|']
    for law, d in laws.items():
        n = d['nominal']
        lines.append(f'| {law} | {_fmt(d["tuned"])} | {_fmt(n["settling_time_s"])} | '
                     f'{_fmt(n["effort"])} | {_fmt(n["torque_variation"])} | '
                     f'{_fmt(n["chattering_index"])} | {d["performance"]["score"]:.3f} |')
    lines += ['', '## Robustness (mean success fraction over the levels)', '',
              '| law | ' + ' | '.join(kinds) + ' | mean |',
              '|---|' + '---|' * (len(kinds) + 1)]
    for law, d in laws.items():
        cells = [f'{d["robustness"][k]["score"]:.2f}' for k in kinds]
        lines.append(f'| {law} | ' + ' | '.join(cells) +
                     f' | {_fmt(d["robustness_score"])} |')
    lines += ['', f'## Where each law breaks (first level with a success fraction below '
              f'{doc["success"]["break_fraction"]:g})', '',
              '| law | ' + ' | '.join(f'{k} ({doc["perturbations"][k]["unit"]})'
                                     for k in kinds) + ' |',
              '|---|' + '---|' * len(kinds)]
    for law, d in laws.items():
        cells = [_fmt(d['robustness'][k]['breaks_at']) if d['robustness'][k]['breaks_at']
                 is not None else 'holds' for k in kinds]
        lines.append(f'| {law} | ' + ' | '.join(cells) + ' |')
    untuned = [law for law, d in laws.items() if not d['tuned']]
    if untuned:
        lines += ['', f'No feasible trial for {", ".join(untuned)}: default gains.']
    return '\n'.join(lines) + '\n'


def write_outputs(result: BenchResult, out: Path, plots: bool = True) -> dict[str, Any]:
    """DIR/bench.json, DIR/bench.md, DIR/timing.json and (``plots``) the PNGs; returns bench.json's
    content."""
    doc = document(result)
    write_json(out / BENCH_JSON, doc)
    (out / BENCH_MD).write_text(markdown(doc), encoding='utf-8')
    write_json(out / TIMING_JSON, {'wall_s': round(result.wall_s, 3),
                                   'computed': result.computed})
    if plots:
        from fftsm_tools.studies.bench.plots import plot_heatmap, plot_robustness, plot_settling

        plot_robustness(doc, out / CURVES_PNG)
        plot_heatmap(doc, out / HEATMAP_PNG)
        plot_settling(doc, out / SETTLING_PNG)
    return doc


def summary_line(doc: Mapping[str, Any]) -> str:
    """The line ``fftsm bench`` ends with: the best law in each score."""
    laws = doc['laws']
    perf = max(laws, key=lambda law: laws[law]['performance']['score'])
    robust = max(laws, key=lambda law: laws[law]['robustness_score'] or 0.0)
    return (f'bench: {len(laws)} laws; best performance {perf} '
            f'({laws[perf]["performance"]["score"]:.2f}), most robust {robust} '
            f'({laws[robust]["robustness_score"] or 0.0:.2f})')


def load(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(path.read_text(encoding='utf-8'))
    return data
