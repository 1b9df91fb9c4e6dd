"""Process set-up of the nodes: CPU pinning and SCHED_FIFO (cpu_affinity, thread_priority),
a clean stop, and a traceback in the log of a node killed by a signal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.runtime import (
    fifo_thread,
    parse_cpu_list,
    pin_process,
    set_thread_priority,
)


@pytest.mark.parametrize(('spec', 'cpus'), [
    ('', set()), ('  ', set()), ('1', {1}), (1, {1}), (0, {0}), ('0,2', {0, 2}),
    ('2-3', {2, 3}), ('0, 2-4', {0, 2, 3, 4}), ('3-3', {3}),
])
def test_cpu_lists_in_taskset_syntax_parse(spec: int | str, cpus: set[int]) -> None:
    assert parse_cpu_list(spec) == cpus


@pytest.mark.parametrize(('spec', 'match'), [
    ('a', "'a' is not a CPU number"), ('1,', "'' is not a CPU number"),
    ('3-1', "'3-1' is not a valid range"), (-1, "'-1' is not a CPU number"),
    ('1-', "'1-' is not a CPU number"), (True, 'must be a CPU list'), (1.5, 'must be a CPU list'),
])
def test_bad_cpu_lists_are_refused_with_the_part_at_fault(spec: object, match: str) -> None:
    with pytest.raises(InterfaceError, match=match):
        parse_cpu_list(spec)  # type: ignore[arg-type]


def test_an_empty_list_pins_nothing_and_unavailable_cpus_are_refused() -> None:
    before = os.sched_getaffinity(0)
    assert pin_process('') == frozenset()
    assert os.sched_getaffinity(0) == before
    with pytest.raises(InterfaceError, match=r'CPUs \[4095\] are not available'):
        pin_process('4095')
    assert os.sched_getaffinity(0) == before


_PIN_SCRIPT = """
import os, sys, threading, time
from fftsm_msgs_py.runtime import pin_process
cpu = int(sys.argv[1])
stop = threading.Event()
threading.Thread(target=stop.wait).start()
print(sorted(pin_process(str(cpu))))
threading.Thread(target=stop.wait).start()
time.sleep(0.05)
tasks = os.listdir('/proc/self/task')
print(len(tasks), all(os.sched_getaffinity(int(t)) == {cpu} for t in tasks))
stop.set()
"""


def test_pinning_moves_every_thread_of_the_process_and_the_threads_it_starts_later() -> None:
    cpu = min(os.sched_getaffinity(0))
    out = subprocess.run([sys.executable, '-c', _PIN_SCRIPT, str(cpu)], capture_output=True,
                         text=True, timeout=60, check=True).stdout.split('\n')
    assert out[0] == f'[{cpu}]'
    assert out[1] == '3 True'  # the main thread, the one started before and the one after


@pytest.mark.parametrize('priority', [-1, 100, 1.5, True, '50'])
def test_thread_priorities_outside_0_to_99_are_refused(priority: object) -> None:
    with pytest.raises(InterfaceError, match='thread_priority must be an integer 0-99'):
        set_thread_priority(priority)  # type: ignore[arg-type]


def test_priority_0_leaves_the_scheduling_alone() -> None:
    before = os.sched_getscheduler(0)
    assert set_thread_priority(0) == ''
    assert os.sched_getscheduler(0) == before


_FIFO_SCRIPT = """
import os, threading, time
from fftsm_msgs_py.runtime import set_thread_priority
stop = threading.Event()
threading.Thread(target=stop.wait, name='before').start()
named = threading.Thread(target=stop.wait)
named.start()
time.sleep(0.05)
with open(f'/proc/self/task/{named.native_id}/comm', 'w') as comm:
    comm.write('dds.asyn.0.0')  # named as Fast DDS names its asynchronous sender
