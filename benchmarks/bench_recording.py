"""How complete the bags of `fftsm run` are under load, and how fast a running stack retunes.

    .venv/bin/python benchmarks/bench_recording.py                      # both parts
    .venv/bin/python benchmarks/bench_recording.py --realtime 0         # lockstep part only
    .venv/bin/python benchmarks/bench_recording.py --lockstep 0 --realtime 30 --param-sets 20

Lockstep part: `fftsm run --mode lockstep` (recorded, as the main job runs) with 0, 1 and 2
CPU-bound processes beside it; per topic, the messages the run published against those in
the bag, and the wall time of each run against the run without hogs (ratio, same session).
Real-time part: `fftsm run --mode realtime` with its default tuning while `fftsm param set`
retunes k_a every (duration / (N + 1)) s: the bag's share of the simulator's states and of the
commands, the missed steps, and each parameter call's round-trip time (p50, p99, max).
Targets (issue 12): nothing lost in lockstep; in real time >= 99.9 % of states and commands,
<= 0.5 % missed steps, every `param set` within 1 s. Not a test: the figures depend on load.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

from diagnostics_watch import steal_seconds
from hogs import cpu_hogs
from ros_domain import keep_dds_local

keep_dds_local()  # (loopback, a leased domain: benchmarks/ros_domain.py)
os.environ.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)

PER_STEP = ('/joint_states', '/effort_controller/commands', '/clock',
            *(f'/controller_node/{name}' for name in ('reference', 'e1', 'e2', 's', 'c_hat',
                                                      'u_eq', 'u_sw', 'u_ad', 'timing')))


def fftsm(*args: str) -> list[str]:
    return [sys.executable, '-m', 'fftsm_tools.cli', *args]


def counts(bag: Path) -> dict[str, int]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return {name: info.msgcount for name, info in reader.topics.items()}


def node_counters(bag: Path, node: str) -> tuple[dict[str, str], int]:
    """The last /diagnostics status of ``node`` in the bag, and how many commands the bag
    holds up to that status (the controller's ``commands`` counter is published with it)."""
    from rosbags.rosbag2 import Reader

    from fftsm_tools.recording.bag import typestore

    store = typestore()
    last: dict[str, str] = {}
    commands = commands_then = 0
    with Reader(bag) as reader:
        conns = [c for c in reader.connections
                 if c.topic in ('/diagnostics', '/effort_controller/commands')]
        for conn, _, raw in reader.messages(connections=conns):
            if conn.topic != '/diagnostics':
                commands += 1
                continue
            for status in store.deserialize_cdr(raw, conn.msgtype).status:
                if status.name.endswith(node):
                    last = {kv.key: kv.value for kv in status.values}
                    commands_then = commands
    return last, commands_then


def run(out: Path, *args: str) -> float:
    """One `fftsm run` (no report); its wall time."""
    start = time.monotonic()
    done = subprocess.run(fftsm('run', '--quiet', '--no-report', '--out', str(out), *args),
                          capture_output=True, text=True, timeout=900)
    if done.returncode != 0:
        raise RuntimeError(f'fftsm run failed ({done.returncode}):\n{done.stderr[-3000:]}')
    return time.monotonic() - start


def lockstep(duration: float, tmp: Path) -> None:
    steps = round(duration / 1e-3)
    want = {t: steps + 1 for t in PER_STEP}
    want['/base/odom'] = steps // 10 + 1
    walls: dict[int, float] = {}
    got: dict[int, dict[str, int]] = {}
    for hogs in (0, 1, 2):
        with cpu_hogs(hogs, seconds=600.0):
            walls[hogs] = run(tmp / f'lockstep_{hogs}', '--duration', str(duration))
        got[hogs] = counts(tmp / f'lockstep_{hogs}' / 'bag')
    print(f'lockstep, paper_case1, {duration:g} s ({steps} steps), recorded by fftsm run:')
    print(f'  {"topic":34s} {"published":>9s} ' + ' '.join(f'{f"{h} hog(s)":>9s}'
                                                         for h in got))
    for topic, n in want.items():
        print(f'  {topic:34s} {n:9d} ' + ' '.join(f'{got[h].get(topic, 0):9d}' for h in got))
    lost = {h: sum(n - got[h].get(t, 0) for t, n in want.items()) for h in got}
    print('  messages lost: ' + ', '.join(f'{h} hog(s) {lost[h]}' for h in got))
    print('  wall time: ' + ', '.join(f'{h} hog(s) {walls[h]:.1f} s ({walls[h] / walls[0]:.2f}'
                                      f'x the run without hogs)' for h in walls))
    unrecorded = run(tmp / 'lockstep_norecord', '--duration', str(duration), '--no-record')
    print(f'  the same run unrecorded (--no-record, FIFO nodes): {unrecorded:.1f} s; recorded '
          f'without hogs / unrecorded = {walls[0] / unrecorded:.2f}')


def percentile(values: list[float], pct: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(pct / 100 * (len(ordered) - 1)))]


