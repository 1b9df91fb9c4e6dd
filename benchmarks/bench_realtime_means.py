"""Recorded real-time runs with and without the privileged real-time means, against a base.

    .venv/bin/python benchmarks/bench_realtime_means.py --duration 30 --pairs 2 \\
        --baseline-rev 9dddcc2 --unprivileged

Runs `fftsm run --mode realtime --duration D --no-report` (recorded, default tuning) of this
checkout and, with ``--baseline-rev REV``, of commit ``REV`` (as bench_time_to_result.py
builds it), in alternating pairs. ``--unprivileged`` runs each without the two privileged
means, as root without the capability: ``setpriv --bounding-set=-sys_nice
--inh-caps=-sys_nice`` (no SCHED_FIFO) in a mount namespace where ``/dev/cpu_dma_latency`` is
``/dev/null`` (the request is taken and does nothing: idle CPUs halt). Prints per run the
missed steps (count and % of the steps), the state-to-command latency p50 / p99 (the
simulator's last /diagnostics in the bag: its last 10 s), the host's stolen CPU time during the
run and the load average. Not a test: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_recording import node_counters
from bench_time_to_result import ROOT, checkout_env, extract
from diagnostics_watch import steal_seconds

UNPRIVILEGED = ('unshare', '-m', 'sh', '-c',
                'mount --bind /dev/null /dev/cpu_dma_latency && exec setpriv '
                '--bounding-set=-sys_nice --inh-caps=-sys_nice "$@"', 'unprivileged')


def one_run(env: dict[str, str], out: Path, duration: float, unprivileged: bool
            ) -> dict[str, float]:
    argv = [sys.executable, '-m', 'fftsm_tools.cli', 'run', '--mode', 'realtime',
            '--duration', str(duration), '--no-report', '--quiet', '--out', str(out)]
    if unprivileged:
        argv = [*UNPRIVILEGED, *argv]
    steal = steal_seconds()
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300 + duration)
    if done.returncode != 0:
        raise RuntimeError(f'{shlex.join(argv)} failed ({done.returncode}):\n'
                           f'{done.stderr[-3000:]}')
    sim, _ = node_counters(out / 'bag', 'sim_node')
    steps = round(duration / 1e-3)
    return {'missed': float(sim.get('missed_commands', 'nan')),
            'missed_pct': 100 * float(sim.get('missed_commands', 'nan')) / steps,
            'p50_us': float(sim.get('latency_p50_us', 'nan')),
            'p99_us': float(sim.get('latency_p99_us', 'nan')),
            'steal_ms': 1e3 * (steal_seconds() - steal), 'load': os.getloadavg()[0]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--pairs', type=int, default=2)
    parser.add_argument('--baseline-rev', metavar='REV')
    parser.add_argument('--unprivileged', action='store_true',
                        help='without SCHED_FIFO and without idle polling (see above)')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench_rt_') as tmp_text:
        tmp = Path(tmp_text)
        envs = {'this': checkout_env(None)}
        if args.baseline_rev:
            envs[args.baseline_rev] = checkout_env(extract(args.baseline_rev, tmp))
        print(f'recorded real-time runs of {args.duration:g} s'
              f'{" without SCHED_FIFO and idle polling" if args.unprivileged else ""} '
              f'(load average {os.getloadavg()[0]:.2f} at the start; {ROOT.name}):')
        results: dict[str, list[dict[str, float]]] = {label: [] for label in envs}
        for i in range(args.pairs):
            for label, env in envs.items():
                r = one_run(env, tmp / f'{label}_{i}', args.duration, args.unprivileged)
                results[label].append(r)
                print(f'  {label:10s} missed {r["missed"]:5.0f} ({r["missed_pct"]:.2f} %), '
                      f'latency p50 {r["p50_us"]:.0f} us, p99 {r["p99_us"]:.0f} us; steal '
                      f'{r["steal_ms"]:.0f} ms, load {r["load"]:.1f}', flush=True)
                time.sleep(1.0)
        if args.baseline_rev:
            base = results[args.baseline_rev]
            for key in ('missed_pct', 'p99_us'):
                ratios = [n[key] / o[key] if o[key] else float('nan')
                          for n, o in zip(results['this'], base, strict=True)]
                print(f'  ratio this / {args.baseline_rev}, {key}: '
                      + ' '.join(f'{r:.2f}' for r in ratios)
                      + f' (median {statistics.median(ratios):.2f})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
