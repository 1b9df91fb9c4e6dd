"""Cost of the headless closed loop: real-time factor and microseconds per 1 ms step.

    .venv/bin/python benchmarks/bench_headless.py                 # paper_case1, 5 s
    .venv/bin/python benchmarks/bench_headless.py --steps 3000 --law ni
    .venv/bin/python benchmarks/bench_headless.py --baseline-rev 0735142 --pairs 6

Prints

* the real-time factor of ``fftsm_tools.headless.loop.run_headless`` (simulated s per wall s, the
  whole loop with recording and the set-up, the scenario's full duration unless
  ``--duration``): the best of ``--runs`` runs after one short warm-up run (which loads the
  compiled kernels);
* with ``--baseline-rev REV``: that figure for this checkout and for commit ``REV`` (a
  ``git archive`` of its src/ and config/ first on ``PYTHONPATH``), each in a child process,
  in ``--pairs`` alternating pairs, and the ratio of each pair (the machine drifts by +-25 %
  within an hour: only ratios of neighbouring runs mean much);
* the microseconds per 1 ms step split into plant step (``SimCore.step``: disturbance + plant
  integration), nominal terms (``NominalModel.terms``: H0, C0qdot), law step (``law.step``)
  and the rest of the loop (reference sample, state copies, recording), each timed with
  ``time.perf_counter`` over ``--steps`` steps of the same loop ``run_headless`` runs;
* the cost of one law step alone (fixed inputs, ``dt`` = 1 ms; the issue 2 micro-benchmark), at
  the initial state (errors of 0.1 rad: the signed-power branch) and at the last state of the
  split loop (settled: the cubic switch branch of eqs. (8)-(9)).

Not a test: numbers depend on the machine and its load (docs/performance.md quotes them).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import statistics
import time
from typing import Any

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def headless_loop() -> Any:
    """The headless loop's module: ``fftsm_tools.headless.loop``, or ``fftsm_tools.headless`` in
    a ``--baseline-rev`` checkout from before the headless package."""
    try:
        return importlib.import_module('fftsm_tools.headless.loop')
    except ModuleNotFoundError:
        return importlib.import_module('fftsm_tools.headless')


def real_time_factor(scenario: Any, runs: int = 3) -> tuple[float, float]:
    """(simulated s / wall s, wall s) of the best of ``runs`` full ``run_headless`` of
    ``scenario``, after one 0.1 s warm-up run."""
    run_headless = headless_loop().run_headless

    run_headless(scenario.with_duration(0.1))
    wall = math.inf
    for _ in range(runs):
        start = time.perf_counter()
        run_headless(scenario)
        wall = min(wall, time.perf_counter() - start)
    return scenario.duration / wall, wall


#: Run in a child process: prints the us per step of real_time_factor for paper_case1.
RTF_DRIVER = """
import sys
sys.path.insert(0, sys.argv[1])
from bench_headless import real_time_factor
from fftsm_tools.scenario import load_scenario
scenario = load_scenario(sys.argv[2])
print(real_time_factor(scenario)[1] / scenario.steps * 1e6)
"""


def baseline_pairs(rev: str, scenario: str, pairs: int) -> None:
    """us per step of this checkout and of commit ``rev``, in alternating child processes."""
    import subprocess
    import sys
    import tarfile
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    here = str(Path(__file__).resolve().parent)
    with tempfile.TemporaryDirectory(prefix='bench_headless_') as tmp:
        archive = Path(tmp) / 'rev.tar'
        subprocess.run(['git', '-C', str(root), 'archive', '--format=tar', '-o', str(archive),
                        rev, 'src', 'config'], check=True)
        with tarfile.open(archive) as tar:
            tar.extractall(tmp, filter='data')
        old_env = {**os.environ, 'FFTSM_CONFIG_DIR': str(Path(tmp) / 'config'),
                   'PYTHONPATH': os.pathsep.join(
                       str(Path(tmp) / 'src' / p) for p in ('fftsm_msgs_py', 'fftsm_controller',
                                                            'fftsm_sim', 'fftsm_tools'))}

        def once(env: dict[str, str]) -> float:
            done = subprocess.run([sys.executable, '-c', RTF_DRIVER, here, scenario], env=env,
                                  check=True, capture_output=True, text=True)
            return float(done.stdout.split()[-1])

        print(f'run_headless({scenario}), us per step (best of 3 each), this checkout and '
              f'commit {rev} in turn:')
        ratios = []
        for _ in range(pairs):
            new, old = once(dict(os.environ)), once(old_env)
            ratios.append(new / old)
            print(f'  this {new:6.1f}  {rev} {old:6.1f}  ratio {new / old:5.3f}')
        print(f'  median ratio {statistics.median(ratios):.3f} (below 1: this checkout is '
              f'faster)')


def split_step_cost(scenario: Any, steps: int) -> tuple[dict[str, float], tuple[Any, ...]]:
    """Microseconds per step of each part of the headless loop (the run_headless body), and the
    law's inputs at the last step."""
    loop = headless_loop()
    allocate_series, build_cores, record_sample = (loop.allocate_series, loop.build_cores,
                                                   loop.record_sample)

    controller, sim = build_cores(scenario)
    plant, nominal, law, trajectory = sim.plant, controller.nominal, controller.law, \
        controller.trajectory
    steps = min(steps, scenario.steps)
    record = allocate_series(steps + 1, scenario.robot.n)
    series = record.series
    clock = time.perf_counter
    spent = {'plant step': 0.0, 'nominal terms': 0.0, 'law step': 0.0, 'rest of loop': 0.0}
    t_prev = None
    loop_start = clock()
    for k in range(steps):
        t = sim.time
        q, qdot = plant.q, plant.qdot
        ref = trajectory.sample(t)
        dt = 0.0 if t_prev is None else t - t_prev
        t_prev = t
        t0 = clock()
        H0, C0qdot = nominal.terms(q, qdot)
        t1 = clock()
        out = law.step(q, qdot, ref.q_d, ref.qdot_d, ref.qddot_d, H0, C0qdot, dt)
        t2 = clock()
        record_sample(record, k, t, q, qdot, ref, out, plant)
        t3 = clock()
        sim.step(out.tau)
        t4 = clock()
        series['disturbance'][k] = sim.last_disturbance
        spent['nominal terms'] += t1 - t0
        spent['law step'] += t2 - t1
        spent['plant step'] += t4 - t3
    total = clock() - loop_start
    spent['rest of loop'] = total - spent['plant step'] - spent['nominal terms'] \
        - spent['law step']
    result = {name: value / steps * 1e6 for name, value in spent.items()}
    result['total'] = total / steps * 1e6
    return result, (q, qdot, ref.q_d, ref.qdot_d, ref.qddot_d, H0.copy(), C0qdot.copy())


