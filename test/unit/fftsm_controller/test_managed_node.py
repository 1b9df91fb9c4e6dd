"""The rclpy side of the managed lifecycle (ManagedNode), in process: a node whose transition
work is scripted, driven through rclpy's own transitions, checked against what
ControllerLifecycle decides for the same steps."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from ros_helpers import ros_context

from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.lifecycle import ControllerLifecycle, Phase
from fftsm_controller.managed_node import ManagedNode

pytestmark = pytest.mark.ros

SUCCESS, FAILURE, ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                           TransitionCallbackReturn.ERROR)


class Log:
    """What the node logs, by severity."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, line: str, **_: Any) -> None:
        self.lines.append(('info', line))

    def warning(self, line: str, **_: Any) -> None:
        self.lines.append(('warning', line))

    def error(self, line: str, **_: Any) -> None:
        self.lines.append(('error', line))


class Scripted(ManagedNode):
    """Each transition's work records itself and does what ``script`` says (an exception to
    raise, or nothing)."""

    def __init__(self, context: Any, autostart: bool = False) -> None:
        super().__init__('managed_probe', context=context)
        self._lifecycle = ControllerLifecycle(autostart)
        self.script: dict[str, Exception] = {}
        self.done: list[str] = []
        self.log = Log()

    def get_logger(self) -> Any:
        return self.log

    # (what a subclass reaches, for the test)
    @property
    def lifecycle(self) -> ControllerLifecycle:
        return self._lifecycle

    def guard(self, callback: Any) -> Any:
        return self._guarded(callback)

    def autostart(self) -> str:
        return self._autostart()

    def _work(self, name: str) -> None:
        self.done.append(name)
        if name in self.script:
            raise self.script.pop(name)

    def _configure(self) -> None:
        self._work('configure')
        self._refusal = ''

    def _activate(self) -> None:
        self._work('activate')

    def _deactivate(self) -> None:
        self._work('deactivate')

    def _release(self, inputs: bool = False) -> None:
        self._work('release (inputs)' if inputs else 'release')

    def _send_zero(self) -> None:
        self._work('zero')


@pytest.fixture
def node() -> Iterator[Scripted]:
    with ros_context() as context:
        n = Scripted(context)
        try:
            yield n
        finally:
            n.destroy_node()


def test_each_transition_does_its_work_and_leaving_active_sends_one_zero_first(
        node: Scripted) -> None:
    twin = ControllerLifecycle(autostart=False)
    for trigger, name in ((node.trigger_configure, 'configure'),
                          (node.trigger_activate, 'activate'),
                          (node.trigger_deactivate, 'deactivate'),
                          (node.trigger_cleanup, 'cleanup'),
                          (node.trigger_shutdown, 'shutdown')):
        node.done.clear()
        assert trigger() == SUCCESS
        due = twin.begin(name)
        twin.finish(name)
        work = {'cleanup': 'release', 'shutdown': 'release (inputs)'}.get(name, name)
        assert node.done == (['zero', work] if due else [work]), name
        assert node.lifecycle.phase is twin.phase
        assert node.log.lines[-1] == ('info', f'{name}: {twin.phase.value}')


def test_a_refused_configure_keeps_its_reason_and_releases_what_it_made(
        node: Scripted) -> None:
    node.script['configure'] = FftsmControllerError('no robot description yet')
    assert node.trigger_configure() == FAILURE
    assert node.done == ['configure', 'release']
    assert node.lifecycle.phase is Phase.UNCONFIGURED
    assert node.refusal == 'no robot description yet'
    assert node.log.lines == [('error', 'configure refused, still unconfigured: no robot '
                                        'description yet')]
    assert node.trigger_configure() == SUCCESS and node.refusal == ''


