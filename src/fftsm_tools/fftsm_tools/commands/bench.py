"""``fftsm bench``: every law tuned under one budget, then swept over six perturbations
(docs/benchmark.md)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

#: ``--trials`` by default: the default bench then fits in 20 minutes on 2 CPUs
#: (docs/benchmark.md "Speed").
DEFAULT_TRIALS = 60


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        'bench', help='tune every law under one budget, then score each over six '
        'perturbations (resumable)',
        description='The fair benchmark: every law is tuned with fftsm tune under the same '
        'trial budget, torque limit and nominal scenario, then each tuned law is run over '
        'LEVELS levels (none to severe) x SEEDS seeds of each perturbation (sensor noise, '
        'delay, lag, model error, disturbance amplitude, pushes) and over decades of the '
        'initial error. Writes DIR/bench.json (every score and success fraction), '
        'DIR/bench.md (the tables), DIR/robustness_curves.png, DIR/robustness_heatmap.png '
        'and DIR/settling_vs_error.png; the studies live in DIR/tune/<law> and '
        'DIR/runs/<law>/<perturbation>, so the same command resumes an interrupted bench. '
        'Exit status: 0 done, 2 bad input, 130 interrupted (what finished is kept).')
    parser.add_argument('--out', type=Path, required=True, help='output directory')
    parser.add_argument('--laws', help='comma list of laws (default: the 7 built-in ones; '
                        'any law fftsm tune accepts)')
    parser.add_argument('--scenario', default='paper_case1',
                        help='the nominal scenario: a name in config/scenarios or a YAML path '
                        '(default paper_case1)')
    parser.add_argument('--perturbations', help='comma list of sensor_noise, delay, lag, '
                        'model_error, disturbance, pushes (default: all six)')
    parser.add_argument('--trials', type=int, default=DEFAULT_TRIALS,
                        help=f'tuning trials a law (default {DEFAULT_TRIALS})')
    parser.add_argument('--levels', type=int, default=11,
                        help='levels a perturbation, none to severe (default 11)')
    parser.add_argument('--seeds', type=int, default=5,
                        help='seeds a level of a seeded perturbation (default 5)')
    parser.add_argument('--seed', type=int, default=0,
                        help="the tuner's and the perturbations' seed (default 0)")
    parser.add_argument('--torque-limit', metavar='VALUE',
                        help='the common torque limit, N*m: one number or one a joint separated '
                        "by commas (default: the URDF's effort limits)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=None,
                       help='local worker processes (default: one a CPU of this machine)')
    where.add_argument('--dask', metavar='ADDRESS',
                       help='run the trials and runs on the workers of this Dask scheduler')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--quiet', action='store_true', help='no progress bar or lines')
    parser.set_defaults(func=run)


def _fail(text: str) -> int:
    print(f'fftsm bench: {text}', file=sys.stderr)
    return 2


def _laws(text: str | None) -> tuple[str, ...]:
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.studies.tuning.space import LAWS, search_space

    if text is None:
        return LAWS
    names = [x.strip() for x in text.split(',') if x.strip()]
    if not names:
        raise ToolsError(f'--laws {text!r}: expected a comma list of laws')
    if len(set(names)) != len(names):
        raise ToolsError(f'--laws {text!r}: a law is given twice')
    for name in names:
        search_space(name)  # (an unknown law raises with the known ones)
    return tuple(names)


def run(args: argparse.Namespace) -> int:
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.studies.bench.perturbations import parse_names
    from fftsm_tools.studies.bench.report import BENCH_MD, summary_line, write_outputs
    from fftsm_tools.studies.bench.runner import BenchSettings, run_bench

    for name in ('trials', 'levels', 'seeds'):
        value = getattr(args, name)
        if value < (2 if name == 'levels' else 1):
            return _fail(f'--{name}: expected an integer >= {2 if name == "levels" else 1}, '
                         f'got {value!r}')
    if args.seed < 0:
        return _fail(f'--seed: expected an integer >= 0, got {args.seed!r}')
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        return _fail(f'--workers: expected an integer >= 1, got {workers!r}')
    try:
        settings = BenchSettings(_laws(args.laws), args.scenario,
                                 tuple(parse_names(args.perturbations)), args.trials,
                                 args.levels, args.seeds, args.seed, args.torque_limit,
                                 workers, args.dask)
    except ToolsError as err:
        return _fail(str(err))

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    try:
        result = run_bench(settings, args.out, quiet=args.quiet, log=say)
    except ToolsError as err:
        return _fail(str(err))
    except KeyboardInterrupt:
        print('fftsm bench: interrupted; what finished is kept and the same command resumes',
              file=sys.stderr)
        return 130
    doc = write_outputs(result, args.out, plots=not args.no_plots)
    print(summary_line(doc))
    print(f'bench: {result.computed} trials and runs computed in {result.wall_s:.1f} s; '
          f'{args.out / BENCH_MD}')
    return 0
