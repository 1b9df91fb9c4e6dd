"""How every fftsm node runs: init, EventsExecutor spun with a finite timeout, clean shutdown.

In rclpy 7.1.6 ``spin()`` and ``spin_once()`` without a timeout hang at 100 % CPU and ignore
signals, so the executor is always spun in short slices; SIGINT/SIGTERM end the loop through
``KeyboardInterrupt``/``ExternalShutdownException`` and the process exits 0.
"""

from __future__ import annotations

import faulthandler
import gc
import os
import sys
import threading
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fftsm_msgs_py.errors import InterfaceError

if TYPE_CHECKING:
    from rclpy.node import Node

#: Longest blocking slice of the executor (s): bounds the reaction time to a signal.
SPIN_SLICE_S = 0.1
#: The exit code of a node that refused its configuration (after one line on stderr).
REFUSED_EXIT = 2


def parse_cpu_list(spec: object) -> frozenset[int]:
    """A CPU list in taskset/cpuset syntax (``'1'``, ``'0,2'``, ``'2-3'``, or an int, which is
    what ``-p cpu_affinity:=1`` gives) -> CPU numbers; ``''`` -> the empty set (no pinning).
    Raises InterfaceError naming the bad part (any other value: that it is not a CPU list)."""
    if isinstance(spec, bool) or not isinstance(spec, (int, str)):
        raise InterfaceError(f'cpu_affinity must be a CPU list such as "1" or "0,2", got '
                             f'{spec!r}')
    text = str(spec)
    if not text.strip():
        return frozenset()
    cpus: set[int] = set()
    for part in (p.strip() for p in text.split(',')):
        low, sep, high = part.partition('-')
        try:
            first, last = int(low), int(high if sep else low)
        except ValueError as err:
            raise InterfaceError(f'cpu_affinity {text!r}: {part!r} is not a CPU number or '
                                 'range (expected e.g. "1", "0,2" or "2-3")') from err
        if first < 0 or last < first:
            raise InterfaceError(f'cpu_affinity {text!r}: {part!r} is not a valid range')
        cpus.update(range(first, last + 1))
    return frozenset(cpus)


def pin_process(spec: int | str) -> frozenset[int]:
    """Pin every thread of this process (the DDS threads included: they exist once a node
    does) and the threads it starts later to the CPUs of ``spec`` (:func:`parse_cpu_list`);
    ``''`` changes nothing. The pinned set, or the empty set when nothing changed.

    Two busy nodes on a 2-core machine preempt each other's threads thousands of times a
    second; one core each keeps a node's main and DDS threads together (docs/performance.md).
    """
    cpus = parse_cpu_list(spec)
    if not cpus:
        return cpus
    allowed = os.sched_getaffinity(0)
    if not cpus <= allowed:
        raise InterfaceError(f'cpu_affinity {spec!r}: CPUs {sorted(cpus - allowed)} are not '
                             f'available to this process (it may use {sorted(allowed)})')
    for tid in _threads():
        try:
            os.sched_setaffinity(tid, cpus)
        except ProcessLookupError:  # a thread that ended meanwhile
            continue
    return cpus


def _threads() -> list[int]:
    return [int(task.name) for task in Path('/proc/self/task').iterdir()]


#: The DDS threads that stay at normal scheduling under a ``thread_priority`` (by the name
#: Fast DDS gives them): the asynchronous sender, which busy-waits while another thread of the
#: process holds what it needs, the timed events and the shared-memory watchdog.
NORMAL_DDS_THREADS = ('dds.asyn.', 'dds.ev.', 'dds.shm.wdog')


def _thread_name(tid: int) -> str:
    try:
        return Path(f'/proc/self/task/{tid}/comm').read_text().strip()
    except OSError:  # a thread that ended meanwhile
        return ''


