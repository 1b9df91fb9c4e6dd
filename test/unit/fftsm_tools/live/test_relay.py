"""fftsm param through a running fftsm run: the relay socket (ROS-free), and a live retune of a
launched stack that needs no DDS participant of its own."""

from __future__ import annotations

import json
import os
import socket
import stat
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.live.relay import Relay, request, socket_path


def _serving(relay: Relay, stop: threading.Event) -> threading.Thread:
    def loop() -> None:
        while not stop.is_set():
            relay.serve()
            time.sleep(0.005)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    return thread


def test_a_request_gets_the_handlers_answer_and_the_socket_is_this_users(tmp_path: Path
                                                                           ) -> None:
    seen: list[dict[str, Any]] = []

    def handle(message: dict[str, Any]) -> dict[str, Any]:
        seen.append(message)
        return {'code': 1, 'stdout': f'{message["verb"]} {message["name"]}\n', 'stderr': ''}

    path = tmp_path / 'relay.sock'
    path.write_text('a stale file from an earlier run')
    relay = Relay(path, handle)
    assert stat.S_IMODE(path.stat().st_mode) & 0o077 == 0
    stop = threading.Event()
    thread = _serving(relay, stop)
    try:
        answer = request(path, {'verb': 'set', 'node': '/n', 'name': 'k_a', 'value': 2})
        assert answer == {'code': 1, 'stdout': 'set k_a\n', 'stderr': ''}
        assert seen == [{'verb': 'set', 'node': '/n', 'name': 'k_a', 'value': 2}]
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:  # garbage in
            conn.connect(str(path))
            conn.sendall(b'not json\n')
            reply = json.loads(conn.makefile('rb').readline())
        assert reply['code'] == 2 and reply['stderr'].startswith('relay: ')
    finally:
        stop.set()
        thread.join(2.0)
        relay.close()
    assert not path.exists()
    assert request(path, {'verb': 'get'}) is None  # nobody listens: fftsm param uses DDS
    path.write_text('')
    assert request(path, {'verb': 'get'}) is None  # a stale file is no listener either


def test_the_socket_is_per_user_and_per_domain() -> None:
    assert socket_path(7) != socket_path(8)
    assert f'-{os.getuid()}-7.sock' in str(socket_path(7))


def _node_logs(run: Path) -> str:
    """The last lines of the launched nodes' logs, for an assertion's message."""
    return ''.join(f'\n--- {log.name}\n' + '\n'.join(log.read_text().splitlines()[-20:])
                   for log in sorted((run / 'logs').glob('*.log')))


@pytest.mark.ros
def test_fftsm_param_retunes_a_launched_stack_through_the_launcher(tmp_path: Path) -> None:
    domain = int(ros_env()['ROS_DOMAIN_ID'])
    # (3600 simulated s: a lockstep run goes at 5x real time or more, and must outlive the
    # test, which stops it.)
    run = subprocess.Popen(fftsm_argv('run', '--quiet', '--duration', '3600', '--no-report',
                                      '--out', str(tmp_path / 'run')),
                           env=ros_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           stdin=subprocess.DEVNULL, text=True)
    path = socket_path(domain)
    try:
        deadline = time.monotonic() + 60.0
        while not path.exists():
            assert time.monotonic() < deadline and run.poll() is None, 'no relay socket'
            time.sleep(0.1)
        # The relay is up before the nodes are: wait for the controller to be active (its
        # start, numba and Pinocchio imported, took over 10 s on a machine at load 12).
        log = tmp_path / 'run' / 'logs' / 'controller.log'
        deadline = time.monotonic() + 120.0
        while not (log.exists() and 'activate: active' in log.read_text(errors='replace')):
            assert time.monotonic() < deadline and run.poll() is None, \
                'the controller did not become active' + _node_logs(tmp_path / 'run')
            time.sleep(0.1)
        # The launcher answers: the same lines and codes as the DDS path.
        answer = request(path, {'verb': 'set', 'node': '/controller_node', 'name': 'k_a',
                                'value': 1.5, 'timeout': 10})
        assert answer == {'code': 0, 'stdout': 'Set parameter successful\n', 'stderr': ''}, \
            _node_logs(tmp_path / 'run')
        done = subprocess.run(fftsm_argv('param', 'get', 'controller_node', 'k_a'),
                              env=ros_env(), capture_output=True, text=True, timeout=60)
        assert (done.returncode, done.stdout) == (0, 'Double value is: 1.5\n'), \
            done.stderr + _node_logs(tmp_path / 'run')
        done = subprocess.run(fftsm_argv('param', 'set', 'controller_node', 'beta1', '0.5'),
                              env=ros_env(), capture_output=True, text=True, timeout=60)
        assert done.returncode == 1 and 'beta1=0.5 violates' in done.stdout, done
    finally:
        run.send_signal(2)
        run.wait(60)
    assert not path.exists()  # the launcher took it down with it
