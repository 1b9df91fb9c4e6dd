"""``fftsm reproduce``: the paper's four cases and its figures 1-6."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, cast

PAPER_CASES = ('paper_case1', 'paper_case2', 'paper_case3', 'paper_case4')
#: What the paper reports for its case 1 (section 4), s.
PAPER_SETTLING_S = {'position': 0.793, 'velocity': 0.912}


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        'reproduce', help="reproduce the paper's four cases and figures 1-6",
        description="Run the paper's four initial states headless and write figures 1-6 "
        '(errors, torques, adaptive estimates, four-case overlays), DIR/summary.json and '
        "DIR/summary.md (a table beside the paper's 0.793 s / 0.912 s). A case that diverges "
        '(docs/faults.md) is in the table as diverged, with one line on stderr. Exit status: '
        '0, 3 when a case diverged, 2 on bad input.')
    parser.add_argument('--out', required=True, type=Path, help='output directory')
    parser.add_argument('--duration', type=float, help='override the scenario duration (s)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=run)


def _fmt(x: float | str | None, digits: int = 3) -> str:
    return 'never' if x is None else x if isinstance(x, str) else f'{x:.{digits}f}'


def _number(x: float | None, spec: str) -> str:
    return 'n/a' if x is None else format(x, spec)


def summary_markdown(cases: dict[str, dict[str, Any]]) -> str:
    lines = ['| case | t_s position (s), 1e-3 rad | t_s velocity (s), 1e-2 rad/s | '
             'final abs e1 (rad) | final abs e2 (rad/s) | peak torque (N*m) |',
             '|---|---|---|---|---|---|']
    for name, m in cases.items():
        ts = m['settling_time_s']
        fe = m['final_abs_error']
        lines.append(f'| {name} | {_fmt(ts["position"])} | {_fmt(ts["velocity"])} | '
                     f'{_number(fe["position"], ".2e")} | {_number(fe["velocity"], ".2e")} | '
                     f'{_number(m["peak_torque_Nm"], ".0f")} |')
    lines.append(f'| paper (section 4) | {PAPER_SETTLING_S["position"]} | '
                 f'{PAPER_SETTLING_S["velocity"]} | | | |')
    return '\n'.join(lines) + '\n'


def run(args: argparse.Namespace) -> int:
    from fftsm_msgs_py.contract import C_HAT_LABELS
    from fftsm_msgs_py.divergence import EXIT_DIVERGED
    from fftsm_tools.analysis.metrics import POSITION_TOL, VELOCITY_TOL
    from fftsm_tools.figures.runs import (
        TORQUE_LINTHRESH,
        plot_joints,
        plot_overlay_norm,
        save_figure_data,
    )
    from fftsm_tools.headless.loop import run_headless, write_run
    from fftsm_tools.scenario import ScenarioError, load_scenario

    out: Path = args.out
    try:
        scenarios = [load_scenario(name) for name in PAPER_CASES]
        if args.duration is not None:
            scenarios = [s.with_duration(args.duration) for s in scenarios]
    except ScenarioError as err:
        print(f'fftsm reproduce: {err}', file=sys.stderr)
        return 2
    results = {}
    for i, scenario in enumerate(scenarios, 1):
        if not args.quiet:
            print(f'[{i}/{len(scenarios)}] {scenario.name}', file=sys.stderr)
        result = run_headless(scenario, progress=not args.quiet)
        write_run(result, out / scenario.name, plots=False)
        results[scenario.name] = result
    first = results[PAPER_CASES[0]].series
    runs = {name: r.series for name, r in results.items()}
    figures = {
        'fig1_position_errors.png': plot_joints(
            first, 'e1', 'e1 (rad)', 'Fig. 1: position tracking errors (case 1)',
            out / 'fig1_position_errors.png', t_max=3.0),
        'fig2_velocity_errors.png': plot_joints(
            first, 'e2', 'e2 (rad/s)', 'Fig. 2: velocity tracking errors (case 1)',
            out / 'fig2_velocity_errors.png', t_max=3.0),
        'fig3_torques.png': plot_joints(
            first, 'tau', 'tau (N*m)', 'Fig. 3: control input torques (case 1)',
            out / 'fig3_torques.png', linthresh=TORQUE_LINTHRESH),
        'fig4_adaptive_estimates.png': plot_joints(
            first, 'c_hat', 'c_hat (-)', 'Fig. 4: adaptive estimates of c_m (case 1)',
            out / 'fig4_adaptive_estimates.png', labels=C_HAT_LABELS),
        'fig5_position_error_cases.png': plot_overlay_norm(
            runs, 'e1', POSITION_TOL, 'max_i |e1_i| (rad)',
            'Fig. 5: position tracking error, four initial states',
            out / 'fig5_position_error_cases.png'),
        'fig6_velocity_error_cases.png': plot_overlay_norm(
            runs, 'e2', VELOCITY_TOL, 'max_i |e2_i| (rad/s)',
            'Fig. 6: velocity tracking error, four initial states',
            out / 'fig6_velocity_error_cases.png'),
    }
    save_figure_data(out, figures)
    cases = {name: r.metrics for name, r in results.items()}
    settled = [cast(dict[str, Any], m['settling_time_s']) for m in cases.values()]
    spread = {}
    for key in ('position', 'velocity'):
        values = [s[key] for s in settled]
        spread[key] = None if not all(isinstance(v, float) for v in values) else \
            {'min': min(values), 'max': max(values)}
    summary = {'cases': cases, 'spread_s': spread, 'paper_settling_time_s': PAPER_SETTLING_S,
               'all_within_1s': all(isinstance(s[k], float) and s[k] < 1.0 for s in settled
                                    for k in ('position', 'velocity'))}
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
    table = summary_markdown(cases)
    (out / 'summary.md').write_text('# fftsm reproduce: the paper scenario\n\n' + table,
                                    encoding='utf-8')
    print(table, end='')
    diverged = {name: r.divergence for name, r in results.items() if r.divergence is not None}
    for name, divergence in diverged.items():
        print(f'fftsm reproduce: {name}: {divergence.line()}', file=sys.stderr)
    return EXIT_DIVERGED if diverged else 0
