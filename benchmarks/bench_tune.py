"""Cost of ``fftsm tune``: wall time of a whole study, against one headless run of the same
scenario measured in the same minutes.

    .venv/bin/python benchmarks/bench_tune.py                       # arm6_disturbed, 200 trials
    .venv/bin/python benchmarks/bench_tune.py --trials 60 --workers 2
    .venv/bin/python benchmarks/bench_tune.py --scenario PATH/TO/SCENARIO.yaml

Prints, for ``--pairs`` alternating pairs, the wall time of ``fftsm tune SCENARIO --trials N``
(the CLI as a user runs it, in a child process, a new study each time) and of one
``run_headless`` of the scenario (also a child process, after its warm-up), the ratio of the
two (the study's cost in single runs: what the machine's load does not change much), and the
study's trials per minute. The target (issue 25): 200 trials on one arm within 5 minutes on the
2-core machine.

Not a test: numbers depend on the machine and its load (docs/tuning.md quotes them).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENARIO = ROOT / 'test' / 'data' / 'robots' / 'arm6_disturbed.yaml'

#: A child that times one headless run of the scenario (after a 0.1 s warm-up run).
SINGLE = """
import sys, time
from fftsm_tools.headless.loop import run_headless
from fftsm_tools.scenario import load_scenario
scenario = load_scenario(sys.argv[1])
run_headless(scenario.with_duration(0.1))
start = time.perf_counter()
run_headless(scenario)
print(time.perf_counter() - start)
"""


def single_run_s(scenario: str) -> float:
    out = subprocess.run([sys.executable, '-c', SINGLE, scenario], check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def study_s(scenario: str, trials: int, workers: int, round_size: int) -> tuple[float, str]:
    fftsm = Path(sys.executable).with_name('fftsm')
    with tempfile.TemporaryDirectory(prefix='bench_tune_') as tmp:
        start = time.perf_counter()
        out = subprocess.run([str(fftsm), 'tune', scenario, '--out', str(Path(tmp) / 'study'),
                              '--trials', str(trials), '--workers', str(workers), '--round',
                              str(round_size), '--quiet', '--no-plots'],
                             check=True, capture_output=True, text=True)
        return time.perf_counter() - start, out.stdout.strip()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default=str(DEFAULT_SCENARIO))
    parser.add_argument('--trials', type=int, default=200)
    parser.add_argument('--workers', type=int, default=1)
    parser.add_argument('--round', type=int, default=8)
    parser.add_argument('--pairs', type=int, default=1)
    args = parser.parse_args()
    ratios, walls = [], []
    for pair in range(args.pairs):
        one = single_run_s(args.scenario)
        wall, line = study_s(args.scenario, args.trials, args.workers, args.round)
        load = os.getloadavg()[0]
        ratios.append(wall / one)
        walls.append(wall)
        print(f'pair {pair + 1}: study {wall:.1f} s ({60 * args.trials / wall:.0f} trials/min), '
              f'one run {one:.2f} s, ratio {wall / one:.1f} single runs, load {load:.1f}')
        print(f'  {line}')
    print(f'median: study {statistics.median(walls):.1f} s for {args.trials} trials on '
          f'{args.workers} worker(s), {statistics.median(ratios):.1f} single runs '
          f'(target: 200 trials within 300 s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
