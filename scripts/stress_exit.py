"""Stress the controller's exit: it is stopped with SIGINT, as ``fftsm run`` stops it, while
states, readers and other nodes keep coming.

    .venv/bin/python scripts/stress_exit.py --runs 20
    .venv/bin/python scripts/stress_exit.py --runs 20 --leave-participant

One process plays the rest of the stack: it publishes joint states at 1 kHz, reads the
controller's commands and introspection as the recorder does, and churns the DDS graph (a
node with a publisher and a subscription made and destroyed every 10 ms: each change is a
message the controller's graph listener thread reads). The controller node itself runs as
under ``fftsm run`` (``python -m fftsm_controller.controller_node``, the arm's URDF, SCHED_FIFO
50 where allowed) beside CPU-bound processes; once it has answered for a second it gets
SIGINT. If its DDS participant is still there when the process exits, the participant is
destroyed by the static destructors of ``exit()`` while the participant's threads still run:
glibc then finds its heap corrupted (``malloc_consolidate(): unaligned fastbin chunk
detected``), or a reader's virtual method is called after its destruction (docs/testing.md,
"Heap corruption at the controller's exit").

``--leave-participant`` makes the node's ``destroy_node`` rclpy's alone, which leaves the
lifecycle state machine, and with it the participant, to the garbage collector (the product
before its fix). Prints, per run, the participant threads the node left when ``main``
returned and how the process ended; exit status 1 when any run did not end with exit code 0.
Every process keeps DDS on loopback in a domain of its own
(:func:`fftsm_tools.launch.procenv.ros_env`).
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time

#: Seconds the controller answers before its SIGINT.
ANSWERING_S = 1.0
_SPIN = 'while True:\n    pass\n'


def stack() -> None:
    import numpy as np
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, String

    from fftsm_msgs_py import contract, qos
    from fftsm_msgs_py.cdr import JointStateWriter

    rclpy.init()
    node = rclpy.create_node('stress_exit_stack')
    states = node.create_publisher(JointState, contract.JOINT_STATES, qos.LATEST_STATE_QOS)
    node.create_subscription(Float64MultiArray, contract.COMMANDS, lambda _d: None,
                             qos.STREAM_QOS, raw=True)
    for name in contract.INTROSPECTION:
        kind = Float64MultiArray if name in (contract.C_HAT, contract.TIMING) else JointState
        node.create_subscription(kind, f'/{contract.CONTROLLER_NODE}{name[1:]}',
                                 lambda _d: None, qos.INTROSPECTION_QOS, raw=True)
    writer = JointStateWriter(contract.JOINT_NAMES, ('position', 'velocity'))
    q, qdot = np.zeros(contract.N_JOINTS), np.zeros(contract.N_JOINTS)
    step = 0
    while True:
        churn = rclpy.create_node(f'stress_exit_churn_{random.randrange(1 << 30)}')
        churn.create_publisher(String, '/stress_exit_churn', 10)
        churn.create_subscription(String, '/stress_exit_churn', lambda _m: None, 10)
        for _ in range(10):
            step += 1
            states.publish(writer.encode(step * 1_000_000, q, qdot))
            time.sleep(0.001)
        churn.destroy_node()


_LEAVE = """
import sys
from rclpy.node import Node
from fftsm_controller.controller_node import main
from fftsm_controller.managed_node import ManagedNode
ManagedNode.destroy_node = Node.destroy_node  # (rclpy's alone: the product before its fix)
sys.exit(main(sys.argv[1:]))
"""
_PARTICIPANT_LEFT = """
import atexit
from pathlib import Path

def participant_left():
    tasks = Path('/proc/self/task').iterdir()
    names = (Path(f'/proc/self/task/{t.name}/comm').read_text().strip() for t in tasks)
    left = [n for n in names if n.startswith('dds.') and n != 'dds.shm.wdog']
    print(f'participant threads left: {len(left)}', flush=True)

atexit.register(participant_left)
"""


def controller_argv(leave_participant: bool) -> list[str]:
    from fftsm_sim.description import URDF_PATH

    ros_args = ['--ros-args', '-p', 'scenario:=paper_case1', '-p', f'urdf_path:={URDF_PATH}',
                '-p', 'thread_priority:=50']
    if leave_participant:
        return [sys.executable, '-c', _PARTICIPANT_LEFT + _LEAVE, *ros_args]
    run = 'import runpy; runpy.run_module("fftsm_controller.controller_node", run_name="__main__")'
    return [sys.executable, '-c', _PARTICIPANT_LEFT + run, *ros_args]


def run_once(leave_participant: bool, domain_id: int, hogs: int) -> tuple[bool, str]:
    from fftsm_tools.launch.procenv import ros_env

    env = ros_env(domain_id)
    me = [sys.executable, os.path.abspath(__file__)]
    stack_proc = subprocess.Popen([*me, '--role', 'stack'], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    spinners = [subprocess.Popen([sys.executable, '-c', _SPIN]) for _ in range(hogs)]
    try:
        controller = subprocess.Popen(controller_argv(leave_participant), env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True)
        assert controller.stdout is not None
        lines: list[str] = []
        for line in controller.stdout:  # (until it answers its first state)
            lines.append(line)
            if stack_proc.poll() is not None:
                raise RuntimeError(f'the stack process ended (exit {stack_proc.returncode})')
            if 'first state' in line:
                time.sleep(ANSWERING_S)
                controller.send_signal(signal.SIGINT)
                break
        rest, _ = controller.communicate(timeout=120)
        lines += rest.splitlines(keepends=True)
    finally:
        for proc in (stack_proc, *spinners):
            proc.kill()
            proc.wait()
    left = next((line.strip() for line in lines if 'threads left' in line),
                'did not reach the end of the interpreter')
    if controller.returncode == 0:
        return True, f'{left}; exit 0'
    how = (f'killed by {signal.Signals(-controller.returncode).name}'
           if controller.returncode < 0 else f'exit {controller.returncode}')
    last = [line.strip() for line in lines if line.strip()]
    return False, f'{left}; {how}: {last[-1] if last else "(no output)"}'


def main(argv: list[str] | None = None) -> int:
    from fftsm_msgs_py.domain_lease import lease_domain_id, release

    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--leave-participant', action='store_true',
                        help="rclpy's destroy_node alone (the product before its fix)")
    parser.add_argument('--runs', type=int, default=20, help='controller exits (default 20)')
    parser.add_argument('--hogs', type=int, default=2,
                        help='CPU-bound processes beside them (default 2: a loaded machine)')
    parser.add_argument('--role', choices=('stack',), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == 'stack':
        stack()
        return 0
    if args.runs < 1 or args.hogs < 0:
        parser.error('--runs must be >= 1 and --hogs >= 0')
    failed = 0
    what = 'participant left' if args.leave_participant else "the product's destroy_node"
    for run in range(args.runs):
        domain = lease_domain_id()  # (one no other fftsm process here holds)
        try:
            ok, how = run_once(args.leave_participant, domain, args.hogs)
        finally:
            release(domain)
        failed += not ok
        print(f'run {run + 1}/{args.runs} ({what}): {how}', flush=True)
    print(f'{failed} of {args.runs} exits failed', flush=True)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
