"""The table of docs/tuning.md: what ``fftsm tune`` finds on the test arms under the shipped
disturbance, against the paper's gains and a random search of the same budget.

    .venv/bin/python benchmarks/tune_table.py --out /tmp/tune_table            # runs the studies
    .venv/bin/python benchmarks/tune_table.py --out /tmp/tune_table --seeds 0 1 2 --trials 200

For each arm (``test/data/robots/<arm>_disturbed.yaml``), each sampler (TPE with constraints,
and random search), each seed, and TPE without the per-joint gains (``--per-joint none``, the
paper's scalar form), it runs ``fftsm tune`` into ``OUT/<arm>_<sampler>_<seed>_<per-joint>``
unless that directory already holds a finished study, then prints one markdown row per study:
feasible trials, diverged trials, and the best (or closest) trial's settling time, final error,
peak torque and its share of the limit, and the wall time. The paper's gains are trial 0 of
every study (the first row of each arm). Not a test: a study takes a minute or more.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / 'test' / 'data' / 'robots'


def study(out: Path, arm: str, sampler: str, seed: int, per_joint: str, trials: int
          ) -> dict[str, Any]:
    target = out / f'{arm}_{sampler}_{seed}_{per_joint}'
    summary = target / 'summary.json'
    if not summary.exists() or json.loads(summary.read_text())['trials'] < trials:
        fftsm = Path(sys.executable).with_name('fftsm')
        subprocess.run([str(fftsm), 'tune', str(ROBOTS / f'{arm}_disturbed.yaml'), '--out',
                        str(target), '--trials', str(trials), '--sampler', sampler, '--seed',
                        str(seed), '--per-joint', per_joint, '--quiet'],
                       check=True, stdout=subprocess.DEVNULL)
    doc: dict[str, Any] = json.loads(summary.read_text())
    doc['dir'] = str(target)
    return doc


def paper_row(doc: dict[str, Any]) -> str:
    """Trial 0 of a study: the paper's gains."""
    import csv

    with (Path(doc['dir']) / 'trials.csv').open(encoding='utf-8') as f:
        first = next(csv.DictReader(f))
    return _cells('paper gains (trial 0)', '-', '-', first.get('settling_time_s') or None,
                  first.get('final_error_rad') or None, first.get('peak_torque_Nm') or None,
                  first.get('peak_torque_ratio') or None, first['feasible'] == 'True', None)


def _number(x: Any, digits: str) -> str:
    return '-' if x in (None, '') else format(float(x), digits)


def _cells(what: str, feasible: Any, diverged: Any, settling: Any, final: Any, peak: Any,
           ratio: Any, ok: bool, wall: Any) -> str:
    settle = 'did not settle' if settling in (None, '') else f'{float(settling):.3f} s'
    share = '-' if ratio in (None, '') else f'{100 * float(ratio):.0f} %'
    return (f'| {what} | {feasible} | {diverged} | {settle} | {_number(final, ".2e")} | '
            f'{_number(peak, ".0f")} | {share} | {"yes" if ok else "no"} | '
            f'{_number(wall, ".0f")} |')


def row(label: str, doc: dict[str, Any]) -> str:
    best = doc['best']
    o = best['outcome']
    return _cells(f'{label}: trial {best["trial"]}', doc['feasible'], doc['diverged'],
                  o.get('settling_time_s'), o.get('final_error_rad'), o.get('peak_torque_Nm'),
                  o.get('peak_torque_ratio'), best['feasible'], doc['wall_s'])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', type=Path, required=True)
    parser.add_argument('--arms', nargs='+', default=['arm6', 'arm7_gripper'])
    parser.add_argument('--seeds', nargs='+', type=int, default=[0, 1, 2])
    parser.add_argument('--trials', type=int, default=200)
    args = parser.parse_args()
    head = ('| search | feasible trials | diverged | position settling | final error (rad) | '
            'peak torque (N*m) | of the limit | feasible | wall (s) |')
    for arm in args.arms:
        print(f'\n{arm}_disturbed ({args.trials} trials a study)\n')
        print(head)
        print('|' + '---|' * 9)
        rows = []
        for sampler in ('tpe', 'random'):
            for seed in args.seeds:
                doc = study(args.out, arm, sampler, seed, 'inertia', args.trials)
                if not rows:
                    rows.append(paper_row(doc))
                rows.append(row(f'{sampler}, seed {seed}', doc))
        doc = study(args.out, arm, 'tpe', args.seeds[0], 'none', args.trials)
        rows.append(row(f'tpe, seed {args.seeds[0]}, scalar gains only', doc))
        print('\n'.join(rows))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
