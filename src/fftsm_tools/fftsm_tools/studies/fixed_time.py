"""``fftsm fixed-time``: settling times of the fixed-time stable systems of Theorem 1 and Remark 2.

For log-spaced initial states y(0) it computes, with
:func:`fftsm_controller.law.settling.settling_time`, the time each system needs to bring
|y| down to ``--tol``: the proposed system of eq. (3), Ni et al.'s and Cao et al.'s systems
(Remark 2) and the classic fixed-time system, all with the same k1, k2, alpha, beta. It writes

- ``DIR/fixed_time.json``: the parameters, and per system its bound (s), the y(0) values, the
  settling times (s), the largest one and whether each stayed below the bound; plus the verdict
  on Remark 2 (the proposed system settles faster than Ni's and Cao's from every y(0));
- ``DIR/fixed_time.png``: settling time vs y(0) (log axis), bounds as dashed lines;

and prints a short table. See ``docs/fixed_time.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fftsm_tools.argtypes import int_at_least

if TYPE_CHECKING:
    from fftsm_controller.law.fixed_time import FixedTimeSystem

JSON_NAME = 'fixed_time.json'
PNG_NAME = 'fixed_time.png'

# The paper's section 4 values read as Theorem 1's parameters; the same numbers as
# fftsm_controller.law.fixed_time.PAPER_PARAMETERS (a test checks they agree). Kept as text here
# so that ``fftsm --help`` shows them without importing numpy.
_PAPER_DEFAULTS: dict[str, str] = {
    'k1': '0.8',
    'k2': '0.6',
    'alpha': '9/7',
    'beta': '15/17',
    's1': '0.5',
    's2': '0.5',
    's3': '1',
}
_HELP: dict[str, str] = {
    'k1': 'gain k1 > 0 of the high-power term, 1/s',
    'k2': 'gain k2 > 0 of the low-power term, 1/s',
    'alpha': 'exponent alpha > 1 (|y| > 1)',
    'beta': 'exponent beta (|y| < 1): 1/2 < beta < 1 for the proposed system',
    's1': 'N(y) amplitude s1 > 0 (proposed system only)',
    's2': 'N(y) scale s2 > 0 (proposed system only)',
    's3': 'N(y) power s3 > 0 (proposed system only)',
}


def _number(text: str) -> float:
    """A real number written as a decimal or a fraction ``p/q`` (e.g. ``9/7``)."""
    try:
        return float(Fraction(text))
    except (ValueError, ZeroDivisionError) as err:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number or a fraction p/q') from err


def _positive_number(text: str) -> float:
    value = _number(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f'{text!r} must be > 0')
    return value


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``fixed-time`` parser and set its ``func``."""
    parser = subparsers.add_parser(
        'fixed-time',
        help='settling time vs initial state of the fixed-time stable systems (Theorem 1, '
        'Remark 2), with their bounds',
        description='Compute the settling times of the proposed fast fixed-time stable system '
        '(eq. (3)) and of the Ni et al., Cao et al. and classic fixed-time systems from '
        'log-spaced initial states; write DIR/fixed_time.json and DIR/fixed_time.png and print '
        'a table. Numbers may be given as fractions (e.g. 9/7).',
    )
    parser.add_argument('--out', required=True, type=Path, metavar='DIR', help='output directory')
    parser.add_argument(
        '--tol',
        type=_positive_number,
        default=1e-6,
        help='settled means |y| <= TOL (default: %(default)g)',
    )
    parser.add_argument(
        '--points',
        type=int_at_least(2),
        default=41,
        metavar='N',
        help='number of log-spaced initial states (default: %(default)d)',
    )
    parser.add_argument(
        '--y0-min',
        type=_positive_number,
        default=1e-3,
        help='smallest initial state, > TOL (default: %(default)g)',
    )
    parser.add_argument(
        '--y0-max',
        type=_positive_number,
        default=1e8,
        help='largest initial state (default: %(default)g)',
    )
    for name, default in _PAPER_DEFAULTS.items():
        parser.add_argument(
            f'--{name}',
            type=_number,
            default=default,
            help=f'{_HELP[name]} (default: the paper value {default})',
        )
    parser.set_defaults(func=run)


@dataclass(frozen=True)
class SystemResult:
    """Settling times (s) of one system from each initial state, and its bound (s)."""

    name: str
    label: str
    bound_s: float
    y0: tuple[float, ...]
    settling_time_s: tuple[float, ...]

    @property
    def max_settling_time_s(self) -> float:
        return max(self.settling_time_s)

    @property
    def below_bound(self) -> tuple[bool, ...]:
        return tuple(t <= self.bound_s for t in self.settling_time_s)


