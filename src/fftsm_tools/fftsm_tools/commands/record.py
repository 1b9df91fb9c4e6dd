"""``fftsm record``: record topics of a running stack into a rosbag2 v9 MCAP bag.

The bag is finalised (MCAP footer, ``metadata.yaml``) when the duration ends, on SIGINT and
SIGTERM, and when the recorder fails; it is flushed once per second, so ``kill -9`` loses at most
about a second. SIGINT/SIGTERM only set a flag that the spin loop checks (rclpy's own handlers are
off), so a signal never interrupts a message half-written.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Mapping
from types import FrameType
from typing import Any

PROGRESS_PERIOD_S = 2.0
#: On a stop, keep recording until this long without a message (s), at most DRAIN_MAX_S.
DRAIN_QUIET_S = 0.3
DRAIN_MAX_S = 2.0
#: How long the loop waits for the recorder's own events (timers, parameter replies) before it
#: takes what has arrived on the recorded topics (Recorder.take_pending), with --use-sim-time
#: (a lockstep run, whose nodes wait for the recorder's progress) and without (real time,
#: where nothing waits for it: each wake-up of the recorder is a chance to delay a node's;
#: beside a 1 kHz real-time run at 1 ms the p99 latency was 700-770 us, at 10 ms 450-500 us).
POLL_PERIOD_S = 0.001
POLL_PERIOD_REALTIME_S = 0.01


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        'record',
        help='record the stack (or given topics) into a rosbag2 MCAP bag',
        description='Record topics into a rosbag2 bag (format version 9, MCAP storage) from the '
        'raw bytes on the wire. Without TOPIC arguments: every contract topic, the controller '
        'introspection topics, /diagnostics, /parameter_events and /rosout. Stop with Ctrl-C, '
        'SIGTERM or --duration; the bag is finalised in every case. The bag describes its run in '
        "metadata.yaml's custom_data: the scenario and its digest, both nodes' parameters at "
        'the start, the mode, the seeds, the package versions and the git commit. See '
        'docs/recording.md.',
    )
    parser.add_argument('--out', required=True, help='bag directory to create (must not exist)')
    parser.add_argument(
        'topics', nargs='*', metavar='TOPIC[:TYPE]',
        help='absolute topic names, optionally with their type (e.g. /x:std_msgs/msg/String); '
        'a topic without a type is recorded with the type its publishers offer',
    )
    parser.add_argument('--duration', type=float, default=None,
                        help='stop after this many wall-clock seconds (default: until a signal)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='stamp messages with /clock time instead of wall time')
    parser.add_argument('--controller-node', default=None,
                        help='node name whose ~/ introspection topics are recorded '
                        '(default: controller_node)')
    parser.add_argument('--custom-data', action='append', default=[], metavar='KEY=VALUE',
                        help="one more entry of metadata.yaml's custom_data, as ros2 bag "
                        'record --custom-data; repeatable')
    parser.add_argument('--progress-period', type=float, default=PROGRESS_PERIOD_S,
                        help='seconds between message-count lines on stderr (0: none)')
    # Test hook: the recorder callback raises after N messages (the bag must still finalise).
    parser.add_argument('--inject-fault-after', type=int, default=None, help=argparse.SUPPRESS)
    # Test hook: the recorder takes this long (us) over each message (a slow disk, a busy CPU).
    parser.add_argument('--inject-delay-us', type=int, default=0, help=argparse.SUPPRESS)
    # Test hook: the status publisher appears this long (s) after the /joint_states reader
    # first matched a publisher.
    parser.add_argument('--inject-status-delay', type=float, default=0.0,
                        help=argparse.SUPPRESS)
    parser.set_defaults(func=_run)


def parse_custom_data(items: list[str]) -> dict[str, str]:
    """``['KEY=VALUE', ...]`` as custom_data entries; the keys of fftsm's own description
    are refused."""
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.recording.description import PREFIX

    out = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise ToolsError(f'--custom-data {item!r}: expected KEY=VALUE')
        if key.startswith(PREFIX):
            raise ToolsError(f'--custom-data {item!r}: keys beginning {PREFIX!r} are the '
                             "recorder's own")
        out[key] = value
    return out


def _progress_line(elapsed_s: float, counts: Mapping[str, int]) -> str:
    parts = ' '.join(f'{topic}={n}' for topic, n in counts.items())
    return f'fftsm record: t={elapsed_s:.1f}s total={sum(counts.values())} {parts}'.rstrip()


def _drain(executor: Any, node: Any, poll: float = POLL_PERIOD_S) -> None:
    """Record what is already on its way before closing: spin until no message has arrived
    for DRAIN_QUIET_S (at most DRAIN_MAX_S), so a recorder that lags its publishers (a loaded
    machine) loses nothing they sent before the stop."""
    deadline = time.monotonic() + DRAIN_MAX_S
    total = sum(node.counts.values())
    quiet_since = time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - quiet_since < DRAIN_QUIET_S:
        executor.spin_once(timeout_sec=poll)
        node.take_pending()
        now_total = sum(node.counts.values())
        if now_total != total:
            total = now_total
            quiet_since = time.monotonic()


def _run(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from fftsm_msgs_py.contract import CONTROLLER_NODE
    from fftsm_msgs_py.runtime import pass_start_gate
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.recording.bag import BagWriter, known_type
    from fftsm_tools.recording.recorder import Recorder, parse_topic

    if not pass_start_gate():  # (behind fftsm run's gate: imported, now told to go or not)
        return 0
    try:
        requests = [parse_topic(t) for t in args.topics] or None
        for request in requests or ():
            if request.msgtype is not None and not known_type(request.msgtype):
                raise ToolsError(f'{request.name}: type {request.msgtype!r} is not in the ROS 2 '
                                 'Jazzy type store, so it cannot be recorded (check the name: '
                                 'pkg/msg/Type)')
        custom = parse_custom_data(args.custom_data)
        if args.duration is not None and not args.duration > 0:
            raise ToolsError(f'--duration must be > 0 s, got {args.duration!r}')
        bag = BagWriter(args.out)
    except ToolsError as err:
        print(f'fftsm record: {err}', file=sys.stderr)
        return 2

    stop: list[str] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.append(signal.Signals(signum).name)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    start = time.monotonic()
    node: Recorder | None = None
    executor: Any = None

    def finalise() -> None:
        try:
            if node is not None and not bag.closed:  # (what the bag says of its run)
                bag.describe(node.description(custom))
        except Exception as err:  # the bag is closed whatever happens
            print(f'fftsm record: the bag does not describe its run: {err}', file=sys.stderr)
        finally:
            bag.close()
    try:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = Recorder(
            bag, requests, use_sim_time=args.use_sim_time,
            controller_node=args.controller_node or CONTROLLER_NODE,
            fail_after=args.inject_fault_after, delay_us=args.inject_delay_us,
            status_delay_s=args.inject_status_delay,
        )
        executor = EventsExecutor()
        executor.add_node(node)
        print(f'fftsm record: recording to {args.out}; subscribed {len(node.subscribed)}, '
              f'waiting for {list(node.waiting)}', file=sys.stderr)
        poll = POLL_PERIOD_S if args.use_sim_time else POLL_PERIOD_REALTIME_S
        deadline = None if args.duration is None else start + args.duration
        next_progress = start + args.progress_period
        try:
            while not stop and (deadline is None or time.monotonic() < deadline):
                executor.spin_once(timeout_sec=poll)
                node.take_pending()
                now = time.monotonic()
                if args.progress_period > 0 and now >= next_progress:
                    next_progress = now + args.progress_period
                    print(_progress_line(now - start, node.counts), file=sys.stderr)
        except (KeyboardInterrupt, ExternalShutdownException):
            stop.append('shutdown')
        else:
            _drain(executor, node, poll)
    except BaseException:
        finalise()
        print(f'fftsm record: failed; bag finalised at {args.out}', file=sys.stderr)
        raise
    finally:
        finalise()
        if executor is not None:
            executor.shutdown()  # first: it holds the node's entities (as runtime.run_node)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    reason = stop[0] if stop else 'duration'
    counts = bag.counts
    print(_progress_line(time.monotonic() - start, counts), file=sys.stderr)
    print(f'fftsm record: stopped ({reason}); {sum(counts.values())} messages in {args.out}',
          file=sys.stderr)
    return 0
