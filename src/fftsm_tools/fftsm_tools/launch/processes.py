"""Child processes of the stack (nodes, recorder): start with a loopback ROS environment, log to
a file, stop with SIGINT then SIGTERM then SIGKILL, report exit code and last log lines."""

from __future__ import annotations

import collections
import os
import signal
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from fftsm_tools.launch.procenv import ros_env


def _detach_and_die_with_parent() -> None:
    """In the child: leave the terminal's process group (Ctrl-C reaches only the parent, which
    stops the children in order) and get SIGTERM if the parent dies (no orphaned nodes)."""
    import ctypes

    os.setpgrp()
    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def node_argv(package: str, executable: str, *ros_args: str) -> list[str]:
    """``ros2 run PACKAGE EXECUTABLE --ros-args ...`` without ros2cli: this interpreter runs the
    package's node module."""
    module = {'sim_node': 'fftsm_sim.sim_node',
              'controller_node': 'fftsm_controller.controller_node'}[executable]
    argv = [sys.executable, '-m', module]
    if ros_args:
        argv += ['--ros-args', *ros_args]
    assert package == module.split('.')[0]
    return argv


#: How long a recorder is given to end after SIGINT, and after SIGTERM (s): it drains what is
#: on its way, then closes the bag. On a loaded machine (a ROS test loop at load 13, beside two
#: CPU hogs) that took longer than the 5 s the nodes get, and the SIGTERM that followed cost
#: the run its recorder's exit status.
RECORDER_GRACE_S = 30.0


class StartGate:
    """The launcher's side of the start gate (:func:`fftsm_msgs_py.runtime.pass_start_gate`):
    children started behind it import their modules, then wait before ``rclpy.init`` until
    :meth:`open` lets them through, or :meth:`give_up` sends them home (they exit 0 without
    having started anything of ROS). A pipe: each child reads one byte of it."""

    def __init__(self) -> None:
        self._read, self._write = os.pipe()
        self.behind = 0  #: children started behind the gate
        self.state = 'closed'

    def child_env(self) -> dict[str, str]:
        from fftsm_msgs_py.runtime import START_GATE_FD

        return {START_GATE_FD: str(self._read)}

    def child_fds(self) -> tuple[int, ...]:
        return (self._read,)

    def open(self) -> None:
        """Let every child behind the gate through."""
        from fftsm_msgs_py.runtime import START_GATE_GO

        if self.state == 'closed':
            os.write(self._write, START_GATE_GO * self.behind)
            self.state = 'open'
            self._close()

    def give_up(self) -> None:
        """Send every child behind the gate home (end of file: none of them starts)."""
        if self.state == 'closed':
            self.state = 'given up'
            self._close()

    def _close(self) -> None:
        for fd in (self._read, self._write):
            os.close(fd)


class ChildProcess:
    """One child process with its output in ``log_path``; :meth:`stop` gives it ``grace``
    seconds per signal."""

    def __init__(self, name: str, argv: Sequence[str], log_path: Path,
                 domain_id: int | None = None, env: Mapping[str, str] | None = None,
                 grace: float = 5.0, gate: StartGate | None = None) -> None:
        self.name = name
        self.grace = grace
        self.argv = list(argv)
        self.log_path = log_path
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = log_path.open('wb')
        same = self.argv[0] == sys.executable  # (then no second start: procenv.ros_env)
        child_env = ros_env(domain_id, env, same_interpreter=same)
        if gate is not None:
            child_env.update(gate.child_env())
        self.proc = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=child_env,
                                     pass_fds=() if gate is None else gate.child_fds(),
                                     preexec_fn=_detach_and_die_with_parent)
        if gate is not None:
            gate.behind += 1

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def wait(self, timeout: float | None = None) -> int | None:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, grace: float | None = None) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, each after ``grace`` seconds (the process's own
        by default); the exit code."""
        grace = self.grace if grace is None else grace
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            if self.wait(grace) is not None:
                break
        code = self.proc.wait()
        self._log.close()
        return code

    def kill(self) -> None:
        """SIGKILL now (fault injection; a start given up)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def close_log(self) -> None:
        if not self._log.closed:
            self._log.close()

    def tail(self, lines: int = 15) -> str:
        if not self._log.closed:
            self._log.flush()
        try:
            with self.log_path.open('r', encoding='utf-8', errors='replace') as f:
                return ''.join(collections.deque(f, maxlen=lines))
        except OSError:
            return ''
