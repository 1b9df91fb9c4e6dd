"""What the Foxglove live view costs a real-time run (``fftsm run --foxglove``).

    .venv/bin/python benchmarks/bench_live_view.py [--duration 20] [--pairs 2]

Interleaved pairs of unrecorded real-time runs of paper_case1, each serving the live view:
one with no client, one with a WebSocket client subscribed to every channel (what the
Foxglove app does with a 3D panel and a few plots open). Prints each run's missed steps (the
simulator's count) and the host's stolen CPU time, and the messages the client received per
channel. Not a test: the figures depend on the machine's load.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

from diagnostics_watch import steal_seconds
from ros_domain import keep_dds_local

keep_dds_local()  # (loopback, a leased domain: benchmarks/ros_domain.py)
os.environ.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


async def watch_everything(port: int, stop: threading.Event, counts: dict[str, int]) -> None:
    import websockets

    while True:
        try:
            ws = await websockets.connect(f'ws://127.0.0.1:{port}',
                                          subprotocols=['foxglove.sdk.v1'], open_timeout=5)
            break
        except OSError:
            await asyncio.sleep(0.3)
    async with ws:
        topics: dict[int, str] = {}
        next_id = 1
        while not stop.is_set():
            try:
                message = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:  # the run has ended
                return
            if isinstance(message, str):
                doc = json.loads(message)
                if doc.get('op') == 'advertise':
                    subs = []
                    for channel in doc['channels']:
                        topics[next_id] = channel['topic']
                        subs.append({'id': next_id, 'channelId': channel['id']})
                        next_id += 1
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
            elif message[0] == 0x01:
                topic = topics[int.from_bytes(message[1:5], 'little')]
                counts[topic] = counts.get(topic, 0) + 1


def one_run(duration: float, watched: bool) -> tuple[int, float, dict[str, int]]:
    port = free_port()
    out = Path(tempfile.mkdtemp(prefix='fftsm_live_'))
    argv = [sys.executable, '-m', 'fftsm_tools.cli', 'run', '--mode', 'realtime', '--duration',
            str(duration), '--no-record', '--quiet', '--out', str(out / 'run'), '--foxglove',
            str(port)]
    counts: dict[str, int] = {}
    stop = threading.Event()
    client = threading.Thread(target=lambda: asyncio.run(watch_everything(port, stop, counts)),
                              daemon=True) if watched else None
    stolen = steal_seconds()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    if client is not None:
        client.start()
    try:
        proc.wait(timeout=duration + 120)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(30)
        stop.set()
        if client is not None:
            client.join(5)
    stolen = steal_seconds() - stolen
    log = (out / 'run' / 'logs' / 'sim.log').read_text(encoding='utf-8', errors='replace')
    found = re.search(r'missed_commands (\d+)', log)
    return (int(found.group(1)) if found else -1), stolen, counts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--pairs', type=int, default=2)
    args = parser.parse_args()
    steps = round(args.duration / 1e-3)
    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} CPUs; real time, '
          f'paper_case1, {args.duration:g} s, not recorded, live view served')
    for pair in range(args.pairs):
        for watched in (False, True):
            missed, stolen, counts = one_run(args.duration, watched)
            what = 'client on every channel' if watched else 'no client          '
            print(f'  pair {pair + 1}, {what}: missed steps {missed} of {steps} '
                  f'({100 * missed / steps:.2f} %), host steal {1e3 * stolen:.0f} ms', flush=True)
            if watched:
                busiest = sorted(counts.items(), key=lambda kv: -kv[1])[:4]
                print('    received: ' + ', '.join(f'{t} {n}' for t, n in busiest) +
                      f' ... ({len(counts)} channels, {sum(counts.values())} messages)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