def fifo_thread(name: str, own: bool) -> bool:
    """Whether a thread of this process runs ``SCHED_FIFO`` under a ``thread_priority``: the
    calling thread (``own``: the node's executor, and every thread it starts later) and the
    DDS reception threads (``dds.udp.*``, ``dds.shm.<port>``), which hand the states and the
    commands to the executor; not the DDS threads of :data:`NORMAL_DDS_THREADS`, nor the
    threads that libraries started at import.

    Why not every thread: with all of them FIFO at one priority and pinned to one CPU, Fast
    DDS's asynchronous sender spun, waiting on a thread that it kept off the CPU: a FIFO
    thread runs until it blocks, and one at the same priority never preempts it. The node
    then stood still at start-up in about one launch of four (docs/performance.md, "SCHED_FIFO
    and the DDS threads").
    """
    if own:
        return True
    if name.startswith(NORMAL_DDS_THREADS):
        return False
    return name.startswith('dds.udp.') or name.startswith('dds.shm.')


def set_thread_priority(priority: int) -> str:
    """Run the threads of :func:`fifo_thread` (the calling thread, the threads it starts
    later, the DDS reception threads) under ``SCHED_FIFO`` at ``priority`` (1-99), as
    ros2_control's ``thread_priority`` does for its loop; 0 changes nothing.

    A system that does not allow it (no CAP_SYS_NICE, no rtprio limit) is not an error: the
    reason comes back as a warning for the log, and the threads stay as they were. Returns ''
    when nothing needs saying.

    Raises:
        InterfaceError: a priority outside 0-99.
    """
    if isinstance(priority, bool) or not isinstance(priority, int) or \
            not 0 <= priority <= 99:
        raise InterfaceError(f'thread_priority must be an integer 0-99 (0: unchanged), got '
                             f'{priority!r}')
    if priority == 0:
        return ''
    param = os.sched_param(priority)
    own = threading.get_native_id()
    # (the calling thread first: the threads it starts afterwards inherit its policy)
    for tid in sorted(_threads(), key=lambda t: t != own):
        if not fifo_thread(_thread_name(tid), tid == own):
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:  # a thread that ended meanwhile
            continue
        except PermissionError as err:
            return (f'thread_priority {priority}: SCHED_FIFO is not allowed here ({err}); '
                    'running at normal priority (allow it with CAP_SYS_NICE or an rtprio '
                    'limit, see docs/performance.md)')
    return ''


#: The nice value of Fast DDS's timed-event threads (:func:`demote_event_threads`).
EVENT_THREAD_NICE = 19


def demote_event_threads(nice: int = EVENT_THREAD_NICE) -> int:
    """Run Fast DDS's timed-event threads (``dds.ev.*``) of this process at ``nice`` (raising
    a thread's nice value needs no privilege); the number of threads changed.

    A reliable writer restarts its heartbeat timer at every write, which wakes the event
    thread; at normal nice it preempts the thread that writes at once, and in a recorded
    lockstep run the controller's main thread was preempted some 27 times a step that way
    (``/proc/<pid>/task/<tid>/status``, docs/performance.md). At nice 19 the event thread runs
    when the writer waits for its next message: the heartbeats, acknowledgements and
    discovery announcements it sends are not due within microseconds. Call it when the loop
    begins, not before: while the stack starts, three processes import on the CPUs and
    discovery, which the event thread runs, would wait for them (the start took 1.5 times
    as long). In lockstep only: in real time, on a machine loaded by other work, a nice-19
    event thread that holds a writer's lock waits for a CPU, and so does the SCHED_FIFO loop
    that needs the lock (2.3 and 8.9 % missed steps beside a test run, against 0.8 and 0.9 %
    without the demotion; on a quiet machine 0.2-0.3 % against 0.35-0.6 %)."""
    changed = 0
    for tid in _threads():
        if not _thread_name(tid).startswith('dds.ev.'):
            continue
        try:
            os.setpriority(os.PRIO_PROCESS, tid, max(nice, os.getpriority(os.PRIO_PROCESS, tid)))
        except (ProcessLookupError, PermissionError):  # (ended meanwhile; not ours to change)
            continue
        changed += 1
    return changed


