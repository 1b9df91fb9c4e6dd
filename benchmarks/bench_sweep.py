"""Throughput of ``fftsm sweep``: runs per minute in process, with local workers, on Dask.

    .venv/bin/python benchmarks/bench_sweep.py                  # 16 runs of 1 s, 2 workers
    .venv/bin/python benchmarks/bench_sweep.py --duration 0.5 --samples 2 --workers 2

The fixed study: paper_case1 with initial errors of 4 log-spaced magnitudes (1e-2 .. 1 rad)
times ``--samples`` seeded random directions, ``--duration`` s each, every run headless.
It is run three times into fresh directories (nothing is reused):

* in process (``--workers 1``);
* on ``--workers`` local worker processes (``ProcessPoolExecutor``, forkserver): the pool's
  start-up (worker processes importing numpy and Pinocchio) is part of the time;
* on a local Dask cluster (``distributed.LocalCluster``, ``--workers`` worker processes with one
  thread each, bound to 127.0.0.1, no dashboard): the cluster is started before the clock
  starts, as ``--dask`` expects an existing one; connecting the client is timed.

Prints runs per minute for each, and the mean compute time of one run as the workers measured
it (the rest is start-up and transport). Not a test: the numbers depend on the machine and its
load.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '91')


def study_spec(duration: float, samples: int) -> dict[str, Any]:
    return {
        'study': 'bench_sweep', 'base': 'paper_case1', 'duration': duration, 'seed': 0,
        'vary': {'initial_error': {'magnitude': {'logspace': [-2, 0, 4]}, 'direction': 'random',
                                   'samples': samples, 'about': 'reference'}},
        'metrics': ['settling_time_s.position', 'settling_time_s.velocity'],
    }


def timed(label: str, spec: dict[str, Any], out: Path, **how: Any) -> None:
    import json

    from fftsm_tools.sweep import RUNS_DIR, parse_study, run_study

    study = parse_study(spec)
    start = time.perf_counter()
    outcome = run_study(study, out, progress=False, plots=False, **how)
    wall = time.perf_counter() - start
    assert outcome.executed == len(study.runs), 'a benchmark run was reused'
    compute = [json.loads(p.read_text(encoding='utf-8'))['wall_s']
               for p in (out / RUNS_DIR).glob('*.json')]
    print(f'{label:<34} {len(study.runs):4d} runs in {wall:6.2f} s: '
          f'{len(study.runs) / wall * 60.0:7.1f} runs/min  '
          f'(one run computes in {sum(compute) / len(compute):.3f} s)')


def main() -> None:
    parser = argparse.ArgumentParser(
        description='Runs per minute of a fixed small fftsm sweep study: in process, on local '
        'worker processes and on a local Dask cluster (127.0.0.1).')
    parser.add_argument('--duration', type=float, default=1.0,
                        help='simulated seconds per run (default 1.0)')
    parser.add_argument('--samples', type=int, default=4,
                        help='random directions per magnitude; runs = 4 x samples (default 4)')
    parser.add_argument('--workers', type=int, default=2,
                        help='local worker processes and Dask workers (default 2)')
    parser.add_argument('--skip-dask', action='store_true', help='leave out the Dask case')
    args = parser.parse_args()

    spec = study_spec(args.duration, args.samples)
    print(f'study: paper_case1, {4 * args.samples} runs of {args.duration:g} s, '
          f'{os.cpu_count()} CPUs')
    with tempfile.TemporaryDirectory(prefix='bench_sweep_') as tmp:
        root = Path(tmp)
        timed('in process (--workers 1)', spec, root / 'one', workers=1)
        timed(f'local processes (--workers {args.workers})', spec, root / 'pool',
              workers=args.workers)
        if not args.skip_dask:
            from distributed import LocalCluster

            start = time.perf_counter()
            cluster = LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=args.workers, threads_per_worker=1, processes=True, host='127.0.0.1',
                dashboard_address=None)
            with cluster:
                print(f'(local Dask cluster of {args.workers} workers started in '
                      f'{time.perf_counter() - start:.2f} s, not counted)')
                timed(f'Dask LocalCluster ({args.workers} workers)', spec, root / 'dask',
                      dask_address=cluster.scheduler_address)


if __name__ == '__main__':
    main()
