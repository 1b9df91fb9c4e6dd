"""Environments and command lines for child processes of the stack (recorder, nodes, tests).

Network rule: every process that may load rclpy keeps DDS discovery on loopback and joins an
explicit domain. A child must also not inherit the ROS-wheels bootstrap guard
(``_ROS_WHEELS_BOOTSTRAP_COMPLETE``) from a parent, so that its own interpreter sets up its
library path, unless it runs this very interpreter, whose library path the parent has set up
and the child inherits: then the guard saves it the bootstrap's second start (an ``execve``
of the interpreter, some 0.1 s of CPU a child while the stack starts).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

from fftsm_msgs_py.dds_profile import use_default_profile
from fftsm_tools.errors import ToolsError

#: Fast DDS maps domain ids to UDP ports; above 232 the ports overflow.
DOMAIN_ID_MAX = 232
_BOOTSTRAP_GUARD = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
_DROPPED = (_BOOTSTRAP_GUARD, 'ROS_LOCALHOST_ONLY')


def ros_env(
    domain_id: int | None = None, base: Mapping[str, str] | None = None,
    same_interpreter: bool = False,
) -> dict[str, str]:
    """A copy of ``base`` (default ``os.environ``) safe for a child that loads rclpy.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_DOMAIN_ID`` (``domain_id``, else
    the parent's, which must then be set), drops the bootstrap guard (kept when
    ``same_interpreter``: the child runs ``sys.executable``, and this process has been through
    the bootstrap with the library path ``base`` passes on) and the deprecated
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
    keep = (same_interpreter and os.environ.get(_BOOTSTRAP_GUARD) == '1'
            and env.get(_BOOTSTRAP_GUARD) == '1'
            and env.get('LD_LIBRARY_PATH') == os.environ.get('LD_LIBRARY_PATH'))
    for key in _DROPPED:
        if not (keep and key == _BOOTSTRAP_GUARD):
            env.pop(key, None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    use_default_profile(env)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def fftsm_argv(*args: str) -> list[str]:
    """The command line that runs ``fftsm ARGS...`` with this interpreter."""
    return [sys.executable, '-m', 'fftsm_tools.cli', *args]
