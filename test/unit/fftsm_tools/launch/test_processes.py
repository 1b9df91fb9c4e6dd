"""Child processes of the stack (fftsm_tools.launch.processes): a stop gives the process its
own grace per signal, so a recorder that takes long to close its bag is not cut short."""

from __future__ import annotations

import sys
from pathlib import Path

from fftsm_tools.launch.processes import RECORDER_GRACE_S, ChildProcess

#: Ends with status 0 one second after SIGINT (as a recorder closing its bag), and says when
#: it is ready.
SLOW_TO_STOP = """
import signal, sys, time
def on_int(*_):
    time.sleep(1.0)
    sys.exit(0)
signal.signal(signal.SIGINT, on_int)
print('ready', flush=True)
while True:
    time.sleep(0.05)
"""


def _started(tmp_path: Path, grace: float) -> ChildProcess:
    child = ChildProcess('slow', [sys.executable, '-c', SLOW_TO_STOP], tmp_path / 'slow.log',
                         grace=grace)
    for _ in range(600):
        if 'ready' in child.tail():
            return child
        child.wait(0.05)
    raise AssertionError('the child did not start: ' + child.tail())


def test_a_process_given_its_time_ends_on_sigint_with_its_own_status(tmp_path: Path) -> None:
    assert _started(tmp_path, grace=10.0).stop() == 0


def test_a_process_that_overruns_its_grace_gets_sigterm(tmp_path: Path) -> None:
    child = _started(tmp_path, grace=0.2)
    assert child.stop() == -15  # SIGTERM during the second it takes


def test_the_recorder_is_given_longer_than_the_nodes(tmp_path: Path) -> None:
    node = ChildProcess('node', [sys.executable, '-c', 'pass'], tmp_path / 'node.log')
    assert node.grace == 5.0 < RECORDER_GRACE_S
    assert node.wait(60.0) == 0 and node.stop() == 0  # (ended by itself: stop sends nothing)


#: A child behind a start gate: passes it (or not), then says which.
BEHIND_GATE = """
from fftsm_msgs_py.runtime import pass_start_gate
print('through' if pass_start_gate() else 'sent home', flush=True)
"""


def test_children_behind_a_gate_wait_until_it_opens_and_each_goes_through_once(
        tmp_path: Path) -> None:
    from fftsm_tools.launch.processes import StartGate

    gate = StartGate()
    children = [ChildProcess(f'c{k}', [sys.executable, '-c', BEHIND_GATE],
                             tmp_path / f'c{k}.log', domain_id=1, gate=gate) for k in range(3)]
    assert gate.behind == 3
    assert all(c.wait(0.5) is None for c in children)  # (held: none has ended)
    gate.open()
    assert [c.wait(60) for c in children] == [0, 0, 0]
    assert [c.tail().strip() for c in children] == ['through'] * 3
    gate.give_up()  # (a gate that has opened stays open)
    assert gate.state == 'open'


def test_children_behind_a_gate_given_up_end_without_going_through(tmp_path: Path) -> None:
    from fftsm_tools.launch.processes import StartGate

    gate = StartGate()
    child = ChildProcess('c', [sys.executable, '-c', BEHIND_GATE], tmp_path / 'c.log',
                         domain_id=1, gate=gate)
    gate.give_up()
    assert child.wait(60) == 0
    assert child.tail().strip() == 'sent home'


def test_a_start_given_up_leaves_no_process_and_no_file_of_the_run(tmp_path: Path) -> None:
    """prestart's recorder, controller and simulator, abandoned before the gate opened (bad
    input, Ctrl-C): all end at once, and the run directory is gone. The recorder runs below
    the nodes (its nice value, read back from the kernel), in lockstep as in real time."""
    import os

    from fftsm_tools.launch.stack import RECORDER_NICE, abandon, prestart

    out = tmp_path / 'run'
    started = prestart('lockstep', out, 1, record=True)
    assert [c.name for c in started.children] == ['recorder', 'controller', 'sim']
    assert all(c.returncode is None for c in started.children)
    own = os.getpriority(os.PRIO_PROCESS, 0)  # (the nodes keep the launcher's)
    nice = {c.name: os.getpriority(os.PRIO_PROCESS, c.proc.pid) for c in started.children}
    assert nice == {'recorder': max(RECORDER_NICE, own), 'controller': own, 'sim': own}
    abandon(started)
    assert all(c.returncode is not None for c in started.children)
    assert not out.exists()
    out.mkdir()  # a directory of the user's own, empty: kept (only its logs/ goes)
    abandon(prestart('realtime', out, 1, record=False))
    assert out.is_dir() and list(out.iterdir()) == []


def test_a_launcher_that_runs_nice_starts_its_recorder_no_less_nice(tmp_path: Path) -> None:
    """At nice 15 (above RECORDER_NICE), without the capability to lower a nice value, the
    launcher gives the recorder its own 15 instead of failing with PermissionError."""
    import os
    import subprocess

    script = ('import os, sys\n'
              'from pathlib import Path\n'
              'from fftsm_tools.launch.stack import abandon, prestart\n'
              'started = prestart("realtime", Path(sys.argv[1]), 1, record=True)\n'
              'print(os.getpriority(os.PRIO_PROCESS, started.children[0].proc.pid))\n'
              'abandon(started)\n')
    drop = (['setpriv', '--bounding-set=-sys_nice', '--inh-caps=-sys_nice']
            if os.geteuid() == 0 else [])
    done = subprocess.run(['nice', '-n', '15', *drop, sys.executable, '-c', script,
                           str(tmp_path / 'run')], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [str(max(15, os.getpriority(os.PRIO_PROCESS, 0)))]