def law_step_cost(scenario: Any, inputs: tuple[Any, ...], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean cost (us) of one ``law.step`` on fixed ``inputs``
    ``(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot)`` with ``dt`` = 1 ms."""
    law = scenario.controller.make_law(7)
    args = (*inputs, 1e-3)
    samples = []
    for _ in range(repeats):
        law.reset()
        start = time.perf_counter()
        for _ in range(calls):
            law.step(*args)
        samples.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(samples)


def initial_inputs(scenario: Any) -> tuple[Any, ...]:
    """The law's inputs at t = 0 of ``scenario``."""
    controller, sim = headless_loop().build_cores(scenario)
    q, qdot = sim.plant.q, sim.plant.qdot
    ref = controller.trajectory.sample(0.0)
    H0, C0qdot = (x.copy() for x in controller.nominal.terms(q, qdot))
    return q, qdot, ref.q_d, ref.qdot_d, ref.qddot_d, H0, C0qdot


def main() -> None:
    parser = argparse.ArgumentParser(
        description='Headless closed-loop cost: real-time factor, us per 1 ms step split into '
        'plant / nominal terms / law / rest, and one law step alone.')
    parser.add_argument('--scenario', default='paper_case1',
                        help='scenario name or YAML path (default paper_case1)')
    parser.add_argument('--law', default=None,
                        help="replace the scenario's controller.law (e.g. ni, "
                        'computed_torque_pd)')
    parser.add_argument('--duration', type=float, default=None,
                        help='duration (s) of the real-time-factor run (default: the '
                        "scenario's)")
    parser.add_argument('--steps', type=int, default=3000,
                        help='steps of the split timing loop (default 3000)')
    parser.add_argument('--calls', type=int, default=5000,
                        help='calls per repeat of the law-alone timing (default 5000)')
    parser.add_argument('--repeats', type=int, default=3,
                        help='repeats of the law-alone timing, median shown (default 3)')
    parser.add_argument('--runs', type=int, default=3,
                        help='runs of the real-time-factor timing, best shown (default 3)')
    parser.add_argument('--baseline-rev', metavar='REV',
                        help='compare the real-time factor with commit REV in alternating '
                        'child processes (then nothing else is printed)')
    parser.add_argument('--pairs', type=int, default=4,
                        help='pairs of the --baseline-rev comparison (default 4)')
    args = parser.parse_args()
    if args.baseline_rev:
        baseline_pairs(args.baseline_rev, args.scenario, args.pairs)
        return

    from fftsm_tools.scenario import load_scenario, parse_scenario

    scenario = load_scenario(args.scenario)
    if args.law is not None:
        document = dict(scenario.document)
        document['controller'] = {**document['controller'], 'law': args.law}
        scenario = parse_scenario(document, scenario.source)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)

    rtf, wall = real_time_factor(scenario, args.runs)
    print(f'scenario {scenario.name}, law {scenario.controller.law}, dt = '
          f'{scenario.dt * 1e3:g} ms')
    print(f'real-time factor (run_headless, {scenario.duration:g} s simulated in {wall:.2f} s '
          f'wall, best of {args.runs}): {rtf:.1f}x  ({wall / scenario.steps * 1e6:.1f} '
          f'us/step)')
    split, last = split_step_cost(scenario, args.steps)
    steps = min(args.steps, scenario.steps)
    print(f'per 1 ms step over {steps} steps (us):')
    for name in ('plant step', 'nominal terms', 'law step', 'rest of loop', 'total'):
        print(f'  {name:<14} {split[name]:8.1f}')
    print(f'  plant + controller (plant, nominal, law): '
          f'{split["plant step"] + split["nominal terms"] + split["law step"]:8.1f}')
    print(f'one law step alone (median of {args.repeats} x {args.calls} calls):')
    for label, inputs in (('initial state, t = 0', initial_inputs(scenario)),
                          (f'state at t = {steps * scenario.dt:g} s', last)):
        us = law_step_cost(scenario, inputs, args.calls, args.repeats)
        print(f'  {label:<24} {us:8.1f} us')

if __name__ == '__main__':
    main()
