"""Cost of ``fftsm bench``: wall time of a whole bench (the default one, or a stated fraction of
it, scaled), against single headless runs of the same scenario measured in the same minutes.

    .venv/bin/python benchmarks/bench_bench.py                 # the default bench, in full
    .venv/bin/python benchmarks/bench_bench.py --levels 3 --seeds 2 --trials 20   # a fraction

Runs ``fftsm bench --out TMP [options]`` (the CLI as a user runs it, in a child process, a new
directory), reads its ``bench.json`` for the runs and trials it made, and times one
``run_headless`` of the nominal scenario with each law (child processes, after a warm-up):
the bench's cost in single runs (what the machine's load changes little), its runs per
minute, and the minutes the default size (7 laws, 6 perturbations, 11 levels, 5 seeds,
60 trials a law) takes at that pace. The target (issue 26): the default bench within
20 minutes on the 2-core machine.

Not a test: numbers depend on the machine and its load (docs/benchmark.md quotes them).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

#: A child that times one headless run of the scenario with each law (after a warm-up).
SINGLE = """
import sys, time
from fftsm_tools.headless.loop import run_headless
from fftsm_tools.scenario import load_scenario, parse_scenario
from fftsm_tools.studies.tuning.space import LAWS
base = load_scenario(sys.argv[1])
run_headless(base.with_duration(0.1))
total = 0.0
for law in LAWS:
    doc = {**base.document, 'controller': {**base.document['controller'], 'law': law}}
    scenario = parse_scenario(doc, base.source)
    start = time.perf_counter()
    run_headless(scenario)
    total += time.perf_counter() - start
print(total / len(LAWS))
"""
#: The default bench's size: runs (docs/benchmark.md "What is measured") and trials.
DEFAULT_RUNS = 7 * (3 * (1 + 10 * 5) + 3 * 11 + 9)
DEFAULT_TRIALS = 7 * 60


def single_run_s(scenario: str) -> float:
    out = subprocess.run([sys.executable, '-c', SINGLE, scenario], check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def bench_s(options: list[str]) -> tuple[float, int, int]:
    """Wall time (s), sweep runs and tuning trials of one ``fftsm bench``."""
    fftsm = Path(sys.executable).with_name('fftsm')
    with tempfile.TemporaryDirectory(prefix='bench_bench_') as tmp:
        out = Path(tmp) / 'bench'
        start = time.perf_counter()
        subprocess.run([str(fftsm), 'bench', '--out', str(out), '--quiet', *options],
                       check=True, capture_output=True, text=True)
        wall = time.perf_counter() - start
        doc = json.loads((out / 'bench.json').read_text(encoding='utf-8'))
    runs = sum(r['runs'] for law in doc['laws'].values() for r in law['robustness'].values())
    runs += sum(len(law['initial_error']['e1_0_norm_rad']) for law in doc['laws'].values())
    trials = doc['settings']['trials'] * len(doc['laws'])
    return wall, runs, trials


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='paper_case1')
    parser.add_argument('--levels', type=int, default=11)
    parser.add_argument('--seeds', type=int, default=5)
    parser.add_argument('--trials', type=int, default=60)
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    options = ['--scenario', args.scenario, '--levels', str(args.levels), '--seeds',
               str(args.seeds), '--trials', str(args.trials), '--workers', str(args.workers),
               '--no-plots']
    before = single_run_s(args.scenario)
    wall, runs, trials = bench_s(options)
    after = single_run_s(args.scenario)
    single = (before + after) / 2
    work = runs + trials  # (a trial costs at most a run: the diverging ones stop early)
    per_unit = wall / work
    default = per_unit * (DEFAULT_RUNS + DEFAULT_TRIALS)
    print(f'bench {" ".join(options)}: {wall:.1f} s wall for {runs} runs and {trials} trials '
          f'({60 * work / wall:.0f} runs and trials/min)')
    print(f'one headless run of {args.scenario} (mean over the laws, {before:.3f} s before, '
          f'{after:.3f} s after): the bench cost {wall / single:.0f} single runs, '
          f'{wall / single / work:.2f} a run or trial on {args.workers} workers')
    print(f'default bench ({DEFAULT_RUNS} runs, {DEFAULT_TRIALS} trials) at this pace: '
          f'{default / 60:.1f} min (target 20 min)')
    return 0


if __name__ == '__main__':
    start = time.perf_counter()
    code = main()
    print(f'({time.perf_counter() - start:.0f} s in all)')
    sys.exit(code)
