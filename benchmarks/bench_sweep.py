"""Throughput of ``fftsm sweep``: runs per minute one run at a time and in batches, in process,
with local workers and on Dask, as ratios against the one-at-a-time run in this process.

    .venv/bin/python benchmarks/bench_sweep.py                   # 64 runs of 1 s, 2 rounds
    .venv/bin/python benchmarks/bench_sweep.py --samples 4 --rounds 1 --skip-dask
    .venv/bin/python benchmarks/bench_sweep.py --baseline-rev 3dd1b08   # + an older checkout

The fixed study: paper_case1 with initial errors of 4 log-spaced magnitudes (1e-2 .. 1 rad)
times ``--samples`` seeded random directions (64 runs by default), ``--duration`` s each,
every run headless, into a fresh directory each time (nothing is reused). Each round runs
every mode once, in turn, so that the machine's drift (+-25 % within an hour here) falls on
all of them alike:

* in process, one run at a time (``--batch 1``): the baseline of the ratios;
* in process, batched (``--batch``, default 64);
* ``--workers`` local processes (forkserver; the pool's start-up is timed), one at a time and
  batched;
* a local Dask cluster (``distributed.LocalCluster``, ``--workers`` processes x 1 thread, on
  127.0.0.1; started before the clock, as ``--dask`` expects an existing one), one at a time
  and batched;
* with ``--baseline-rev REV``: the same study, in process, by the code of that commit (a
  ``git archive`` of it put first on ``PYTHONPATH`` in a child process; only its
  ``run_study`` is timed), e.g. the commit before the batches or before the compiled kernels.

Prints each mode's runs per minute per round, its median and its ratio to the baseline's
median.

Then the scaling over the workers (``--scaling 16,128``: studies of 64 and 512 runs), every
mode in turn in each round, each study in a fresh directory:

* ``--workers 1``: in process (its accelerations on every CPU);
* 1 and ``--workers`` local workers of a pool started and warmed before the clock
  (``with LocalPool(n) as pool: run_study(..., executor=pool)``, as ``fftsm tune`` keeps one);
* ``--workers`` local workers started within the clock (what ``run_study(workers=N)`` does;
  the forkserver, shared by the pools of this process, is already up);
* with Dask, its ``--workers`` workers (a kept client);
* ``fftsm sweep`` itself, ``--workers 1`` and ``--workers N`` (a child process each: start-up,
  imports and the study's parse included, the issue's figure).

Prints each mode's seconds per round, and the ratios of the warm pool of ``--workers`` to the
others, each taken within a round (median over the rounds), with the targets (1.6x on 64
runs, 1.8x on 512 runs, against 1 worker) and the load average before every round. Not a
test: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ros_domain import keep_dds_local

if TYPE_CHECKING:
    from fftsm_tools.studies.sweep import Executor

keep_dds_local()  # (loopback, a leased domain: benchmarks/ros_domain.py)
os.environ.setdefault('OMP_WAIT_POLICY', 'PASSIVE')  # as the fftsm command sets it

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools')

#: Run in a child process on an older checkout: times run_study alone, prints the seconds.
OLD_DRIVER = """
import json, sys, time
from pathlib import Path
from fftsm_tools.studies.sweep import parse_study, run_study
spec, out = json.loads(sys.argv[1]), Path(sys.argv[2])
study = parse_study(spec)
start = time.perf_counter()
run_study(study, out, progress=False, plots=False)
print(time.perf_counter() - start)
"""


def study_spec(duration: float, samples: int) -> dict[str, Any]:
    return {
        'study': 'bench_sweep', 'base': 'paper_case1', 'duration': duration, 'seed': 0,
        'vary': {'initial_error': {'magnitude': {'logspace': [-2, 0, 4]}, 'direction': 'random',
                                   'samples': samples, 'about': 'reference'}},
        'metrics': ['settling_time_s.position', 'settling_time_s.velocity'],
    }


def timed_study(spec: dict[str, Any], out: Path, **how: Any) -> float:
    """Wall seconds of one ``run_study`` of ``spec`` into the fresh ``out``."""
    from fftsm_tools.studies.sweep import parse_study, run_study

    study = parse_study(spec)
    start = time.perf_counter()
    outcome = run_study(study, out, progress=False, plots=False, **how)
    wall = time.perf_counter() - start
    assert outcome.executed == len(study.runs), 'a benchmark run was reused'
    assert outcome.ok > 0, 'no run of the benchmark study succeeded'
    return wall


def old_checkout(rev: str, into: Path) -> str:
    """``PYTHONPATH`` for the packages of commit ``rev`` (a ``git archive`` of its src/ and
    config/ into ``into``)."""
    into.mkdir(parents=True)
    archive = into / 'rev.tar'
    subprocess.run(['git', '-C', str(ROOT), 'archive', '--format=tar', '-o', str(archive), rev,
                    'src', 'config'], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter='data')
    return os.pathsep.join(str(into / 'src' / package) for package in PACKAGES)


def timed_old(pythonpath: str, spec: dict[str, Any], out: Path) -> float:
    config = Path(pythonpath.split(os.pathsep)[0]).parents[1] / 'config'
    env = {**os.environ, 'PYTHONPATH': pythonpath, 'FFTSM_CONFIG_DIR': str(config)}
    done = subprocess.run([sys.executable, '-c', OLD_DRIVER, json.dumps(spec), str(out)],
                          env=env, check=True, capture_output=True, text=True)
    return float(done.stdout.strip().splitlines()[-1])


def load() -> str:
    """The 1-minute load average (of every process on the machine)."""
    try:
        return Path('/proc/loadavg').read_text(encoding='utf-8').split()[0]
    except OSError:
        return '?'


def timed_cli(spec: dict[str, Any], root: Path, workers: int) -> float:
    """Wall seconds of ``fftsm sweep SPEC --workers N --quiet --no-plots`` in a child."""
    import yaml

    root.mkdir(parents=True)
    path = root / 'study.yaml'
    path.write_text(yaml.safe_dump(spec), encoding='utf-8')
    start = time.perf_counter()
    subprocess.run([sys.executable, '-m', 'fftsm_tools.cli', 'sweep', str(path), '--out',
                    str(root / 'out'), '--workers', str(workers), '--quiet', '--no-plots'],
                   check=True, capture_output=True)
    return time.perf_counter() - start


def scaling(args: argparse.Namespace, root: Path, address: str | None) -> None:
    """The studies of ``--scaling`` on 1 and ``--workers`` workers, in turn, and the ratios."""
    from fftsm_tools.studies.sweep import DaskCluster, LocalPool

    with contextlib.ExitStack() as stack:
        start = time.perf_counter()
        pools = (stack.enter_context(LocalPool(1, args.batch)),
                 stack.enter_context(LocalPool(args.workers, args.batch)))
        print(f'(warm pools of 1 and {args.workers} workers started in '
              f'{time.perf_counter() - start:.2f} s, not counted)')
        cluster = None if address is None else \
            stack.enter_context(DaskCluster(address, args.batch))
        for samples in args.scaling:
            scaling_study(args, root / f'scaling{samples}', samples, pools, cluster)


def scaling_study(args: argparse.Namespace, root: Path, samples: int,
                  pools: tuple[Executor, Executor], cluster: Executor | None) -> None:
    """One study of the scaling: every mode in turn, ``--rounds`` times; the table."""
    spec = study_spec(args.duration, samples)
    runs, w = 4 * samples, args.workers
    key = f'{w} workers (warm pool)'
    modes: dict[str, Callable[[Path], float]] = {
        '--workers 1 (in process)': lambda out: timed_study(spec, out, batch=args.batch),
        '1 worker (warm pool)': lambda out: timed_study(spec, out, executor=pools[0]),
        key: lambda out: timed_study(spec, out, executor=pools[1]),
        f'{w} workers (pool started in the clock)': lambda out: timed_study(
            spec, out, workers=w, batch=args.batch),
    }
    if cluster is not None:
        modes[f'Dask {w} workers'] = lambda out: timed_study(spec, out, executor=cluster)
    if samples <= args.cli_samples:
        modes['fftsm sweep --workers 1'] = lambda out: timed_cli(spec, out, 1)
        modes[f'fftsm sweep --workers {w}'] = lambda out: timed_cli(spec, out, w)
    walls: dict[str, list[float]] = {name: [] for name in modes}
    loads = []
    for round_ in range(args.rounds):
        loads.append(load())
        for i, (name, mode) in enumerate(modes.items()):
            walls[name].append(mode(root / f'r{round_}m{i}'))
    print(f'\n{runs} runs of {args.duration:g} s, batch {args.batch}; load average before '
          f'each round: {", ".join(loads)}')
    print(f'{"mode":<42} {"s per round":>24} {"runs/min":>9} {"/ " + key:>24}')
    for name, values in walls.items():
        ratio = statistics.median(v / m for v, m in zip(values, walls[key], strict=True))
        shown = ', '.join(f'{v:.2f}' for v in values)
        print(f'{name:<42} {shown:>24} {runs / statistics.median(values) * 60:9.0f} '
              f'{ratio:24.2f}')
    target = 1.6 if runs <= 64 else 1.8
    for base in ('1 worker (warm pool)', '--workers 1 (in process)'):
        ratio = statistics.median(b / m for b, m in zip(walls[base], walls[key], strict=True))
        print(f'throughput of {key} / {base}: {ratio:.2f}x (target {target}x: '
              f'{"met" if ratio >= target else "not met"})')


def main() -> None:
    parser = argparse.ArgumentParser(
        description='Runs per minute of a fixed fftsm sweep study, one run at a time and in '
        'batches, in process, on local worker processes and on a local Dask cluster '
        '(127.0.0.1), as ratios against one run at a time in process, measured in turn.')
    parser.add_argument('--duration', type=float, default=1.0,
                        help='simulated seconds per run (default 1.0)')
    parser.add_argument('--samples', type=int, default=16,
                        help='random directions per magnitude; runs = 4 x samples (default 16)')
    parser.add_argument('--workers', type=int, default=2,
                        help='local worker processes and Dask workers (default 2)')
    parser.add_argument('--batch', type=int, default=64, help='runs per batch (default 64)')
    parser.add_argument('--rounds', type=int, default=2,
                        help='times every mode is run, in turn (default 2)')
    parser.add_argument('--skip-dask', action='store_true', help='leave out the Dask modes')
    parser.add_argument('--baseline-rev', metavar='REV',
                        help='also time the study in process with the code of this commit')
    parser.add_argument('--scaling', type=lambda text: [int(x) for x in text.split(',')],
                        default=[16, 128], metavar='S,S',
                        help='samples of the scaling studies (runs = 4 x samples; default '
                        '16,128: 64 and 512 runs); "0" leaves the scaling out')
    parser.add_argument('--cli-samples', type=int, default=16, metavar='S',
                        help='time fftsm sweep itself on the scaling studies of at most S '
                        'samples (default 16)')
    parser.add_argument('--skip-modes', action='store_true',
                        help='leave out the table of modes (the scaling only)')
    args = parser.parse_args()
    args.scaling = [samples for samples in args.scaling if samples > 0]

    spec = study_spec(args.duration, args.samples)
    runs = 4 * args.samples
    print(f'study: paper_case1, {runs} runs of {args.duration:g} s, {os.cpu_count()} CPUs, '
          f'batch {args.batch}, {args.rounds} rounds')
    modes: dict[str, Callable[[Path], float]] = {
        'in process, one at a time': lambda out: timed_study(spec, out, batch=1),
        f'in process, batches of {args.batch}': lambda out: timed_study(spec, out,
                                                                        batch=args.batch),
        f'{args.workers} processes, one at a time': lambda out: timed_study(
            spec, out, workers=args.workers, batch=1),
        f'{args.workers} processes, batched': lambda out: timed_study(
            spec, out, workers=args.workers, batch=args.batch),
    }
    with tempfile.TemporaryDirectory(prefix='bench_sweep_') as tmp, \
            contextlib.ExitStack() as stack:
        root = Path(tmp)
        if args.baseline_rev:
            path = old_checkout(args.baseline_rev, root / 'old')
            modes[f'in process, commit {args.baseline_rev}'] = \
                lambda out: timed_old(path, spec, out)
        address: str | None = None
        if not args.skip_dask:
            from distributed import LocalCluster

            start = time.perf_counter()
            cluster = stack.enter_context(LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=args.workers, threads_per_worker=1, processes=True,
                host='127.0.0.1', dashboard_address=None))
            print(f'(local Dask cluster of {args.workers} workers started in '
                  f'{time.perf_counter() - start:.2f} s, not counted)')
            address = cluster.scheduler_address
            modes[f'Dask {args.workers} workers, one at a time'] = lambda out: timed_study(
                spec, out, dask_address=address, batch=1)
            modes[f'Dask {args.workers} workers, batched'] = lambda out: timed_study(
                spec, out, dask_address=address, batch=args.batch)
        if not args.skip_modes:
            rates: dict[str, list[float]] = {name: [] for name in modes}
            loads = []
            for round_ in range(args.rounds):
                loads.append(load())
                for i, (name, mode) in enumerate(modes.items()):
                    wall = mode(root / f'r{round_}m{i}')
                    rates[name].append(runs / wall * 60.0)
            base = statistics.median(rates['in process, one at a time'])
            print(f'load average before each round: {", ".join(loads)}')
            print(f'{"mode":<40} {"runs/min per round":>24} {"median":>8} {"ratio":>6}')
            for name, values in rates.items():
                median = statistics.median(values)
                shown = ', '.join(f'{v:.0f}' for v in values)
                print(f'{name:<40} {shown:>24} {median:8.0f} {median / base:6.2f}')
        if args.scaling:
            scaling(args, root, address)


if __name__ == '__main__':
    main()
