"""``fftsm sweep``: a study (Monte Carlo runs, gain sweeps) of headless runs; docs/sweeps.md."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fftsm_tools.argtypes import int_at_least


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from fftsm_tools.studies.sweep.executors import DEFAULT_BATCH

    parser = sub.add_parser(
        'sweep', help='run a study (grids, random samples) of headless runs; resumable',
        description='Expand a study spec (docs/sweeps.md) into runs, validate every run '
        'before any starts, run the pending ones headless and write DIR/results.csv (one row '
        'per run), DIR/runs/<id>.json (one per completed run: a second invocation recomputes '
        'nothing), DIR/spec.yaml (the resolved spec), DIR/summary.json and plots. A failed run '
        'is recorded with its error, a run that diverges with its divergence (status '
        'diverged); the study goes on. Exit status: 0 when the study ran (whatever its runs '
        'gave), 2 on a bad spec.')
    parser.add_argument('spec', type=Path, metavar='SPEC.yaml', help='the study spec')
    parser.add_argument('--out', required=True, type=Path, metavar='DIR',
                        help='output directory (re-use it to resume)')
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int_at_least(1), default=1, metavar='N',
                       help='local worker processes (default 1: in this process)')
    where.add_argument('--dask', metavar='ADDRESS',
                       help='run on this existing Dask scheduler (e.g. tcp://127.0.0.1:8786); '
                       'its workers need the fftsm packages installed')
    parser.add_argument('--batch', type=int_at_least(1), default=DEFAULT_BATCH, metavar='N',
                        help='step up to N runs of one robot and plant model together (each '
                        'run gives the result it gives alone; 1: one run at a time; default '
                        f'{DEFAULT_BATCH})')
    parser.add_argument('--retry-errors', action='store_true',
                        help='recompute runs stored with status error')
    parser.add_argument('--dry-run', action='store_true',
                        help='validate the spec and print the number of runs; run nothing')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fftsm_tools.studies.sweep import SweepError, load_study, run_study
    from fftsm_tools.studies.sweep.executors import start_forkserver

    if args.workers > 1 and not args.dry_run:
        start_forkserver()  # the workers' imports on another CPU while the study is parsed
    try:
        study = load_study(args.spec)
        if args.dry_run:
            print(json.dumps({'study': study.name, 'runs': len(study.runs),
                              'factors': {f.name: len(f.levels) for f in study.factors},
                              'columns': list(study.columns)}))
            return 0
        outcome = run_study(study, args.out, workers=args.workers, dask_address=args.dask,
                            progress=not args.quiet, retry_errors=args.retry_errors,
                            plots=not args.no_plots, batch=args.batch)
    except SweepError as err:
        print(f'fftsm sweep: {err}', file=sys.stderr)
        return 2
    theorem1 = outcome.summary['theorem1']
    print(json.dumps({'study': study.name, 'out': str(args.out), 'runs': outcome.runs,
                      'ok': outcome.ok, 'failed': outcome.failed, 'diverged': outcome.diverged,
                      'executed': outcome.executed,
                      'reused': outcome.reused, 'wall_s': round(outcome.wall_s, 2),
                      'max_settling_time_s': theorem1['max_settling_time_s.position'],
                      'theorem1_sliding_bound_s': theorem1['sliding_bound_s']}))
    return 0
