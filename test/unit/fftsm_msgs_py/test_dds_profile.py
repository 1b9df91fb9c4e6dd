"""The shipped Fast DDS participant profile: what it changes, and that it never overrides a
user's own profile."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from fftsm_msgs_py.dds_profile import PROFILE, PROFILE_VARIABLES, use_default_profile
from fftsm_tools.launch.procenv import ros_env

NS = {'d': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_the_profile_is_the_default_participant_profile_announcing_every_0_2_s() -> None:
    root = ET.parse(PROFILE).getroot()
    (participant,) = root.findall('d:profiles/d:participant', NS)
    assert participant.get('is_default_profile') == 'true'
    period = participant.find('d:rtps/d:builtin/d:discovery_config/d:leaseAnnouncement', NS)
    assert period is not None
    seconds = int(period.findtext('d:sec', '', NS)) + int(period.findtext('d:nanosec', '',
                                                                            NS)) / 1e9
    assert seconds == 0.2
    # Nothing else: no transport, locator or QoS of the user's is touched.
    assert [e.tag.split('}')[1] for e in participant.iter()] == [
        'participant', 'rtps', 'builtin', 'discovery_config', 'leaseAnnouncement', 'sec',
        'nanosec']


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
