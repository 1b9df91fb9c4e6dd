"""``fftsm param`` through a running ``fftsm run``: a local socket, not a new DDS participant.

Every ``fftsm param`` call that joins the DDS graph costs a process its participant (about
0.5 s of a loaded 2-core machine) and every node a burst of discovery work, on the FIFO threads
of the simulator and the controller in real time: a retune took 1-1.4 s and cost missed steps
(docs/faults.md). So ``fftsm run`` serves the parameter services of the nodes it launched on a
Unix socket of its own (mode 0600, this user only), keyed by the run's ``ROS_DOMAIN_ID``, and
``fftsm param`` uses it when it exists: the launcher's node, already part of the graph, makes
the call. Outside ``fftsm run`` (nodes started by hand, ``ros2 run``), or with ``--dds``, the
command joins the graph itself as before.

Protocol: one JSON line each way. Request ``{"verb", "node", "name", "value"}``; answer
``{"code", "stdout", "stderr"}``, what the command would have printed and its exit code.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

#: Longest wait for the launcher's answer (s); a call itself times out inside the launcher.
CLIENT_TIMEOUT_S = 30.0


def socket_path(domain_id: int | str) -> Path:
    """Where ``fftsm run`` of that domain serves parameter calls (per user)."""
    base = os.environ.get('XDG_RUNTIME_DIR') or tempfile.gettempdir()
    return Path(base) / f'fftsm-param-{os.getuid()}-{domain_id}.sock'


def request(path: Path, message: Mapping[str, Any]) -> dict[str, Any] | None:
    """Send one request to the launcher at ``path``; its answer, or None when no launcher
    listens there (no socket, or a stale one)."""
    if not path.exists():
        return None
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
        conn.settimeout(CLIENT_TIMEOUT_S)
        try:
            conn.connect(str(path))
        except OSError:
            return None
        conn.sendall(json.dumps(message).encode('utf-8') + b'\n')
        data = b''
        while not data.endswith(b'\n'):
            chunk = conn.recv(65536)
            if not chunk:
                break
            data += chunk
    answer = json.loads(data.decode('utf-8')) if data else None
    return answer if isinstance(answer, dict) else None


class Relay:
    """The launcher's side: accept requests on ``path`` and answer each with ``handle``.

    ``serve()`` does not block: the launcher calls it between slices of its executor, so the
    rclpy calls ``handle`` makes run on the launcher's thread.
    """

    def __init__(self, path: Path, handle: Callable[[dict[str, Any]], dict[str, Any]]) -> None:
        self.path = path
        self._handle = handle
        if path.exists():
            path.unlink()  # a stale socket of an earlier run of this domain
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old = os.umask(0o177)  # the socket file: this user only
        try:
            self._server.bind(str(path))
        finally:
            os.umask(old)
        self._server.listen(4)
        self._server.setblocking(False)

    def serve(self) -> int:
        """Answer every request waiting now; how many."""
        served = 0
        while True:
            try:
                conn, _ = self._server.accept()
            except (BlockingIOError, InterruptedError):
                return served
            with conn:
                conn.settimeout(5.0)
                try:
                    line = conn.makefile('rb').readline()
                    message = json.loads(line.decode('utf-8'))
                    answer = self._handle(message) if isinstance(message, dict) else {
                        'code': 2, 'stdout': '', 'stderr': 'malformed request'}
                except (OSError, ValueError) as err:
                    answer = {'code': 2, 'stdout': '', 'stderr': f'relay: {err}'}
                try:
                    conn.sendall(json.dumps(answer).encode('utf-8') + b'\n')
                except OSError:
                    pass  # the client went away
            served += 1

    def close(self) -> None:
        self._server.close()
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
