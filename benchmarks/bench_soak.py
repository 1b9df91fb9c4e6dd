"""Soak: the real-time closed loop with recording, for minutes; misses, latency and memory.

    .venv/bin/python benchmarks/bench_soak.py                    # 600 s
    .venv/bin/python benchmarks/bench_soak.py --duration 180 --period 60

Runs ``fftsm record`` (the default topics, as ``fftsm run`` does), the controller and the
simulator in real-time mode as separate processes (loopback DDS, a domain of its own), tuned as
``fftsm run --mode realtime`` tunes them (the nodes pinned apart and SCHED_FIFO 50, idle CPUs
polling, introspection every 10th command; ``--no-rt-tuning`` and ``--introspection-every``
change that), and prints
every ``--period`` seconds: simulator steps and missed control steps (count and % in the
period), state-to-command latency p50/p99 and timer jitter p99 (the simulator's /diagnostics,
over its last 10 s window), controller overruns, and the resident memory (VmRSS of
/proc/PID/status) of each process. At the end: the RSS growth of each process after the first
period (target < 5 MB) and whether the miss rate is stable: its least-squares trend over the
periods within +-0.5 percentage points per period.

The reference is the paper scenario's sinusoid with its disturbance and uncertainty, but the arm
starts on the reference (``--scenario`` to run another one): the real-time start transient of
paper_case1 can diverge under CPU contention (docs/faults.md), which is not what a soak is for.
Not a test: the numbers depend on the machine's load.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from diagnostics_watch import DiagnosticsWatch
from ros_domain import keep_dds_local

keep_dds_local()  # (loopback, a leased domain: benchmarks/ros_domain.py)
os.environ.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)

#: RSS growth after the first period that passes (MB).
RSS_TARGET_MB = 5.0
#: Largest trend of the miss rate still called stable (percentage points per period).
MISS_TREND_PP = 0.5


def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid`` (MB), from /proc/PID/status VmRSS."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f'no VmRSS for pid {pid}')


def on_reference_scenario(directory: Path) -> Path:
    """paper_case1 with the arm starting on its reference, as a scenario file."""
    import yaml

    from fftsm_controller.trajectory import parse_trajectory
    from fftsm_msgs_py.scenario_files import read_scenario

    _, doc = read_scenario('paper_case1')
    start = parse_trajectory(doc['controller']['trajectory'], 7).sample(0.0)
    doc['name'] = 'soak_case1'
    doc['plant']['initial_state'].update(q=start.q_d.tolist(), qdot=start.qdot_d.tolist())
    path = directory / 'soak_case1.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    return path


def soak(args: argparse.Namespace, out: Path) -> int:
    from fftsm_tools.launch.procenv import fftsm_argv
    from fftsm_tools.launch.processes import ChildProcess, node_argv

    scenario = args.scenario or str(on_reference_scenario(out))
    diag = DiagnosticsWatch('bench_soak')
    procs: dict[str, ChildProcess] = {}
    try:
        procs['recorder'] = ChildProcess('recorder', fftsm_argv(
            'record', '--out', str(out / 'bag'), '--progress-period', '0'), out / 'recorder.log')
        from fftsm_tools.launch.params import rt_tuning

        tuning = ({}, {}) if args.no_rt_tuning else rt_tuning(
            sorted(os.sched_getaffinity(0)), 'realtime', True)
        sim_tuning, ctl_tuning = ([a for k, v in t.items() for a in ('-p', f'{k}:={v}')]
                                  for t in tuning)
        procs['controller'] = ChildProcess('controller', node_argv(
            'fftsm_controller', 'controller_node', '-p', f'scenario:={scenario}', '-p',
            f'publish_introspection:={str(not args.no_introspection).lower()}', '-p',
            f'introspection_every:={args.introspection_every}', *ctl_tuning),
            out / 'controller.log')
        procs['sim'] = ChildProcess('sim', node_argv(
            'fftsm_sim', 'sim_node', '-p', f'scenario:={scenario}', '-p', 'mode:=realtime', '-p',
            'duration:=0', '-p', 'min_subscribers:=2', '-p', 'start_delay:=1.0', *sim_tuning),
            out / 'sim.log')
        deadline = time.monotonic() + 120.0
        while diag.get('sim_node', 'steps', '0') in ('0', 'nan'):
            if time.monotonic() > deadline or any(p.returncode is not None
                                                  for p in procs.values()):
                raise RuntimeError('the stack did not start:\n' + '\n'.join(
                    f'--- {n}\n{p.tail()}' for n, p in procs.items()))
            diag.spin(0.2)
        start = time.monotonic()
        print(f'{"t s":>5} {"steps":>7} {"missed":>7} {"miss %":>7} {"lat p50":>8} '
              f'{"lat p99":>8} {"jit p99":>8} {"overruns":>8}  RSS MB: '
              + ' '.join(f'{n:>10}' for n in procs), flush=True)
        rows: list[dict[str, Any]] = []
        failure = ''
        last_steps = int(diag.get('sim_node', 'steps', '0'))
        last_missed = int(diag.get('sim_node', 'missed_commands', '0'))
        while (elapsed := time.monotonic() - start) < args.duration - 1e-6:
            diag.spin(min(args.period, args.duration - elapsed))
            dead = [n for n, p in procs.items() if p.returncode is not None]
            if dead:
                failure = f'{", ".join(dead)} ended after {time.monotonic() - start:.0f} s:\n' \
                    + '\n'.join(f'--- {n}\n{procs[n].tail(5)}' for n in dead)
                break
            steps = int(diag.get('sim_node', 'steps', '0'))
            missed = int(diag.get('sim_node', 'missed_commands', '0'))
            row = {'t': time.monotonic() - start, 'steps': steps - last_steps,
                   'missed': missed - last_missed,
                   'rss': {n: rss_mb(p.proc.pid) for n, p in procs.items()}}
            row['miss_pct'] = 100.0 * row['missed'] / max(row['steps'], 1)
            rows.append(row)
            last_steps, last_missed = steps, missed
            print(f'{row["t"]:5.0f} {row["steps"]:7d} {row["missed"]:7d} '
                  f'{row["miss_pct"]:7.2f} {diag.get("sim_node", "latency_p50_us"):>8} '
                  f'{diag.get("sim_node", "latency_p99_us"):>8} '
                  f'{diag.get("sim_node", "jitter_p99_us"):>8} '
                  f'{diag.get("controller_node", "overruns"):>8}  RSS MB: '
                  + ' '.join(f'{v:10.1f}' for v in row['rss'].values()), flush=True)
    finally:
        for name in ('sim', 'controller', 'recorder'):
            if name in procs:
                procs[name].stop()
        diag.close()
    code = summarise(rows, out)
    if failure:
        print(f'\nFAILED: {failure}')
        return 1
    return code


def summarise(rows: list[dict[str, Any]], out: Path) -> int:
    if len(rows) < 2:
        print('too short for a summary: run at least two periods')
        return 0
    ok = True
    total_steps = sum(r['steps'] for r in rows)
    total_missed = sum(r['missed'] for r in rows)
    print(f'\n{total_steps} steps, {total_missed} missed '
          f'({100.0 * total_missed / max(total_steps, 1):.2f} %); '
          f'{total_steps / rows[-1]["t"]:.0f} steps/s')
    for name in rows[0]['rss']:
        growth = rows[-1]['rss'][name] - rows[0]['rss'][name]
        ok &= growth < RSS_TARGET_MB
        print(f'RSS growth after the first period, {name}: {growth:+.1f} MB '
              f'({rows[0]["rss"][name]:.1f} -> {rows[-1]["rss"][name]:.1f}; target < '
              f'{RSS_TARGET_MB:g} MB) {"ok" if growth < RSS_TARGET_MB else "GROWS"}')
    rates = [r['miss_pct'] for r in rows]
    trend = float(np.polyfit(np.arange(len(rates)), rates, 1)[0])
    stable = abs(trend) <= MISS_TREND_PP
    ok &= stable
    print(f'miss rate per period (%): {", ".join(f"{x:.2f}" for x in rates)}; trend '
          f'{trend:+.2f} pp per period: {"stable" if stable else "NOT stable"} (|trend| <= '
          f'{MISS_TREND_PP:g})')
    bag = sum(f.stat().st_size for f in (out / 'bag').glob('*')) / 2**20
    print(f'bag: {bag:.0f} MB in {out / "bag"}')
    return 0 if ok else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=600.0,
                        help='soak length, wall s (default: %(default)s)')
    parser.add_argument('--period', type=float, default=60.0,
                        help='seconds between report lines (default: %(default)s)')
    parser.add_argument('--scenario', default=None,
                        help='scenario name or YAML (default: paper_case1 started on its '
                        'reference)')
    parser.add_argument('--no-introspection', action='store_true',
                        help='controller without its ~/ introspection topics')
    parser.add_argument('--introspection-every', type=int, default=10, metavar='N',
                        help='the controller publishes its introspection for every Nth command '
                        '(default %(default)s, as a recorded real-time fftsm run)')
    parser.add_argument('--no-rt-tuning', action='store_true',
                        help='nodes neither pinned nor SCHED_FIFO, idle CPUs may halt')
    parser.add_argument('--out', type=Path, default=None,
                        help='keep logs and bag here (default: a temporary directory)')
    args = parser.parse_args()
    if not args.duration > 0 or not args.period > 0:
        parser.error(f'--duration and --period must be > 0 s, got {args.duration!r}, '
                     f'{args.period!r}')
    print(f'soak of {args.duration:g} s, ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, '
          f'{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}', flush=True)
    import contextlib

    from fftsm_tools.launch.cpu_latency import CpuLatencyRequest

    request = contextlib.nullcontext('skipped (--no-rt-tuning)') if args.no_rt_tuning \
        else CpuLatencyRequest(0)
    with request as why_not:
        print(f'CPU wake-up latency request: {why_not or "held at 0 us"}', flush=True)
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            return soak(args, args.out)
        with tempfile.TemporaryDirectory() as tmp:
            return soak(args, Path(tmp))


if __name__ == '__main__':
    sys.exit(main())
