"""``fftsm compare``: the proposed law and every comparison law on the same plant and scenario.

The command line around :mod:`fftsm_tools.studies.comparison` (which runs the laws and sums
them up): its options, the files it writes and its exit status. ``--laws`` also takes plug-in
laws (``module:Class``, an ``fftsm.laws`` entry point: docs/benchmark.md); by default the
built-in laws run.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fftsm_tools.studies.comparison import (
    comparison_markdown,
    describe_laws,
    law_names,
    law_summary,
    plot_torque_overlay,
    run_comparison,
    surface_error_part,
    with_law,
)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        'compare', help='run the proposed law and every comparison law on one scenario',
        description='Run the proposed NFSMS law and the comparison laws (the proposed law '
        'without adaptation, classic fixed-time, Ni- and Cao-type surfaces, a linear '
        'boundary-layer SMC, computed-torque PD) headless on the same plant and scenario. '
        'Writes DIR/comparison.json, DIR/comparison.md (two Markdown tables: the metrics; '
        "the peak torque's time and adaptive share, the surface at the start and over the "
        "second half, the surface laws' phi at 1e-3 rad) and overlay plots "
        '(position and velocity error norms on log axes, torque). A law whose run diverges '
        '(docs/faults.md) is in the table as diverged, with one line on stderr. Exit status: '
        '0, 3 when a run diverged, 2 on bad input.')
    parser.add_argument('--out', required=True, type=Path, help='output directory')
    parser.add_argument('--scenario', default='paper_case1',
                        help='scenario name in config/scenarios or a YAML path '
                        '(default paper_case1)')
    parser.add_argument('--duration', type=float, help='override the scenario duration (s)')
    parser.add_argument('--laws', help='comma-separated laws: built-in names, plug-ins as '
                        'module:Class or the name of an fftsm.laws entry point (default: '
                        'every built-in law)')
    parser.add_argument('--law-options', action='append', default=[], metavar='LAW=YAML',
                        help="options of one law (its controller.law_options, YAML), e.g. "
                        "'computed_torque_pd={omega: 40}'; repeatable, one law each (by "
                        'default every law runs with its documented defaults)')
    parser.add_argument('--series', action='store_true',
                        help="also write each law's DIR/LAW/timeseries.npz and metrics.json")
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    parser.set_defaults(func=run)


def parse_law_options(items: Sequence[str], laws: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``['computed_torque_pd={omega: 40}', ...]`` -> law -> options; ToolsError naming the
    item for a bad one."""
    import yaml

    from fftsm_tools.errors import ToolsError

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        law, sep, text = item.partition('=')
        if not sep or law not in laws:
            raise ToolsError(f'--law-options {item!r}: expected LAW=YAML with LAW one of the '
                             f'laws compared: {", ".join(laws)}')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ToolsError(f'--law-options {item!r}: not YAML: {err}') from err
        if not isinstance(value, dict) or law in out:
            raise ToolsError(f'--law-options {item!r}: expected one mapping per law, e.g. '
                             f"'{law}={{key: value}}'")
        out[law] = value
    return out


def run(args: argparse.Namespace) -> int:
    from fftsm_msgs_py.divergence import EXIT_DIVERGED
    from fftsm_tools.analysis.metrics import POSITION_TOL, VELOCITY_TOL
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.headless.loop import write_run
    from fftsm_tools.scenario import ScenarioError, load_scenario

    descriptions = law_names()
    laws = list(descriptions)
    try:
        if args.laws is not None:
            laws = [name.strip() for name in args.laws.split(',') if name.strip()]
            descriptions = describe_laws(laws)
        scenario = load_scenario(args.scenario, args.duration)
        options = parse_law_options(args.law_options, laws)
        for name, values in options.items():
            with_law(scenario, name, values)  # (a bad option: refused before anything runs)
    except (ScenarioError, ToolsError) as err:
        print(f'fftsm compare: {err}', file=sys.stderr)
        return 2
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    results = run_comparison(scenario, laws, progress=not args.quiet, options=options)
    summary = {name: {**law_summary(r.series, r.metrics),
                      'law_options': options.get(name, {}),
                      'surface_phi_rad_s': surface_error_part(name,
                                                              scenario.controller.gains)}
               for name, r in results.items()}
    document = {'scenario': scenario.name, 'duration_s': scenario.duration, 'dt_s': scenario.dt,
                'descriptions': {name: descriptions[name] for name in laws}, 'laws': summary}
    (out / 'comparison.json').write_text(json.dumps(document, indent=2) + '\n',
                                         encoding='utf-8')
    table = comparison_markdown(summary, descriptions)
    (out / 'comparison.md').write_text(
        f'# fftsm compare: {scenario.name}, {scenario.duration:g} s\n\n'
        'Settling time: the earliest t after which max_i |e_i| stays within 1e-3 rad '
        '(positions) or 1e-2 rad/s (velocities) to the end of the run. "2nd half": the same '
        'window for every law. TV: total variation sum_k ||tau_(k+1) - tau_k||_1; chattering: '
        'TV per second.\n\n' + table, encoding='utf-8')
    if args.series:
        for name, result in results.items():
            write_run(result, out / name, plots=False)
    if not args.no_plots:
        from fftsm_tools.figures.runs import plot_overlay_norm, save_figure_data

        runs = {name: r.series for name, r in results.items()}
        save_figure_data(out, {
            'position_error_norm.png': plot_overlay_norm(
                runs, 'e1', POSITION_TOL, 'max_i |e1_i| (rad)',
                f'Position error, {scenario.name}', out / 'position_error_norm.png'),
            'velocity_error_norm.png': plot_overlay_norm(
                runs, 'e2', VELOCITY_TOL, 'max_i |e2_i| (rad/s)',
                f'Velocity error, {scenario.name}', out / 'velocity_error_norm.png'),
            'torque_norm.png': plot_torque_overlay(runs, out / 'torque_norm.png')})
    print(table, end='')
    diverged = {name: r.divergence for name, r in results.items() if r.divergence is not None}
    for name, divergence in diverged.items():
        print(f'fftsm compare: {name}: {divergence.line()}', file=sys.stderr)
    return EXIT_DIVERGED if diverged else 0
