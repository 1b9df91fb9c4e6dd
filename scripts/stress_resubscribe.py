"""Stress the EventsExecutor: subscriptions destroyed while incompatible publishers come and go.

    .venv/bin/python scripts/stress_resubscribe.py --handlers default --runs 3
    .venv/bin/python scripts/stress_resubscribe.py --handlers none --runs 3

One process storms best-effort publishers on five topics (ten created, one message each, ten
destroyed, every 10 ms); another spins an EventsExecutor while it creates reliable raw
subscriptions to those topics and destroys them 10 ms later, as the recorder does when it
re-subscribes with QoS a publisher can serve (docs/recording.md "Re-subscribing"). Each
reliable reader meets best-effort writers, so the middleware raises incompatible-QoS events.
With rclpy's default event handlers (``--handlers default``) an event can still be queued
when its subscription is destroyed; with none (``--handlers none``, what the recorder makes)
there is nothing to queue. Prints, per run, whether the listener survived and how it ended;
exit status 1 when any listener crashed. Every process keeps DDS on loopback in a domain of
its own (:func:`fftsm_tools.launch.procenv.ros_env`).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

TOPICS = 5


def storm() -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    rclpy.init()
    node = rclpy.create_node('stress_storm')
    while True:
        pubs = [node.create_publisher(String, f'/stress_{i % TOPICS}', best_effort)
                for i in range(2 * TOPICS)]
        for pub in pubs:
            pub.publish(String(data='x'))
        time.sleep(0.01)
        for pub in pubs:
            node.destroy_publisher(pub)


def listen(handlers: str, iterations: int) -> None:
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    options = ({} if handlers == 'default' else
               {'event_callbacks': SubscriptionEventCallbacks(use_default_callbacks=False)})
    rclpy.init()
    node = rclpy.create_node('stress_listener')
    executor = EventsExecutor()
    executor.add_node(node)
    for _ in range(iterations):
        subs = [node.create_subscription(String, f'/stress_{j}', lambda _m: None, reliable,
                                         raw=True, **options) for j in range(TOPICS)]
        end = time.monotonic() + 0.01
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.001)
        for sub in subs:
            node.destroy_subscription(sub)
    print('survived', flush=True)


def run_once(handlers: str, iterations: int, domain_id: int) -> tuple[bool, str]:
    from fftsm_tools.launch.procenv import ros_env

    env = ros_env(domain_id)
    me = [sys.executable, os.path.abspath(__file__)]
    storm_proc = subprocess.Popen([*me, '--role', 'storm'], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)  # the storm discovered first
        done = subprocess.run([*me, '--role', 'listen', '--handlers', handlers,
                               '--iterations', str(iterations)], env=env, capture_output=True,
                              text=True, timeout=300)
    finally:
        storm_proc.kill()
        storm_proc.wait()
    if done.returncode == 0 and 'survived' in done.stdout:
        return True, 'survived'
    lines = [line for line in done.stderr.splitlines()
             if 'Error' in line or 'error' in line or 'fault' in line]
    return False, f'exit {done.returncode}: {lines[-1] if lines else "(no message)"}'


def main(argv: list[str] | None = None) -> int:
    from fftsm_msgs_py.domain_lease import lease_domain_id, release

    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--handlers', choices=('default', 'none'), default='none',
                        help="the subscriptions' event handlers: rclpy's default ones, or none "
                             '(what the recorder makes; default)')
    parser.add_argument('--runs', type=int, default=3, help='listener processes (default 3)')
    parser.add_argument('--iterations', type=int, default=400,
                        help='subscribe-destroy rounds a run (default 400, about 6 s)')
    parser.add_argument('--role', choices=('storm', 'listen'), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == 'storm':
        storm()
        return 0
    if args.role == 'listen':
        listen(args.handlers, args.iterations)
        return 0
    if args.runs < 1 or args.iterations < 1:
        parser.error('--runs and --iterations must be >= 1')
    crashed = 0
    for run in range(args.runs):
        domain = lease_domain_id()  # (one no other fftsm process here holds)
        try:
            ok, how = run_once(args.handlers, args.iterations, domain)
        finally:
            release(domain)
        crashed += not ok
        print(f'run {run + 1}/{args.runs} (handlers {args.handlers}): {how}', flush=True)
    print(f'{crashed} of {args.runs} listeners crashed', flush=True)
    return 1 if crashed else 0


if __name__ == '__main__':
    sys.exit(main())
