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