warning = set_thread_priority(10)
later = threading.Thread(target=stop.wait)
later.start()
time.sleep(0.05)
def fifo(tid):
    return (os.sched_getscheduler(tid) == os.SCHED_FIFO
            and os.sched_getparam(tid).sched_priority == 10)
others = [int(t) for t in os.listdir('/proc/self/task')
          if int(t) not in (threading.get_native_id(), later.native_id)]
print(fifo(threading.get_native_id()), fifo(later.native_id), any(map(fifo, others)),
      len(others))
print(warning)
stop.set()
"""


def test_a_priority_makes_the_loops_threads_fifo_or_says_why_it_cannot() -> None:
    out = subprocess.run([sys.executable, '-c', _FIFO_SCRIPT], capture_output=True, text=True,
                         timeout=60, check=True).stdout.split('\n')
    own, later, others, count = out[0].split()
    assert count == '2'  # the thread started before, and the 'DDS sender'
    if out[1]:  # not allowed on this machine: nothing changed, and the warning says so
        assert 'SCHED_FIFO is not allowed here' in out[1]
        assert (own, later, others) == ('False', 'False', 'False')
    else:  # the calling thread and the one it started later; not those that were there
        assert (own, later, others) == ('True', 'True', 'False')


@pytest.mark.parametrize('name, own, fifo', [
    ('python', True, True),  # the node's executor thread
    ('python', False, False),  # a thread a library started at import
    ('dds.udp.7001', False, True), ('dds.shm.7002', False, True),  # DDS reception
    ('dds.shm.31165', False, True),
    ('dds.asyn.0.0', False, False), ('dds.ev.0', False, False),
    ('dds.shm.wdog', False, False),
])
def test_only_the_loop_and_the_dds_reception_threads_run_fifo(name: str, own: bool,
                                                              fifo: bool) -> None:
    assert fifo_thread(name, own) is fifo


_SHUTDOWN_IN_CALLBACK = """
import sys
import rclpy
from rclpy.node import Node
from std_msgs.msg import String
from fftsm_msgs_py.runtime import run_node

class Publishing(Node):
    def __init__(self):
        super().__init__('shutdown_in_callback')
        if sys.argv[1] == 'build':  # (as the launcher's SIGINT at a refused start does)
            rclpy.shutdown()
            self.declare_parameter('p', 1.0)  # RCLError: its event's publisher is invalid
        self.pub = self.create_publisher(String, '/shutdown_test', 1)
        self.create_timer(0.05, self.tick)

    def tick(self):
        rclpy.shutdown()  # what the SIGTERM handler does, here mid-callback
        self.pub.publish(String(data='x'))  # RCLError: the publisher's context is invalid

sys.exit(run_node(Publishing, [], 'test'))
"""


@pytest.mark.ros
@pytest.mark.parametrize('when', ['build', 'callback'])
def test_a_shutdown_while_the_node_publishes_is_a_clean_exit(when: str) -> None:
    """While a callback publishes, or while the node is built and declares a parameter."""
    from fftsm_tools.launch.procenv import ros_env

    done = subprocess.run([sys.executable, '-c', _SHUTDOWN_IN_CALLBACK, when], env=ros_env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


_ABORTING_NODE = """
import os
import sys
from rclpy.node import Node
from fftsm_msgs_py.runtime import run_node

class Aborting(Node):
    def __init__(self):
        super().__init__('aborting')
        if sys.argv[1] == 'build':
            self.corrupt_heap_found()  # (as if while the model is built, before the executor)
        self.create_timer(0.05, self.corrupt_heap_found)

    def corrupt_heap_found(self):
        os.abort()  # what glibc does when it finds its heap corrupted

