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


class ChildProcess:
    """One child process with its output in ``log_path``; :meth:`stop` gives it ``grace``
    seconds per signal."""

    def __init__(self, name: str, argv: Sequence[str], log_path: Path,
                 domain_id: int | None = None, env: Mapping[str, str] | None = None,
                 grace: float = 5.0) -> None:
        self.name = name
        self.grace = grace
        self.argv = list(argv)
        self.log_path = log_path
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = log_path.open('wb')
        same = self.argv[0] == sys.executable  # (then no second start: procenv.ros_env)
        self.proc = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL,
                                     env=ros_env(domain_id, env, same_interpreter=same),
                                     preexec_fn=_detach_and_die_with_parent)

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
        """SIGKILL now (fault injection)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def tail(self, lines: int = 15) -> str:
        if not self._log.closed:
            self._log.flush()
        try:
            with self.log_path.open('r', encoding='utf-8', errors='replace') as f:
                return ''.join(collections.deque(f, maxlen=lines))
        except OSError:
            return ''