def test_a_defect_in_a_transition_ends_unconfigured_after_one_zero_command(
        node: Scripted) -> None:
    assert node.trigger_configure() == SUCCESS and node.trigger_activate() == SUCCESS
    node.done.clear()
    node.script['deactivate'] = RuntimeError('a defect')
    assert node.trigger_deactivate() == ERROR
    assert node.done == ['zero', 'deactivate', 'zero', 'release']  # (its own, then error's)
    assert node.lifecycle.phase is Phase.UNCONFIGURED and node.lifecycle.error == ''
    assert node.log.lines[-2:] == [
        ('error', 'deactivate failed (RuntimeError: a defect): to error processing'),
        ('error', 'error processing after deactivate failed (RuntimeError: a defect): model '
                  'and law released, unconfigured (configure to start again)')]


def test_an_error_in_a_guarded_callback_leaves_through_the_transition_that_reports_it(
        node: Scripted) -> None:
    assert node.trigger_configure() == SUCCESS and node.trigger_activate() == SUCCESS
    node.done.clear()

    def on_message(data: bytes) -> None:
        raise ValueError(f'cannot read {data!r}')

    node.guard(on_message)(b'x')
    # Active: reported by deactivate (answering ERROR): one zero command, everything released.
    assert node.done == ['zero', 'release'] and node.lifecycle.phase is Phase.UNCONFIGURED
    assert ('error', "an error in on_message (ValueError: cannot read b'x'): to error "
                     'processing') in node.log.lines
    node.guard(on_message)(b'y')  # unconfigured: reported by configure, nothing to zero
    assert node.done == ['zero', 'release', 'release']


def test_autostart_configures_and_activates_and_says_why_it_could_not() -> None:
    with ros_context() as context:
        node = Scripted(context, autostart=True)
        try:
            node.script['configure'] = FftsmControllerError('robot description rejected: x')
            assert node.lifecycle.autostart(True)
            assert node.autostart() == 'robot description rejected: x'
            assert not [line for level, line in node.log.lines if level == 'error']  # (quiet)
            assert node.autostart() == '' and node.lifecycle.phase is Phase.ACTIVE
            assert not node.lifecycle.autostart(True)  # (once)
        finally:
            node.destroy_node()


_RUN_AND_EXIT = """
import gc
import sys
from pathlib import Path
from rclpy.task import Future
from std_msgs.msg import String
from fftsm_controller.lifecycle import ControllerLifecycle
from fftsm_controller.managed_node import ManagedNode
from fftsm_msgs_py.runtime import run_node

class Managed(ManagedNode):
    def __init__(self):
        super().__init__('exit_probe')
        self._lifecycle = ControllerLifecycle(False)
        self.create_subscription(String, '/exit_probe', self.heard, 10)
        self.done, self.ticks = Future(), 0
        self.create_timer(0.02, self.tick)
        gc.freeze()  # (what the controller's configure does: its objects out of the GC's reach)

    def heard(self, msg):
        pass

    def tick(self):
        self.ticks += 1
        if self.ticks == 5:
            self.done.set_result(0)

code = run_node(Managed, [], 'exit_probe')
tasks = Path('/proc/self/task').iterdir()
names = (Path(f'/proc/self/task/{t.name}/comm').read_text().strip() for t in tasks)
print(sorted(n for n in names if n.startswith('dds.') and n != 'dds.shm.wdog'))
sys.exit(code)
"""


def test_a_managed_node_leaves_no_dds_participant_behind_when_run_node_returns() -> None:
    """The controller's exit: once ``run_node`` returns, the node's DDS participant and its
    threads are gone (only Fast DDS's process-wide shared-memory watchdog is left). rclpy's
    LifecycleNode alone left the participant to the garbage collector, which never came for
    the controller's frozen objects: its threads still received while the process exited
    and glibc found its heap corrupted now and again (docs/testing.md)."""
    import subprocess
    import sys

    from fftsm_tools.launch.procenv import ros_env

    done = subprocess.run([sys.executable, '-c', _RUN_AND_EXIT], env=ros_env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == '[]', done.stdout + done.stderr
