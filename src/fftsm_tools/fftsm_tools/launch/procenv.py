"""Environments and command lines for child processes of the stack (recorder, nodes, tests).

Network rule: every process that may load rclpy keeps DDS discovery on loopback and joins an
explicit domain. A child must also not inherit the ROS-wheels bootstrap guard
(``_ROS_WHEELS_BOOTSTRAP_COMPLETE``) from a parent, so that its own interpreter sets up its
library path.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

from fftsm_msgs_py.dds_profile import use_default_profile
from fftsm_tools.errors import ToolsError

#: Fast DDS maps domain ids to UDP ports; above 232 the ports overflow.
DOMAIN_ID_MAX = 232
_DROPPED = ('_ROS_WHEELS_BOOTSTRAP_COMPLETE', 'ROS_LOCALHOST_ONLY')


def ros_env(
    domain_id: int | None = None, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """A copy of ``base`` (default ``os.environ``) safe for a child that loads rclpy.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_DOMAIN_ID`` (``domain_id``, else
    the parent's, which must then be set), drops the bootstrap guard and the deprecated
    ``ROS_LOCALHOST_ONLY``, points Fast DDS at the shipped participant profile unless the
    user has one (:mod:`fftsm_msgs_py.dds_profile`), and makes Python output unbuffered so
    logs arrive line by line.
    """
    env = dict(os.environ if base is None else base)
    if domain_id is None:
        text = env.get('ROS_DOMAIN_ID', '')
        try:
            domain_id = int(text)
        except ValueError as err:
            raise ToolsError(
                f'ROS_DOMAIN_ID must be set to an integer for child processes, got {text!r}'
            ) from err
    if isinstance(domain_id, bool) or not 0 <= domain_id <= DOMAIN_ID_MAX:
        raise ToolsError(f'ROS domain id must be in [0, {DOMAIN_ID_MAX}], got {domain_id!r}')
    for key in _DROPPED:
        env.pop(key, None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    use_default_profile(env)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def fftsm_argv(*args: str) -> list[str]:
    """The command line that runs ``fftsm ARGS...`` with this interpreter."""
    return [sys.executable, '-m', 'fftsm_tools.cli', *args]
