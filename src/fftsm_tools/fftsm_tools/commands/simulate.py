"""``fftsm simulate``: one scenario headless (plant + law in one process)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import cast


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        'simulate', help='run one scenario headless and write its time series, metrics, plots',
        description='Run a scenario headless at its fixed step (deterministic: the same numbers '
        'on every run). Writes DIR/timeseries.npz, DIR/metrics.json, DIR/scenario.yaml and '
        'plots (PNG). A run that diverges (docs/faults.md) stops there, keeps what it wrote '
        'and says so in one line. Exit status: 0, 3 when the run diverged, 2 on bad input.')
    parser.add_argument('--scenario', required=True,
                        help='scenario name in config/scenarios (e.g. paper_case1) or a YAML path')
    parser.add_argument('--out', required=True, type=Path, help='output directory')
    parser.add_argument('--duration', type=float, help='override the scenario duration (s)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from fftsm_msgs_py.divergence import EXIT_DIVERGED
    from fftsm_tools.headless.loop import run_headless, write_run
    from fftsm_tools.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario, args.duration)
    except ScenarioError as err:
        print(f'fftsm simulate: {err}', file=sys.stderr)
        return 2
    result = run_headless(scenario, progress=not args.quiet)
    write_run(result, args.out, plots=not args.no_plots)
    m = result.metrics
    peak = cast(float | None, m['peak_torque_Nm'])  # (metrics.json: compute_metrics' keys)
    print(json.dumps({'scenario': scenario.name, 'out': str(args.out),
                      'settling_time_s': m['settling_time_s'],
                      'peak_torque_Nm': None if peak is None else round(peak, 1)}))
    if result.divergence is not None:
        print(f'fftsm simulate: {result.divergence.line()}', file=sys.stderr)
        return EXIT_DIVERGED
    return 0
