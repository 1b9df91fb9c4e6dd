"""A tiny publisher for the recorder tests (run as a script in a child process).

Message k (k = 0, 1, ...) at ``--rate`` Hz, starting once every ``--wait-for`` topic has a
matched subscriber (bounded wait), so a test can expect k to start at 0 with no gaps:
- /joint_states: stamp k ms, position[i] = k + 0.1 i, velocity[i] = -k, effort[i] = 0.5 i
- /effort_controller/commands: empty when k % 3 == 0, else data[i] = k + 0.25 i
- /test/extra (best effort, not in the contract): data = [k]
- /robot_description (latched): one URDF-like string
- /clock (with ``--clock``): k ms, just before the state
- /base/odom (with ``--odom-best-effort``, best effort unlike the contract): position (k, 0, 0)
Stops by itself after ``--duration`` seconds.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from fftsm_msgs_py import codecs, qos
from fftsm_msgs_py.contract import (
    BASE_ODOM,
    CLOCK,
    COMMANDS,
    JOINT_NAMES,
    JOINT_STATES,
    ROBOT_DESCRIPTION,
)

EXTRA = '/test/extra'
URDF = '<robot name="talker"/>'
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE)
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)


def joint_state(k: int) -> JointState:
    return codecs.arrays_to_joint_state(
        k * 1_000_000, JOINT_NAMES,
        [k + 0.1 * i for i in range(7)], [-float(k)] * 7, [0.5 * i for i in range(7)],
    )


def command(k: int) -> list[float]:
    return [] if k % 3 == 0 else [k + 0.25 * i for i in range(7)]


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--rate', type=float, default=100.0)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--wait-for', nargs='*', default=[])
    parser.add_argument('--clock', action='store_true')
    parser.add_argument('--odom-best-effort', action='store_true')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('support_talker')
    executor = EventsExecutor()
    executor.add_node(node)
    pubs = {
        JOINT_STATES: node.create_publisher(JointState, JOINT_STATES, DEEP),
        COMMANDS: node.create_publisher(Float64MultiArray, COMMANDS, DEEP),
        EXTRA: node.create_publisher(Float64MultiArray, EXTRA, BEST_EFFORT),
        ROBOT_DESCRIPTION: node.create_publisher(String, ROBOT_DESCRIPTION,
                                                 qos.ROBOT_DESCRIPTION_QOS),
    }
    clock = node.create_publisher(Clock, CLOCK, qos.CLOCK_QOS) if args.clock else None
    if clock is not None:
        pubs[CLOCK] = clock
    odom = (node.create_publisher(Odometry, BASE_ODOM, BEST_EFFORT)
            if args.odom_best_effort else None)
    if odom is not None:
        pubs[BASE_ODOM] = odom
    pubs[ROBOT_DESCRIPTION].publish(String(data=URDF))
    end = time.monotonic() + args.duration
    try:
        while time.monotonic() < end and not all(
            pubs[t].get_subscription_count() > 0 for t in args.wait_for
        ):
            executor.spin_once(timeout_sec=0.05)
        print('talker: publishing', flush=True)
        node.get_logger().info('talker: publishing')
        k = 0
        next_t = time.monotonic()
        while time.monotonic() < end:
            if clock is not None:
                clock.publish(Clock(clock=codecs.ns_to_stamp(k * 1_000_000)))
            pubs[JOINT_STATES].publish(joint_state(k))
            pubs[COMMANDS].publish(codecs.numpy_to_float64_array(command(k)))
            pubs[EXTRA].publish(Float64MultiArray(data=[float(k)]))
            if odom is not None:
                odom.publish(codecs.arrays_to_odometry(
                    k * 1_000_000, [float(k), 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0] * 3,
                    [0.0] * 3))
            k += 1
            next_t += 1.0 / args.rate
            executor.spin_once(timeout_sec=max(0.0, next_t - time.monotonic()))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