#: prctl(2) option that sets the calling thread's timer slack (ns); threads it starts inherit it.
_PR_SET_TIMERSLACK = 29
#: The nodes' timer slack (ns): a normal thread's sleeps may end up to 50 us late by default.
TIMER_SLACK_NS = 1


def set_timer_slack(ns: int = TIMER_SLACK_NS) -> bool:
    """Let the kernel end this thread's timed waits at most ``ns`` late (the default slack of a
    normal thread is 50 us; a SCHED_FIFO thread has none). Needs no privilege; the threads
    this one starts later inherit it, so call it before the executor exists. Whether it took
    (False where prctl is not available)."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_TIMERSLACK, ns, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def freeze_heap() -> None:
    """Collect once, then move every object alive into the collector's permanent generation
    (``gc.freeze``), at the end of a node's set-up. Python's full collections scan every
    tracked object: the imports, the Pinocchio model and rclpy leave enough of them that one
    took 28-46 ms in the middle of a real-time run, 30 or more missed periods. After the
    freeze a full collection scans only what the run itself keeps (docs/performance.md)."""
    gc.collect()
    gc.freeze()


def tune_process(node: Node, cpu_affinity: int | str, thread_priority: int) -> None:
    """A node's ``cpu_affinity`` and ``thread_priority`` parameters applied to its process
    (:func:`pin_process`, :func:`set_thread_priority`), with what came of it in ``node``'s log;
    and the timer slack of 1 ns (:func:`set_timer_slack`), which needs no privilege.

    Raises:
        InterfaceError: a malformed CPU list, unavailable CPUs or a priority outside 0-99.
    """
    cpus = pin_process(cpu_affinity)
    set_timer_slack()  # (before the executor's threads: they inherit it)
    priority_warning = set_thread_priority(thread_priority)
    if priority_warning:
        node.get_logger().warning(priority_warning)
    if cpus or (thread_priority and not priority_warning):
        node.get_logger().info(f'threads pinned to CPU(s) {sorted(cpus) or "any"}, '
                               f'SCHED_FIFO priority {thread_priority or "off"}')


def unknown_overrides(node: Node) -> list[str]:
    """The parameters given to ``node`` (``--params-file``, ``-p``) that it has not declared:
    rclpy would silently ignore them, so a misspelt gain would look set. Call it after every
    declaration."""
    overrides = getattr(node, '_parameter_overrides', {})  # rclpy keeps them by name
    return sorted(name for name in overrides if not node.has_parameter(name))


def keep_reals_real(node: Node, reals: Collection[str], real_arrays: Collection[str] = ()
                    ) -> None:
    """An integer set for a real parameter of ``node`` (``fftsm param set ... k_a 2``,
    ``ros2 param set``) is stored as the double it means, and an integer array as a double
    array, so that the parameter keeps its type (rclpy's pre-set callback)."""
    from rclpy.parameter import Parameter

    def coerce(params: list[Any]) -> list[Any]:
        out = []
        for p in params:
            if p.name in reals and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif p.name in real_arrays and p.type_ == Parameter.Type.INTEGER_ARRAY:
                p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in p.value])
            out.append(p)
        return out

    node.add_pre_set_parameters_callback(coerce)


def enable_fault_tracebacks() -> bool:
    """On a fatal signal (SIGSEGV, SIGFPE, SIGABRT, SIGBUS, SIGILL) write the Python traceback
    of every thread to stderr before the process dies (``faulthandler``). A node's stderr is
    its log under ``fftsm run``, so a node killed by heap corruption in C (glibc's ``abort``)
    or by a segfault leaves where each of its threads was, not only the signal's exit code.
    A handler already installed (``python -X faulthandler``, ``PYTHONFAULTHANDLER``, pytest)
    is kept. rclpy's ``EventsExecutor()`` installs one too, but only once it exists: a node
    that dies while it is built would leave nothing. No handler sees what happens after the
    interpreter has finalised (``exit()``'s static destructors: docs/testing.md). Whether one
    is installed now (not where stderr has no file descriptor)."""
    if faulthandler.is_enabled():
        return True
    for stream in (sys.stderr, sys.__stderr__):
        if stream is None:
            continue
        try:
            faulthandler.enable(file=stream, all_threads=True)
            return True
        except (AttributeError, RuntimeError, ValueError, OSError):  # (no stream or fd)
            continue
    return False


