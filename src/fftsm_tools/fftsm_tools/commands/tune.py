"""``fftsm tune``: a budgeted search over a law's gains for a scenario (docs/tuning.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        'tune', help="search a law's gains for a scenario (Optuna; resumable)",
        description='Search the gains of a control law for a scenario: the trials run headless, '
        'stepped together in rounds, and the study is kept in DIR/study.db, so an interrupted '
        'study (Ctrl-C) resumes where it stopped when the same command is given again. A trial '
        'is feasible when it does not diverge, settles in position (1e-3 rad) within the '
        "scenario's duration and keeps every joint's peak torque within the torque limit; the "
        'best is the feasible trial that settles first. Writes DIR/scenario.yaml (the scenario '
        'with the tuned gains), DIR/controller_node.yaml (a --params-file for controller_node), '
        'DIR/summary.json, DIR/trials.csv, DIR/pareto.png and DIR/convergence.png. Exit status: '
        '0 when the study ran (the summary says whether any trial was feasible), 2 for bad '
        'input, 130 when interrupted (what finished is kept and written).')
    parser.add_argument('scenario', nargs='?',
                        help='scenario name in config/scenarios (e.g. paper_case1) or a YAML path')
    parser.add_argument('--out', type=Path, help='output directory (holds the resumable study)')
    parser.add_argument('--law', default='nfsms',
                        help='the law whose gains are searched: nfsms (default), a law of '
                        'fftsm compare, or a plug-in named module:Class or by its fftsm.laws '
                        'entry point (its gains fields with a search range: docs/benchmark.md)')
    parser.add_argument('--trials', type=int, default=200,
                        help='trials in the study, those of earlier invocations included '
                        '(default 200)')
    parser.add_argument('--seed', type=int, default=0,
                        help="the sampler's seed: the same seed gives the same study (default 0)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=1,
                       help='local worker processes (default 1: this process)')
    where.add_argument('--dask', metavar='ADDRESS',
                       help='run the trials on the workers of this Dask scheduler')
    parser.add_argument('--torque-limit', metavar='VALUE',
                        help="peak torque allowed, N*m: one number, or one per joint "
                        "separated by commas (default: the URDF's effort limits)")
    parser.add_argument('--space', type=Path, metavar='FILE',
                        help='YAML narrowing the search space: {search: {gain: [low, high]}, '
                        'fixed: {gain: value}} (docs/tuning.md)')
    parser.add_argument('--per-joint', choices=('inertia', 'free', 'none'), default='inertia',
                        help='how the per-joint gains k_joint, gamma_joint are searched: '
                        "inertia (default): one exponent p each, joint i scaled by (m_i / "
                        "m_max)^-p of the joints' nominal inertias; free: one dimension a "
                        "joint; none: not at all (the paper's scalar gains)")
    parser.add_argument('--list-space', action='store_true',
                        help="print the law's search space (after --space) and exit")
    parser.add_argument('--sampler', choices=('tpe', 'random'), default='tpe',
                        help="tpe: Optuna's TPE with constraints (default); random: uniform "
                        '(log-uniform) random search, the baseline')
    parser.add_argument('--multi-objective', action='store_true',
                        help='search settling time, peak torque and torque total variation '
                        'together (a Pareto front) instead of settling time alone')
    parser.add_argument('--round', type=int, default=8, metavar='N',
                        help='trials asked for and run together at a time (default 8: a '
                        'smaller round lets the sampler learn more often, a larger one steps '
                        'more trials together)')
    parser.add_argument('--startup', type=int, metavar='N',
                        help='random trials before TPE models the results (default: a tenth '
                        'of --trials, at least 10)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--quiet', action='store_true', help='no progress bar or lines')
    parser.set_defaults(func=run)


def _fail(text: str) -> int:
    print(f'fftsm tune: {text}', file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.scenario import ScenarioError, load_scenario
    from fftsm_tools.studies.tuning.space import (
        joint_inertias,
        load_space_file,
        search_space,
        torque_limit,
    )

    try:
        user = None if args.space is None else load_space_file(args.space)
        scenario = None if args.scenario is None else load_scenario(args.scenario)
        inertia = None if scenario is None or args.per_joint != 'inertia' else \
            joint_inertias(scenario)
        space = search_space(args.law, user, None if scenario is None else scenario.robot.n,
                             args.per_joint, inertia)
    except (ScenarioError, ToolsError) as err:
        return _fail(str(err))
    if args.list_space:
        print('\n'.join(space.describe()))
        return 0
    if scenario is None or args.out is None:
        return _fail('give a SCENARIO and --out DIR (or --list-space)')
    for name in ('trials', 'workers', 'round'):
        value = getattr(args, name)
        if value < 1:
            return _fail(f'--{name}: expected an integer >= 1, got {value!r}')
    try:
        limit = torque_limit(args.torque_limit, scenario.robot.effort_limits(),
                              scenario.robot.n)
        _check_out(args.out)
    except ToolsError as err:
        return _fail(str(err))
    return _tune(args, scenario, space, limit)


def _check_out(out: Path) -> None:
    """``out`` is a directory this command may use: new, empty, or holding a study."""
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.studies.tuning.study import STUDY_DB

    if out.exists() and not out.is_dir():
        raise ToolsError(f'--out {str(out)!r} is a file, not a directory')
    if out.is_dir() and any(out.iterdir()) and not (out / STUDY_DB).exists():
        raise ToolsError(f'--out {str(out)!r} is not empty and holds no fftsm tune study: '
                         'choose a new or empty directory')
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ToolsError(f'cannot use --out {str(out)!r}: {err.strerror or err}') from err


def _tune(args: argparse.Namespace, scenario: Any, space: Any, limit: tuple[float, ...]
          ) -> int:
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.studies.tuning.evaluators import evaluator_for
    from fftsm_tools.studies.tuning.outputs import summary_line, write_outputs
    from fftsm_tools.studies.tuning.study import (
        OBJECTIVES,
        TuneSettings,
        document_digest,
        run_tune,
    )

    startup = args.startup if args.startup is not None else max(10, args.trials // 10)
    settings = TuneSettings(scenario.name, document_digest(scenario.document), space, limit,
                            OBJECTIVES if args.multi_objective else OBJECTIVES[:1],
                            args.sampler, args.seed, startup)
    progress = None if args.quiet else _progress(args.trials, sys.stderr.isatty())
    try:
        evaluator = evaluator_for(args.workers, args.dask)
    except ToolsError as err:
        return _fail(str(err))
    try:
        result = run_tune(settings, scenario.document, scenario.source, args.out, args.trials,
                          evaluator, args.round, progress)
    except ToolsError as err:
        return _fail(str(err))
    finally:
        evaluator.close()
        if progress is not None:
            progress.close()
    write_outputs(result, scenario.document, scenario.source, args.out,
                  plots=not args.no_plots)
    print(summary_line(result))
    if result.interrupted:
        print(f'fftsm tune: interrupted after {len(result.trials)} of {args.trials} trials; '
              'the same command resumes the study', file=sys.stderr)
        return 130
    return 0


class _progress:  # noqa: N801 (a callable, named as the function it stands for)
    """A progress bar on a terminal, a line a round off it."""

    def __init__(self, total: int, tty: bool) -> None:
        self.tty = tty
        self.bar: Any = None
        if tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc='tune', unit='trial', file=sys.stderr)

    def __call__(self, done: int, total: int, best: Any) -> None:
        text = 'no feasible trial yet'
        if best is not None and best.outcome.feasible:
            text = f'best {best.outcome.settling:.3f} s (trial {best.number})'
        if self.bar is not None:
            self.bar.n = done
            self.bar.set_postfix_str(text)
        else:
            print(f'tune: {done}/{total} trials, {text}', file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