sys.exit(run_node(Aborting, [], 'test'))
"""


@pytest.mark.ros
@pytest.mark.parametrize('when', ['build', 'callback'])
def test_a_node_that_aborts_leaves_every_threads_traceback_in_its_log(tmp_path: Path,
                                                                      when: str) -> None:
    """A node killed by SIGABRT (glibc finding its heap corrupted) or SIGSEGV under the
    launcher: its log, which is its stderr, ends with where each thread was; from the start
    (rclpy's EventsExecutor turns faulthandler on too, but only once it exists)."""
    from fftsm_tools.launch.processes import ChildProcess

    env = {k: v for k, v in os.environ.items() if k != 'PYTHONFAULTHANDLER'}
    child = ChildProcess('aborting', [sys.executable, '-c', _ABORTING_NODE, when],
                         tmp_path / 'aborting.log', env=env)
    assert child.wait(60) == -signal.SIGABRT
    child.stop()
    text = child.log_path.read_text(encoding='utf-8', errors='replace')
    assert 'Fatal Python error: Aborted' in text, text
    assert 'Current thread' in text, text  # (all threads: the one that aborted is named)
    assert 'in corrupt_heap_found' in text and 'in run_node' in text, text


_CLI_HANDLER = """
import faulthandler
from fftsm_tools.cli import main
try:
    main(['record', '--help'])
except SystemExit:
    pass
print(faulthandler.is_enabled())
"""


def test_every_fftsm_command_installs_the_fatal_signal_handler() -> None:
    """The recorder and the launcher (``fftsm record``, ``fftsm run``) leave a traceback too."""
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONFAULTHANDLER'}
    done = subprocess.run([sys.executable, '-c', _CLI_HANDLER], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.stdout.splitlines()[-1] == 'True', done.stdout + done.stderr


def test_a_cpu_latency_request_writes_its_value_and_holds_it_while_open(tmp_path: Path) -> None:
    import struct

    from fftsm_tools.launch.cpu_latency import CpuLatencyRequest

    def held_open() -> bool:
        fds = Path('/proc/self/fd')
        return any(os.path.realpath(fds / fd) == str(device.resolve())
                   for fd in os.listdir(fds))

    device = tmp_path / 'cpu_dma_latency'
    device.write_bytes(b'')
    with CpuLatencyRequest(7, str(device)) as why_not:
        assert why_not == ''
        assert struct.unpack('i', device.read_bytes()) == (7,)
        assert held_open()  # the kernel keeps a request while its file is open
    assert not held_open()
    with CpuLatencyRequest(0, str(tmp_path / 'absent')) as why_not:
        assert 'no CPU wake-up latency request' in why_not and 'No such file' in why_not
    with pytest.raises(ValueError, match='max_us must be an integer >= 0'):
        CpuLatencyRequest(-1)


def test_the_kernel_keeps_the_request_only_while_it_is_held() -> None:
    from fftsm_tools.launch.cpu_latency import DEVICE, CpuLatencyRequest, current_limit_us

    before = current_limit_us()
    with CpuLatencyRequest(0) as why_not:
        inside = current_limit_us()
    if why_not:  # no device, or not allowed (not root): nothing changed
        assert inside == before
        return
    assert inside == 0, DEVICE
    assert current_limit_us() == before


def test_the_timer_slack_of_the_calling_thread_and_of_the_threads_it_starts_is_1_ns() -> None:
    """Read back with prctl's getter: the slack of a thread that set it, and of one that
    thread starts afterwards (which inherits it), against the untouched main thread's."""
    import ctypes
    import threading

    from fftsm_msgs_py.runtime import TIMER_SLACK_NS, set_timer_slack

    libc = ctypes.CDLL(None, use_errno=True)

    def slack() -> int:  # prctl(PR_GET_TIMERSLACK): the calling thread's
        return int(libc.prctl(30, 0, 0, 0, 0))

    # The main thread's slack, from a known value that is not the nodes' (an earlier test in
    # this process may have set it to theirs: a node started in process does).
    assert libc.prctl(29, 50_000, 0, 0, 0) == 0  # PR_SET_TIMERSLACK

    seen: dict[str, int] = {}

    def child() -> None:
        seen['child'] = slack()

    def worker() -> None:
        seen['took'] = int(set_timer_slack())
        seen['worker'] = slack()
        started = threading.Thread(target=child)
        started.start()
        started.join()

    before = slack()
    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert seen == {'took': 1, 'worker': TIMER_SLACK_NS, 'child': TIMER_SLACK_NS}
    assert slack() == before == 50_000


def test_the_real_time_means_line_names_what_is_missing_and_what_it_costs() -> None:
    from fftsm_tools.launch.rt_means import (
        MISSED_WITH_ALL,
        MISSED_WITHOUT_PRIVILEGES,
        fifo_refusal,
        means_line,
    )

    policy = os.sched_getscheduler(0)
    refusal = fifo_refusal()
    assert os.sched_getscheduler(0) == policy  # put back
    full = means_line(True, '', '')
    assert full.startswith('real-time means: SCHED_FIFO, idle CPUs polling, timer slack')
    assert 'not available' not in full and MISSED_WITH_ALL in full
    bare = means_line(True, refusal or 'not allowed: Operation not permitted',
                      'no CPU wake-up latency request')
    assert 'not available: SCHED_FIFO (' in bare and 'idle CPUs polling (no CPU' in bare
    assert f'expect {MISSED_WITHOUT_PRIVILEGES} missed steps instead of {MISSED_WITH_ALL}' in bare
    assert 'none (--no-rt-tuning' in means_line(False, '', '')


def test_only_the_dds_event_threads_are_demoted_to_nice_19() -> None:
    """Threads named as Fast DDS names its timed-event threads (``dds.ev.N``) go to nice 19,
    a thread with another DDS name and the calling thread keep theirs (read back from the
    kernel with getpriority); a nice value is never lowered (asked for 5 afterwards, the
    event thread stays at 19)."""
    import ctypes
    import threading

    from fftsm_msgs_py.runtime import EVENT_THREAD_NICE, demote_event_threads

    libc = ctypes.CDLL(None, use_errno=True)
    ready, done = threading.Barrier(3), threading.Event()
    tids: dict[str, int] = {}

    def named(name: str) -> None:
        libc.prctl(15, name.encode(), 0, 0, 0)  # PR_SET_NAME: the thread's comm
        tids[name] = threading.get_native_id()
        ready.wait()
        done.wait(30)

    threads = [threading.Thread(target=named, args=(n,)) for n in ('dds.ev.7', 'dds.shm.1234')]
    for thread in threads:
        thread.start()
    ready.wait()
    try:
        own = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        shm = os.getpriority(os.PRIO_PROCESS, tids['dds.shm.1234'])
        assert demote_event_threads() >= 1
        assert os.getpriority(os.PRIO_PROCESS, tids['dds.ev.7']) == EVENT_THREAD_NICE == 19
        assert os.getpriority(os.PRIO_PROCESS, tids['dds.shm.1234']) == shm
        assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == own
        assert demote_event_threads(nice=5) >= 1
        assert os.getpriority(os.PRIO_PROCESS, tids['dds.ev.7']) == 19
    finally:
        done.set()
        for thread in threads:
            thread.join()


def test_the_start_gate_lets_through_on_its_byte_and_sends_home_on_end_of_file(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A process started behind a gate goes on at the byte its launcher writes, gives up at an
    end of file without one, and closes the descriptor either way; the variable is dropped so
    that its own children are not held by it. Without the variable there is no gate."""
    from fftsm_msgs_py.runtime import START_GATE_FD, START_GATE_GO, pass_start_gate

    monkeypatch.delenv(START_GATE_FD, raising=False)
    assert pass_start_gate()
    for sent, through in ((START_GATE_GO, True), (b'', False), (b'x', False)):
        read, write = os.pipe()
        os.write(write, sent)
        os.close(write)
        monkeypatch.setenv(START_GATE_FD, str(read))
        assert pass_start_gate() is through
        assert START_GATE_FD not in os.environ
        with pytest.raises(OSError):
            os.fstat(read)  # (closed)
