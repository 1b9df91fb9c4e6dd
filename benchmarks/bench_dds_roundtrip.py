"""The floor of a lockstep step: the round trip of one 7-double message between two rclpy
processes on loopback (EventsExecutor on both sides, the contract's stream QoS), with no
computation at all. A lockstep step costs at least this plus the plant and the law.

    .venv/bin/python benchmarks/bench_dds_roundtrip.py [--count 3000] [--raw] [--pin]
    .venv/bin/python benchmarks/bench_dds_roundtrip.py --raw --period-ms 1 --count 30000

``--raw`` sends CDR bytes and reads with raw subscriptions (what the nodes do); ``--pin`` runs
the two processes on CPUs 0 and 1 (what ``fftsm run`` does to the nodes); ``--poll`` holds
``/dev/cpu_dma_latency`` at 0 so that idle CPUs poll (what ``fftsm run`` does too); ``--fifo``
runs both at SCHED_FIFO (needs CAP_SYS_NICE).

``--period-ms P``: the floor of a real-time run instead. The ping side sends on an rclpy timer
of period P (the simulator's way) and counts a tick as missed when the echo of the previous
ping has not come back, as the simulator counts a step without a fresh command
(``missed_commands``): what a 1 kHz run would miss with no plant, no law and no recorder.

Not a test: the numbers depend on the machine's load.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

from ros_domain import keep_dds_local

keep_dds_local()  # (loopback, a leased domain: benchmarks/ros_domain.py)


def node(role: str, count: int, raw: bool, cpu: str, period_ms: float = 0.0,
         fifo: bool = False) -> int:
    import numpy as np
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from std_msgs.msg import Float64MultiArray

    from fftsm_msgs_py.cdr import Float64ArrayWriter
    from fftsm_msgs_py.qos import STREAM_QOS
    from fftsm_msgs_py.runtime import pin_process

    if fifo:  # (before rclpy's threads exist: they inherit it)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    rclpy.init()
    n = rclpy.create_node(f'roundtrip_{role}')
    pin_process(cpu)
    executor = EventsExecutor()
    executor.add_node(n)
    done: Future = Future()
    if role == 'echo':
        pong = n.create_publisher(Float64MultiArray, '/bench_pong', STREAM_QOS)
        n.create_subscription(Float64MultiArray, '/bench_ping', pong.publish, STREAM_QOS,
                              raw=raw)
        n.create_subscription(Float64MultiArray, '/bench_stop',
                              lambda _m: done.set_result(0), STREAM_QOS)
        deadline = time.monotonic() + 120.0
        while not done.done() and time.monotonic() < deadline:
            executor.spin_until_future_complete(done, timeout_sec=0.1)
        return 0
    ping = n.create_publisher(Float64MultiArray, '/bench_ping', STREAM_QOS)
    stop = n.create_publisher(Float64MultiArray, '/bench_stop', STREAM_QOS)
    msg: Float64MultiArray | bytes = Float64MultiArray(data=[0.0] * 7)
    if raw:
        msg = Float64ArrayWriter(7).encode([0.0] * 7)
    rtts: list[float] = []
    sent = [0.0]

    def on_pong(_m: Float64MultiArray) -> None:
        rtts.append(time.perf_counter() - sent[0])
        if len(rtts) >= count:
            done.set_result(0)
            return
        sent[0] = time.perf_counter()
        ping.publish(msg)

    answered, missed, ticks = [True], [0], [0]

    def on_paced_pong(_m: Float64MultiArray) -> None:
        if not answered[0]:
            rtts.append(time.perf_counter() - sent[0])
            answered[0] = True

    def on_tick() -> None:
        if ticks[0] >= count:
            done.set_result(0)
            return
        ticks[0] += 1
        if not answered[0]:
            missed[0] += 1
        answered[0] = False
        sent[0] = time.perf_counter()
        ping.publish(msg)

    n.create_subscription(Float64MultiArray, '/bench_pong',
                          on_paced_pong if period_ms > 0 else on_pong, STREAM_QOS, raw=raw)
    while ping.get_subscription_count() < 1 or stop.get_subscription_count() < 1:
        executor.spin_until_future_complete(Future(), timeout_sec=0.05)
    executor.spin_until_future_complete(Future(), timeout_sec=1.0)
    if period_ms > 0:
        n.create_timer(period_ms / 1e3, on_tick)
    else:
        sent[0] = time.perf_counter()
        ping.publish(msg)
    deadline = time.monotonic() + 60.0 + count * period_ms / 1e3
    while not done.done() and time.monotonic() < deadline:
        executor.spin_until_future_complete(done, timeout_sec=0.1)
    stop.publish(Float64MultiArray())
    executor.spin_until_future_complete(Future(), timeout_sec=0.2)
    r = np.array(rtts) * 1e6
    if period_ms > 0:
        print(f'{"SCHED_FIFO" if fifo else "no SCHED_FIFO"}, paced every {period_ms:g} ms: '
              f'{ticks[0]} ticks, {missed[0]} missed ({100 * missed[0] / max(ticks[0], 1):.2f} '
              f'%); answered round trips p50 {np.percentile(r, 50):.0f} us, p99 '
              f'{np.percentile(r, 99):.0f} us', flush=True)
        return 0
    print(f'{"bytes" if raw else "message objects"}, {"pinned" if cpu else "not pinned"}: '
          f'{r.size} round trips: p50 {np.percentile(r, 50):.0f} us, p90 '
          f'{np.percentile(r, 90):.0f} us, p99 {np.percentile(r, 99):.0f} us '
          f'(floor of one lockstep step: {1e6 / max(np.percentile(r, 50), 1):.0f} steps/s '
          f'= {1e3 / max(np.percentile(r, 50), 1):.1f}x real time at 1 kHz)')
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=3000, help='round trips to time')
    parser.add_argument('--raw', action='store_true',
                        help='CDR bytes and raw subscriptions instead of message objects')
    parser.add_argument('--pin', action='store_true',
                        help='the ping process on CPU 0, the echo process on CPU 1')
    parser.add_argument('--poll', action='store_true',
                        help='idle CPUs poll instead of halting (/dev/cpu_dma_latency = 0)')
    parser.add_argument('--fifo', action='store_true',
                        help='both processes at SCHED_FIFO (needs CAP_SYS_NICE)')
    parser.add_argument('--period-ms', type=float, default=0.0,
                        help='pace the pings on a timer of this period and count the ticks '
                             'whose previous ping is unanswered (the real-time floor)')
    parser.add_argument('--role', choices=('ping', 'echo'), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.period_ms < 0 or args.count < 1:
        parser.error('--period-ms must be >= 0 and --count >= 1')
    if args.role:
        cpu = ('0' if args.role == 'ping' else '1') if args.pin else ''
        return node(args.role, args.count, args.raw, cpu, args.period_ms, args.fifo)
    flags = [f for f, on in (('--raw', args.raw), ('--pin', args.pin), ('--fifo', args.fifo))
             if on] + ['--period-ms', str(args.period_ms)]
    env = dict(os.environ)
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    from fftsm_tools.launch.cpu_latency import CpuLatencyRequest

    request = CpuLatencyRequest(0)
    if args.poll:
        why_not = request.__enter__()
        print(f'CPU wake-up latency request: {why_not or "held at 0 us"}', flush=True)
    echo = subprocess.Popen([sys.executable, __file__, '--role', 'echo', *flags], env=env)
    try:
        return subprocess.run([sys.executable, __file__, '--role', 'ping', '--count',
                               str(args.count), *flags], env=env, check=False).returncode
    finally:
        try:
            echo.wait(10.0)
        except subprocess.TimeoutExpired:
            echo.kill()
        request.__exit__(None, None, None)


if __name__ == '__main__':
    sys.exit(main())