#: The environment variable that names the file descriptor of a launcher's start gate.
START_GATE_FD = 'FFTSM_START_GATE_FD'
#: What a start gate sends each process it lets through (anything else, or none: given up).
START_GATE_GO = b'1'


def pass_start_gate() -> bool:
    """Wait at the start gate of the launcher that started this process, if any (``fftsm run``
    starts its children behind one, so that they import while it validates the scenario and
    writes their parameter files: docs/performance.md, "What the start waits for"). True: go
    on; False: the launcher gave the start up (bad input), and the process should end quietly.
    Without :data:`START_GATE_FD` in the environment there is no gate: True at once. Call it
    after the imports, before ``rclpy.init``: nothing of ROS starts behind the gate."""
    text = os.environ.pop(START_GATE_FD, '')
    if not text:
        return True
    fd = int(text)
    try:
        return os.read(fd, 1) == START_GATE_GO
    except KeyboardInterrupt:  # (stopped while waiting: the launcher is ending)
        return False
    finally:
        os.close(fd)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             prog: str = 'node') -> int:
    """``rclpy.init``, build the node, spin until shutdown (or the node's ``done`` future
    completes), destroy, shut down. A ``ValueError`` while building (our packages' errors and
    rejected start-up parameters) is printed as one line and gives exit code 2. A signal that
    arrives while a callback publishes, or while the node is built, is a clean stop too (exit
    code 0). A fatal signal leaves every thread's Python traceback on stderr
    (:func:`enable_fault_tracebacks`)."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future

    from fftsm_msgs_py.dds_profile import use_default_profile

    enable_fault_tracebacks()
    if not pass_start_gate():
        return 0
    use_default_profile()  # before the first participant: announcements every 0.2 s
    rclpy.init(args=None if args is None else list(args))
    node = executor = None
    code = 0
    try:
        node = factory()
        executor = EventsExecutor()
        executor.add_node(node)
        done: Future = getattr(node, 'done', None) or Future()
        while rclpy.ok() and not done.done():
            try:
                executor.spin_until_future_complete(done, timeout_sec=SPIN_SLICE_S)
            except RCLError:
                # A SIGINT/SIGTERM shut the context down while a callback was publishing:
                # 'publisher's context is invalid' is the stop, not a failure.
                if rclpy.ok():
                    raise
        code = int(done.result() or 0) if done.done() else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # A SIGINT/SIGTERM shut the context down while the node was being built (each
        # parameter it declares publishes an event): the stop, not a failure. (A ROS test loop
        # saw the controller die so when the launcher stopped it at a refused start.)
        if rclpy.ok():
            raise
    except (ValueError, ParameterException) as err:
        # Our packages' errors, and rclpy's refusals of a start-up value (wrong type, value
        # outside a rule, undeclared): one line, exit code 2.
        print(f'{prog}: {err}', file=sys.stderr)
        code = REFUSED_EXIT
    finally:
        # The executor first: while it exists it holds the node's entities, and destroy_node
        # then leaves them, and the node's DDS participant, to whoever drops the executor
        # last (docs/testing.md, "Heap corruption at the controller's exit").
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        try:
            rclpy.try_shutdown()
        except RCLError:
            # rclpy's signal handler shut the context down between try_shutdown's check and
            # its call ('rcl_shutdown already called'): the stop we were asked for.
            pass
    return code
