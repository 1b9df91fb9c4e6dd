"""``fftsm report``: bags of runs -> metrics, parameter changes, plots and an HTML page."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from fftsm_tools.argtypes import int_at_least


def register(sub: Any) -> None:
    parser = sub.add_parser(
        'report', help='metrics, parameter changes and plots of recorded runs (rosbag2 bags)',
        description='Read rosbag2 bags (written by fftsm record, or any MCAP bag with the '
        'stack topics), rebuild the time series of fftsm simulate, compute the docs/design.md '
        'metrics and write DIR/metrics.json (one mapping per bag name for several bags), '
        'DIR/report.json (message counts, coverage, parameter changes), the series (.npz), '
        'the plots (several bags overlaid, parameter changes marked on the time axis) and '
        'DIR/index.html. See docs/reports.md.')
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG',
                        help='bag directory (with metadata.yaml) or .mcap file')
    parser.add_argument('--out', required=True, type=Path, help='output directory')
    parser.add_argument('--controller-node', default=None,
                        help='node whose ~/ introspection topics to read '
                        '(default: controller_node)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--workers', type=int_at_least(1), default=None, metavar='N',
                        help='processes that draw the figures, this one included (default: 2 '
                        'when this process may use 2 CPUs or more, else 1; see '
                        'docs/reports.md)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fftsm_msgs_py.contract import CONTROLLER_NODE
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.figures.pool import default_workers
    from fftsm_tools.report import run_names, write_report

    try:
        if args.out.exists() and not args.out.is_dir():
            raise ToolsError(f'--out {str(args.out)!r} is a file, not a directory')
        reports = write_report(args.bags, args.out, args.controller_node or CONTROLLER_NODE,
                               plots=not args.no_plots, progress=not args.quiet,
                               workers=args.workers or default_workers())
    except ToolsError as err:
        print(f'fftsm report: {err}', file=sys.stderr)
        return 2
    except OSError as err:  # an unwritable or impossible --out
        print(f'fftsm report: cannot write the report into {str(args.out)!r}: '
              f'{err.strerror or err}', file=sys.stderr)
        return 2
    summary = {name: {'settling_time_s': r.metrics['settling_time_s'],
                      'samples': r.metrics['samples'],
                      'parameter_changes': len(r.changes)}
               for name, r in zip(run_names(args.bags), reports, strict=True)}
    print(json.dumps({'out': str(args.out / 'index.html'), 'bags': summary}))
    return 0
