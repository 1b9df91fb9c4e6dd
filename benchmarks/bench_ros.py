"""The ROS 2 stack under time: a real-time run and a lockstep run of the real nodes.

    .venv/bin/python benchmarks/bench_ros.py                  # 30 s real time, 10 s lockstep
    .venv/bin/python benchmarks/bench_ros.py --realtime 10 --lockstep 5 --no-introspection

Prints, for the real-time run: steps, missed control steps (count and %), state-to-command
latency p50/p99 and step-timer jitter p99 (from the simulator's /diagnostics, over its last
10 s window), and the CPU used by each node (from /proc); for the lockstep run: the real-time
factor (simulated s per wall s). Targets on the 2-core machine (issue 5): <= 0.5 % missed,
p99 latency <= 600 us, lockstep >= 2x. Not a test: the numbers depend on the machine's load.

The nodes run as ``fftsm run --no-record`` starts them: pinned apart in lockstep and not
pinned in real time (``--pin`` sets both runs' pinning), SCHED_FIFO (``--priority``), with
idle CPUs polling (``/dev/cpu_dma_latency`` = 0 while the benchmark runs;
``--no-latency-request`` to compare). The figures come from the simulator's own /diagnostics;
this process subscribes to nothing else, so it adds no reader to the 1 kHz topics.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from diagnostics_watch import DiagnosticsWatch, steal_seconds
from ros_domain import keep_dds_local

keep_dds_local()  # (loopback, a leased domain: benchmarks/ros_domain.py)
os.environ.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def tuning(cpus: str, priority: int) -> list[str]:
    out = ['-p', f'cpu_affinity:={cpus}'] if cpus else []
    return out + (['-p', f'thread_priority:={priority}'] if priority else [])


def run_pair(mode: str, duration: float, introspection: bool, logs: Path,
             watcher: DiagnosticsWatch, cpus: tuple[str, str], priority: int
             ) -> tuple[float, dict[str, float]]:
    """Run controller + sim; returns (wall time of stepping, CPU s per node over the part of it
    between the first and the last /diagnostics)."""
    from fftsm_tools.launch.processes import ChildProcess, node_argv

    ctl = ChildProcess(f'controller_{mode}', node_argv(
        'fftsm_controller', 'controller_node', '-p', 'scenario:=paper_case1', '-p',
        f'use_sim_time:={str(mode == "lockstep").lower()}', '-p',
        f'publish_introspection:={str(introspection).lower()}', *tuning(cpus[1], priority)),
        logs / f'ctl_{mode}.log')
    sim = ChildProcess(f'sim_{mode}', node_argv(
        'fftsm_sim', 'sim_node', '-p', f'mode:={mode}', '-p', f'duration:={duration}', '-p',
        'min_subscribers:=1', '-p', 'exit_at_end:=false', *tuning(cpus[0], priority)),
        logs / f'sim_{mode}.log')
    watcher.latest.clear()
    first: tuple[float, float, float] | None = None  # (wall_time_s, cpu sim, cpu controller)
    deadline = time.monotonic() + 60.0 + 20.0 * duration
    try:
        while time.monotonic() < deadline:
            watcher.spin(0.05)
            if sim.returncode is not None or ctl.returncode is not None:
                raise RuntimeError(f'a node died:\n{sim.tail()}\n{ctl.tail()}')
            if 'wall_time_s' not in watcher.counters('sim_node'):
                continue
            if first is None:
                first = (float(watcher.get('sim_node', 'wall_time_s')),
                         cpu_seconds(sim.proc.pid),
                         cpu_seconds(ctl.proc.pid))
            if float(watcher.get('sim_node', 'sim_time_s')) >= duration - 1e-9:
                break
        else:
            raise RuntimeError(f'no end of the run in time:\n{sim.tail()}\n{ctl.tail()}')
        assert first is not None
        cpu_end = (cpu_seconds(sim.proc.pid), cpu_seconds(ctl.proc.pid))
        wall = float(watcher.get('sim_node', 'wall_time_s'))
        span = max(wall - first[0], 1e-9)
        cpu = {'sim': (cpu_end[0] - first[1]) / span * wall,
               'controller': (cpu_end[1] - first[2]) / span * wall}
        return wall, cpu
    finally:
        sim.stop()
        ctl.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--realtime', type=float, default=30.0,
                        help='real-time run length (s), 0 to skip')
    parser.add_argument('--lockstep', type=float, default=10.0,
                        help='lockstep run length (simulated s), 0 to skip')
    parser.add_argument('--no-introspection', action='store_true',
                        help='controller without its ~/ introspection topics')
    parser.add_argument('--pin', metavar='SIM:CONTROLLER',
                        help="the nodes' cpu_affinity parameters in both runs, e.g. 0:1, or "
                        "':' for no pinning (default: as fftsm run sets them on 2 or more "
                        "CPUs, 0:1 in lockstep and ':' in real time)")
    parser.add_argument('--priority', type=int, default=50,
                        help="the nodes' thread_priority (SCHED_FIFO), as fftsm run sets it in "
                        'real time and with --no-record (default 50; 0: normal scheduling)')
    parser.add_argument('--no-latency-request', action='store_true',
                        help='do not hold /dev/cpu_dma_latency at 0 (idle CPUs may halt)')
    args = parser.parse_args()
    introspection = not args.no_introspection
    if args.pin is not None:
        sim_cpus, sep, ctl_cpus = args.pin.partition(':')
        if not sep:
            parser.error(f'--pin {args.pin!r}: expected SIM:CONTROLLER, e.g. 0:1 or :')
    from fftsm_tools.launch.params import rt_tuning

    def pinning(mode: str) -> tuple[str, str]:
        """(sim, controller) cpu_affinity of a run in ``mode``."""
        if args.pin is not None:
            return sim_cpus, ctl_cpus
        sim, controller = rt_tuning(sorted(os.sched_getaffinity(0)), mode, record=False)
        return sim.get('cpu_affinity', ''), controller.get('cpu_affinity', '')

    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, introspection '
          f'{"on" if introspection else "off"}, cpu_affinity (sim, controller) in real time '
          f'{pinning("realtime")}, in lockstep {pinning("lockstep")}, thread_priority '
          f'{args.priority}', flush=True)
    from fftsm_tools.launch.cpu_latency import CpuLatencyRequest

    request = CpuLatencyRequest(0)
    why_not = 'not requested (--no-latency-request)' if args.no_latency_request \
        else request.__enter__()
    print(f'CPU wake-up latency request: {why_not or "held at 0 us"}', flush=True)
    watcher = DiagnosticsWatch('bench_watcher')
    with tempfile.TemporaryDirectory() as tmp:
        try:
            if args.realtime > 0:
                steal = steal_seconds()
                wall, cpu = run_pair('realtime', args.realtime, introspection, Path(tmp),
                                     watcher, pinning('realtime'), args.priority)
                steal = steal_seconds() - steal
                c = watcher.counters('sim_node')
                steps = int(c.get('steps', 0))
                missed = int(c.get('missed_commands', 0))
                print(f'real time, {args.realtime:g} s: {steps} steps in {wall:.2f} s wall; '
                      f'missed {missed} ({100.0 * missed / max(steps, 1):.2f} %, target <= '
                      f'0.5 %); CPU time stolen by the host meanwhile: {1e3 * steal:.0f} ms')
                print(f'  state-to-command latency p50 {c.get("latency_p50_us")} us, p99 '
                      f'{c.get("latency_p99_us")} us (target <= 600); timer jitter p99 '
                      f'{c.get("jitter_p99_us")} us (last 10 s)')
                print(f'  CPU: sim {100 * cpu["sim"] / wall:.0f} %, controller '
                      f'{100 * cpu["controller"] / wall:.0f} % of one core')
            if args.lockstep > 0:
                wall, cpu = run_pair('lockstep', args.lockstep, introspection, Path(tmp),
                                     watcher, pinning('lockstep'), args.priority)
                print(f'lockstep, {args.lockstep:g} simulated s in {wall:.2f} s wall: '
                      f'real-time factor {args.lockstep / wall:.2f}x (target >= 2x); CPU: sim '
                      f'{100 * cpu["sim"] / wall:.0f} %, controller '
                      f'{100 * cpu["controller"] / wall:.0f} %')
                c = watcher.counters('sim_node')
                print(f'  state-to-command latency p50 {c.get("latency_p50_us")} us, p99 '
                      f'{c.get("latency_p99_us")} us; state re-sends {c.get("state_resends")}, '
                      f'stale commands {c.get("stale_commands")}')
        finally:
            watcher.close()
            request.__exit__(None, None, None)
    return 0


if __name__ == '__main__':
    sys.exit(main())