def realtime(duration: float, calls: int, tmp: Path) -> None:
    out = tmp / 'realtime'
    proc = subprocess.Popen(fftsm('run', '--quiet', '--mode', 'realtime', '--duration',
                                  str(duration), '--no-report', '--out', str(out)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    times: list[float] = []
    failures: list[str] = []
    steal_before = steal_seconds()
    try:
        log = out / 'logs' / 'sim.log'
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and 'stepping' not in (
                log.read_text(errors='replace') if log.exists() else ''):
            time.sleep(0.05)
        start = time.monotonic()
        for i in range(calls):
            time.sleep(max(0.0, start + (i + 1) * duration / (calls + 1) - time.monotonic()))
            value = f'{0.8 + 0.01 * (i % 2):.2f}'
            t0 = time.monotonic()
            done = subprocess.run(fftsm('param', 'set', 'controller_node', 'k_a', value),
                                  capture_output=True, text=True, timeout=60)
            times.append(time.monotonic() - t0)
            if done.returncode != 0:
                failures.append(done.stderr.strip()[-200:])
        proc.wait(timeout=120 + duration)
    finally:
        if proc.poll() is None:
            proc.kill()
    steal = steal_seconds() - steal_before
    bag = out / 'bag'
    c = counts(bag)
    sim, _ = node_counters(bag, 'sim_node')
    controller, recorded_then = node_counters(bag, 'controller_node')
    published_then = int(controller.get('commands', 0))
    steps = round(duration / 1e-3)  # the run's own count (its last status may be older)
    missed = int(sim.get('missed_commands', 0))
    states = c.get('/joint_states', 0)
    print(f'real time, paper_case1, {duration:g} s, recorded by fftsm run (default tuning):')
    print(f'  states in the bag {states} of {steps + 1} ({100 * states / (steps + 1):.2f} %); '
          f'commands: {recorded_then} in the bag of the {published_then} the controller had '
          f'sent by its last status ({100 * recorded_then / max(published_then, 1):.2f} %); '
          'targets >= 99.9 %')
    print(f'  missed steps {missed} of {steps} ({100 * missed / max(steps, 1):.2f} %, target '
          f'<= 0.5 %); CPU time stolen by the host meanwhile: {1e3 * steal:.0f} ms')
    if times:
        print(f'  fftsm param set round trip over {len(times)} calls: p50 '
              f'{percentile(times, 50):.2f} s, p99 {percentile(times, 99):.2f} s, max '
              f'{max(times):.2f} s (target: each <= 1 s); failed {len(failures)}')
    elif failures:
        print(f'  fftsm param set: every one of {len(failures)} calls failed')
    for failure in failures[:3]:
        print(f'    {failure}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--lockstep', type=float, default=5.0,
                        help='lockstep run length (simulated s) per hog count; 0 skips')
    parser.add_argument('--realtime', type=float, default=30.0,
                        help='real-time run length (s); 0 skips')
    parser.add_argument('--param-sets', type=int, default=20,
                        help='fftsm param set calls spread over the real-time run')
    args = parser.parse_args()
    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} CPUs', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        if args.lockstep > 0:
            lockstep(args.lockstep, Path(tmp))
        if args.realtime > 0:
            realtime(args.realtime, args.param_sets, Path(tmp))
    return 0


if __name__ == '__main__':
    sys.exit(main())