def compute(
    systems: Sequence[FixedTimeSystem], y0: Sequence[float], tol: float, progress: bool = True
) -> tuple[SystemResult, ...]:
    """Settling times of every system from every y0 (tqdm progress on stderr)."""
    from tqdm import tqdm

    from fftsm_controller.law.settling import settling_time

    bar = tqdm(
        total=len(systems) * len(y0),
        desc='fixed-time',
        unit='run',
        file=sys.stderr,
        disable=not progress,
    )
    results = []
    with bar:
        for system in systems:
            times = []
            for value in y0:
                times.append(settling_time(system, value, tol))
                bar.update()
            results.append(
                SystemResult(system.name, system.label, system.bound(), tuple(y0), tuple(times))
            )
    return tuple(results)


def remark2_verdict(results: Sequence[SystemResult]) -> dict[str, Any]:
    """Remark 2: the proposed system settles strictly faster than Ni's and Cao's, per y0."""
    by_name = {result.name: result for result in results}
    proposed = by_name['proposed'].settling_time_s
    faster = {
        other: [
            t < t_other
            for t, t_other in zip(proposed, by_name[other].settling_time_s, strict=True)
        ]
        for other in ('ni', 'cao')
    }
    return {
        'claim': 'the proposed system (3) settles faster than Ni et al. and Cao et al. with the '
        'same k1, k2, alpha, beta',
        'proposed_faster_than': faster,
        'holds': all(all(flags) for flags in faster.values()),
    }


def to_json(
    params: dict[str, float], tol: float, results: Sequence[SystemResult]
) -> dict[str, Any]:
    """The content of ``fixed_time.json``."""
    return {
        'parameters': params,
        'tol': tol,
        'systems': [
            {
                'name': result.name,
                'label': result.label,
                'bound_s': result.bound_s,
                'y0': list(result.y0),
                'settling_time_s': list(result.settling_time_s),
                'max_settling_time_s': result.max_settling_time_s,
                'below_bound': list(result.below_bound),
                'all_below_bound': all(result.below_bound),
            }
            for result in results
        ],
        'remark2': remark2_verdict(results),
    }


def plot(path: Path, tol: float, results: Sequence[SystemResult]) -> None:
    """Settling time vs y(0) on a log axis, with each bound as a dashed line of the same colour."""
    from fftsm_tools.figures.backend import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(11.0, 5.0))
    try:
        for result in results:
            (line,) = ax.semilogx(
                result.y0, result.settling_time_s, marker='.', label=result.label
            )
            ax.axhline(
                result.bound_s,
                linestyle='--',
                color=line.get_color(),
                label=f'{result.label}: bound {result.bound_s:.2f} s',
            )
        ax.set_xlabel('initial state y(0)')
        ax.set_ylabel(f'settling time to |y| <= {tol:g} (s)')
        ax.set_title('Fixed-time stable systems: settling time vs initial state')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize='small', loc='center left', bbox_to_anchor=(1.01, 0.5))
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)


def format_table(results: Sequence[SystemResult], verdict: dict[str, Any]) -> str:
    lines = [
        f'{"system":<28}{"bound (s)":>10}{"min T (s)":>11}{"max T (s)":>11}  below bound',
    ]
    for result in results:
        below = 'yes' if all(result.below_bound) else 'NO'
        lines.append(
            f'{result.label:<28}{result.bound_s:>10.4f}{min(result.settling_time_s):>11.4f}'
            f'{result.max_settling_time_s:>11.4f}  {below}'
        )
    holds = 'holds' if verdict['holds'] else 'does NOT hold at every y0'
    lines.append(f'Remark 2 (proposed faster than Ni et al. and Cao et al.): {holds}')
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """The ``fixed-time`` command; returns the exit code."""
    import numpy as np

    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.fixed_time import FixedTimeParameters, comparison_systems

    def fail(message: str) -> int:
        print(f'fftsm fixed-time: error: {message}', file=sys.stderr)
        return 2

    if not args.tol < args.y0_min < args.y0_max:
        return fail(
            f'need --tol < --y0-min < --y0-max, got tol = {args.tol!r}, '
            f'y0-min = {args.y0_min!r}, y0-max = {args.y0_max!r}'
        )
    params = FixedTimeParameters(*(getattr(args, name) for name in FixedTimeParameters._fields))
    try:
        systems = comparison_systems(params)
    except LawError as err:
        return fail(str(err))
    y0 = np.logspace(math.log10(args.y0_min), math.log10(args.y0_max), args.points).tolist()
    try:
        results = compute(systems, y0, args.tol)
    except LawError as err:
        return fail(str(err))
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    report = to_json(params._asdict(), args.tol, results)
    (out / JSON_NAME).write_text(json.dumps(report, indent=2) + '\n', encoding='utf-8')
    plot(out / PNG_NAME, args.tol, results)
    print(format_table(results, report['remark2']))
    print(f'wrote {out / JSON_NAME} and {out / PNG_NAME}')
    return 0
