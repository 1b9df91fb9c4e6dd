"""The shipped Fast DDS profiles: what they change, that a node's last message is acknowledged
in time with them, and that they never override a user's own profile."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable

import pytest

from fftsm_msgs_py.dds_profile import PROFILE, PROFILE_VARIABLES, use_default_profile
from fftsm_tools.launch.procenv import ros_env

NS = {'d': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _duration_s(element: ET.Element, path: str) -> float:
    """The Fast DDS duration (``sec``, ``nanosec``) at ``path`` under ``element``, in s."""
    duration = element.find(path, NS)
    assert duration is not None, path
    return int(duration.findtext('d:sec', '', NS)) + int(duration.findtext('d:nanosec', '',
                                                                              NS)) / 1e9


def _tags(elements: Iterable[ET.Element]) -> list[str]:
    """The tags of ``elements``, without the namespace."""
    return [e.tag.split('}')[1] for e in elements]


def test_the_profile_is_the_default_participant_profile_announcing_every_0_2_s() -> None:
    root = ET.parse(PROFILE).getroot()
    (participant,) = root.findall('d:profiles/d:participant', NS)
    assert participant.get('is_default_profile') == 'true'
    assert _duration_s(participant, 'd:rtps/d:builtin/d:discovery_config/d:leaseAnnouncement') \
        == 0.2
    # Nothing else: no transport, locator or QoS of the user's is touched.
    assert _tags(participant.iter()) == [
        'participant', 'rtps', 'builtin', 'discovery_config', 'leaseAnnouncement', 'sec',
        'nanosec']


def test_the_default_writer_profile_sends_its_heartbeat_every_0_1_s_and_nothing_else() -> None:
    root = ET.parse(PROFILE).getroot()
    (writer,) = root.findall('d:profiles/d:data_writer', NS)
    assert writer.get('is_default_profile') == 'true'
    assert _duration_s(writer, 'd:times/d:heartbeatPeriod') == 0.1
    assert _tags(writer.iter()) == [
        'data_writer', 'times', 'heartbeatPeriod', 'sec', 'nanosec']
    profiles = root.find('d:profiles', NS)
    assert profiles is not None
    assert _tags(profiles) == ['participant', 'data_writer']


def test_a_users_profile_is_kept_and_an_unset_one_is_ours() -> None:
    env: dict[str, str] = {}
    assert use_default_profile(env) and all(env[v] == str(PROFILE) for v in PROFILE_VARIABLES)
    for variable in PROFILE_VARIABLES:
        mine = {variable: '/etc/my_fastdds.xml'}
        assert not use_default_profile(mine) and mine == {variable: '/etc/my_fastdds.xml'}
    child = ros_env(7, {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/my_fastdds.xml'})
    assert child['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/etc/my_fastdds.xml'
    assert 'FASTDDS_DEFAULT_PROFILES_FILE' not in child
    assert ros_env(7, {})['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(PROFILE)


_ACK_READER = """
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

rclpy.init()
node = rclpy.create_node('ack_reader')
node.create_subscription(String, 'ack_probe', lambda m: print(m.data, flush=True),
                         QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


@pytest.mark.ros
def test_a_reliable_write_is_acknowledged_within_the_waits_of_a_node_that_ends() -> None:
    # The simulator's last status and the controller's zero command wait for every reliable
    # reader's acknowledgement before the node goes on (FINAL_STATUS_WAIT_S,
    # ZERO_COMMAND_WAIT_S). Fast DDS 2.14 asks the readers for it only at the writer's
    # periodic heartbeat, every 3 s by default: the simulator waited out its 2 s after every
    # run, and a stop took 2 s longer (docs/performance.md). The profile's writers beat every
    # 0.1 s.
    import subprocess
    import sys
    import threading

    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from ros_helpers import ros_context, wait_for
    from std_msgs.msg import String

    from fftsm_controller.controller_node import ZERO_COMMAND_WAIT_S
    from fftsm_sim.sim_node import FINAL_STATUS_WAIT_S

    reader = subprocess.Popen([sys.executable, '-c', _ACK_READER], stdout=subprocess.PIPE,
                              text=True)
    out = reader.stdout
    assert out is not None
    heard: list[str] = []  # what the reader has received, line by line

    def listen() -> None:
        for line in out:
            heard.append(line.strip())

    threading.Thread(target=listen, daemon=True).start()
    try:
        with ros_context() as context:
            node = rclpy.create_node('ack_writer', context=context)
            pub = node.create_publisher(String, 'ack_probe', QoSProfile(
                depth=10, reliability=ReliabilityPolicy.RELIABLE))
            wait_for(lambda: pub.get_subscription_count() >= 1, 60.0, 'the reader to match')

            def hello() -> bool:  # (discovery done both ways: it receives)
                pub.publish(String(data='hello'))
                return 'hello' in heard

            wait_for(hello, 60.0, 'the reader to receive')
            pub.publish(String(data='last'))
            wait_for(lambda: 'last' in heard, 60.0, 'the last message')
            # Every message is delivered; the acknowledgement comes within the waits.
            wait = min(FINAL_STATUS_WAIT_S, ZERO_COMMAND_WAIT_S)
            assert pub.wait_for_all_acked(Duration(seconds=wait)), wait
            node.destroy_node()
    finally:
        reader.kill()
        reader.wait()
