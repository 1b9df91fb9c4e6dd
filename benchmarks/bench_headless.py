"""Cost of the headless closed loop: real-time factor and microseconds per 1 ms step.

    .venv/bin/python benchmarks/bench_headless.py                 # paper_case1, 5 s
    .venv/bin/python benchmarks/bench_headless.py --steps 3000 --law ni

Prints

* the real-time factor of ``fftsm_tools.headless.run_headless`` (simulated s per wall s, the
  whole loop with recording, the scenario's full duration unless ``--duration``);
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
import os
import statistics
import time
from typing import Any

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def real_time_factor(scenario: Any) -> tuple[float, float]:
    """(simulated s / wall s, wall s) of one full ``run_headless`` of ``scenario``."""
    from fftsm_tools.headless import run_headless

    start = time.perf_counter()
    run_headless(scenario)
    wall = time.perf_counter() - start
    return scenario.duration / wall, wall


def split_step_cost(scenario: Any, steps: int) -> tuple[dict[str, float], tuple[Any, ...]]:
    """Microseconds per step of each part of the headless loop (the run_headless body), and the
    law's inputs at the last step."""
    from fftsm_tools.headless import allocate_series, build_cores, record_sample

    controller, sim = build_cores(scenario)
    plant, nominal, law, trajectory = sim.plant, controller.nominal, controller.law, \
        controller.trajectory
    steps = min(steps, scenario.steps)
    series = allocate_series(steps + 1, scenario.robot.n)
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
        record_sample(series, k, t, q, qdot, ref, out, plant)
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
    from fftsm_tools.headless import build_cores

    controller, sim = build_cores(scenario)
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
    args = parser.parse_args()

    from fftsm_tools.scenario import load_scenario, parse_scenario

    scenario = load_scenario(args.scenario)
    if args.law is not None:
        document = dict(scenario.document)
        document['controller'] = {**document['controller'], 'law': args.law}
        scenario = parse_scenario(document, scenario.source)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)

    rtf, wall = real_time_factor(scenario)
    print(f'scenario {scenario.name}, law {scenario.controller.law}, dt = '
          f'{scenario.dt * 1e3:g} ms')
    print(f'real-time factor (run_headless, {scenario.duration:g} s simulated in {wall:.2f} s '
          f'wall): {rtf:.1f}x  ({wall / scenario.steps * 1e6:.1f} us/step)')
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
