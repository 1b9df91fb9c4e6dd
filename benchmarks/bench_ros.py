"""The ROS 2 stack under time: a real-time run and a lockstep run of the real nodes.

    .venv/bin/python benchmarks/bench_ros.py                  # 30 s real time, 10 s lockstep
    .venv/bin/python benchmarks/bench_ros.py --realtime 10 --lockstep 5 --no-introspection

Prints, for the real-time run: steps, missed control steps (count and %), state-to-command
latency p50/p99 and step-timer jitter p99 (from the simulator's /diagnostics, over its last
10 s window), and the CPU used by each node (from /proc); for the lockstep run: the real-time
factor (simulated s per wall s). Targets on the 2-core machine (issue 5): <= 0.5 % missed,
p99 latency <= 600 us, lockstep >= 2x. Not a test: the numbers depend on the machine's load.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))
os.environ.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Watcher:
    """/diagnostics counters and /joint_states arrival times, in this process."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState

        from fftsm_msgs_py.diagnostics import counters_from_message

        rclpy.init()
        self.node = rclpy.create_node('bench_watcher')
        self.sim: dict[str, str] = {}
        self.states: list[tuple[float, int]] = []

        def on_diag(msg: DiagnosticArray) -> None:
            self.sim = counters_from_message(msg, '/sim_node') or self.sim

        def on_state(msg: JointState) -> None:
            st = msg.header.stamp
            self.states.append((time.monotonic(), st.sec * 10**9 + st.nanosec))

        self.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        self.node.create_subscription(JointState, '/joint_states', on_state,
                                      QoSProfile(depth=100))
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        from rclpy.task import Future

        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_until_future_complete(Future(), timeout_sec=0.1)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def run_pair(mode: str, duration: float, introspection: bool, logs: Path,
             watcher: Watcher) -> tuple[float, dict[str, float]]:
    """Run controller + sim; returns (wall time of stepping, CPU s per node)."""
    from fftsm_tools.processes import ChildProcess, node_argv

    ctl = ChildProcess(f'controller_{mode}', node_argv(
        'fftsm_controller', 'controller_node', '-p', 'scenario:=paper_case1', '-p',
        f'use_sim_time:={str(mode == "lockstep").lower()}', '-p',
        f'publish_introspection:={str(introspection).lower()}'), logs / f'ctl_{mode}.log')
    sim = ChildProcess(f'sim_{mode}', node_argv(
        'fftsm_sim', 'sim_node', '-p', f'mode:={mode}', '-p', f'duration:={duration}', '-p',
        'min_subscribers:=2', '-p', 'exit_at_end:=false'), logs / f'sim_{mode}.log')
    watcher.states.clear()
    watcher.sim = {}
    cpu0 = {'sim': 0.0, 'controller': 0.0}
    started = None
    deadline = time.monotonic() + 60.0 + 20.0 * duration
    try:
        while time.monotonic() < deadline:
            watcher.spin(0.2)
            if started is None and watcher.states:
                started = time.monotonic()
                cpu0 = {'sim': cpu_seconds(sim.proc.pid),
                        'controller': cpu_seconds(ctl.proc.pid)}
            t_sim = float(watcher.sim.get('sim_time_s', 0.0))
            if t_sim >= duration - 1e-9 and watcher.states and \
                    watcher.states[-1][1] >= round(duration * 1e9):
                break
            if sim.returncode is not None or ctl.returncode is not None:
                raise RuntimeError(f'a node died:\n{sim.tail()}\n{ctl.tail()}')
        wall = watcher.states[-1][0] - watcher.states[0][0]
        cpu = {'sim': cpu_seconds(sim.proc.pid) - cpu0['sim'],
               'controller': cpu_seconds(ctl.proc.pid) - cpu0['controller']}
        watcher.spin(0.7)  # one more /diagnostics with the final counters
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
    args = parser.parse_args()
    introspection = not args.no_introspection
    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, introspection '
          f'{"on" if introspection else "off"}', flush=True)
    watcher = Watcher()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            if args.realtime > 0:
                wall, cpu = run_pair('realtime', args.realtime, introspection, Path(tmp),
                                     watcher)
                c = watcher.sim
                steps = int(c.get('steps', 0))
                missed = int(c.get('missed_commands', 0))
                print(f'real time, {args.realtime:g} s: {steps} steps in {wall:.2f} s wall; '
                      f'missed {missed} ({100.0 * missed / max(steps, 1):.2f} %, target <= '
                      f'0.5 %)')
                print(f'  state-to-command latency p50 {c.get("latency_p50_us")} us, p99 '
                      f'{c.get("latency_p99_us")} us (target <= 600); timer jitter p99 '
                      f'{c.get("jitter_p99_us")} us (last 10 s)')
                print(f'  CPU: sim {100 * cpu["sim"] / wall:.0f} %, controller '
                      f'{100 * cpu["controller"] / wall:.0f} % of one core')
            if args.lockstep > 0:
                wall, cpu = run_pair('lockstep', args.lockstep, introspection, Path(tmp),
                                     watcher)
                print(f'lockstep, {args.lockstep:g} simulated s in {wall:.2f} s wall: '
                      f'real-time factor {args.lockstep / wall:.2f}x (target >= 2x); CPU: sim '
                      f'{100 * cpu["sim"] / wall:.0f} %, controller '
                      f'{100 * cpu["controller"] / wall:.0f} %')
                print(f'  state-to-command latency p50 {watcher.sim.get("latency_p50_us")} us, '
                      f'p99 {watcher.sim.get("latency_p99_us")} us')
        finally:
            watcher.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
