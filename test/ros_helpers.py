"""Helpers for tests that run the real nodes as separate processes (loopback DDS only)."""

from __future__ import annotations

import os
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.launch.processes import RECORDER_GRACE_S, ChildProcess, node_argv


def start_sim(tmp_path: Path, *ros_args: str, name: str = 'sim') -> ChildProcess:
    return ChildProcess(name, node_argv('fftsm_sim', 'sim_node', *ros_args),
                        tmp_path / f'{name}.log')


def start_controller(tmp_path: Path, *ros_args: str, name: str = 'controller') -> ChildProcess:
    return ChildProcess(name, node_argv('fftsm_controller', 'controller_node', *ros_args),
                        tmp_path / f'{name}.log')


@contextmanager
def ros_context() -> Iterator[Any]:
    """rclpy initialised in this test process (conftest has set loopback and the domain)."""
    import rclpy
    from rclpy.context import Context

    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


class Spinner:
    """Spin one node of the test process in a background thread (EventsExecutor, sliced)."""

    def __init__(self, node: Any, context: Any) -> None:
        from rclpy.experimental import EventsExecutor

        self.node = node
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(node)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from rclpy.task import Future

        never = Future()
        while not self._stop.is_set():
            with self._lock:
                self.executor.spin_until_future_complete(never, timeout_sec=0.05)

    def call(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn`` between executor slices (rclpy objects are not thread-safe)."""
        with self._lock:
            return fn()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()


def wait_for(predicate: Callable[[], bool], timeout: float, what: str,
             procs: tuple[ChildProcess, ...] = ()) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}\n{logs(procs)}')


def logs(procs: Any) -> str:
    """The last log lines of each child process, for an assertion's message."""
    return '\n'.join(f'--- {p.name} (rc={p.returncode})\n{p.tail(30)}' for p in procs)


def record_lockstep_run(tmp_path: Path, duration: float, *, recorder_args: tuple[str, ...] = (),
                        node_args: tuple[str, ...] = (), mid_run: Any = None,
                        timeout: float = 50.0, scenario: str = 'paper_case1',
                        controller_args: tuple[str, ...] = (),
                        before_sim: Any = None) -> tuple[Path, str]:
    """Recorder, controller and lockstep simulator (of ``scenario``) as child processes, the
    recorder first (the ``ros2 bag record`` habit); the bag and the recorder's last log lines.
    The simulator waits for the recorder (docs/recording.md), so the bag holds every state and
    command, however loaded the machine; a subscriber of the test's own would not (a writer's
    depth is 10: one that falls further behind loses states, as a probe did under load).
    ``node_args`` go to both nodes, ``controller_args`` to the controller;
    ``before_sim(procs)`` runs once the controller has started, before the simulator (make a
    parameter client there: docs/testing.md); ``mid_run(recorder, procs)`` while the
    simulation goes on."""
    from fftsm_tools.launch.procenv import fftsm_argv

    bag = tmp_path / 'bag'
    rec = ChildProcess('recorder', fftsm_argv('record', '--out', str(bag), '--use-sim-time',
                                              '--progress-period', '0.2', *recorder_args),
                       tmp_path / 'recorder.log', grace=RECORDER_GRACE_S)
    procs: list[ChildProcess] = [rec]
    try:
        wait_for(lambda: 'fftsm record: recording' in rec.tail(), 30.0, 'the recorder', (rec,))
        ctl = start_controller(tmp_path, '-p', f'scenario:={scenario}', '-p',
                               'use_sim_time:=true', *node_args, *controller_args)
        procs.append(ctl)
        if before_sim is not None:
            before_sim(tuple(procs))
        # The controller and the recorder are the two /joint_states subscribers.
        sim = start_sim(tmp_path, '-p', f'scenario:={scenario}', '-p', f'duration:={duration}',
                        '-p', 'min_subscribers:=2', *node_args)
        procs.append(sim)
        if mid_run is not None:
            mid_run(rec, tuple(procs))
        wait_for(lambda: sim.returncode is not None, timeout, 'the simulator to finish',
                 tuple(procs))
        assert sim.returncode == 0, sim.tail()
    finally:
        # The simulator has ended; the controller, then the recorder (which drains what is on
        # its way before closing the bag).
        codes = {p.name: p.stop() for p in reversed(procs)}
    assert codes['recorder'] == 0, f"rc={codes['recorder']}\n{rec.tail()}"
    assert codes.get('controller', 0) == 0, next(p for p in procs if p.name == 'controller').tail()
    return bag, rec.tail(5)


def launch(tmp_path: Path, *args: str) -> subprocess.Popen[bytes]:
    """``fftsm run --quiet --out TMP/run ARGS`` as a child process, its output on a pipe."""
    return subprocess.Popen(fftsm_argv('run', '--quiet', '--out', str(tmp_path / 'run'), *args),
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)


def finish(proc: subprocess.Popen[bytes], timeout: float = 120.0) -> tuple[int, str]:
    """The exit status and output of a :func:`launch`; a run that does not end fails the test."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired as err:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError('fftsm run did not end:\n' + out.decode(errors='replace')) from err
    return proc.returncode, out.decode(errors='replace')
