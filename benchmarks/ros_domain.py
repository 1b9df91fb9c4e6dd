"""The network rule for the benchmarks (docs/testing.md, "A domain of its own"): DDS on
loopback, in a ROS domain no other fftsm process holds.

A domain id from the process id (``100 + pid % 50`` and the like, as the benchmarks had) can be
another process's: a test's leased one (ids 1-101), or a second benchmark's; and ids above 101
put Fast DDS's ports in Linux's ephemeral range. Each benchmark calls :func:`keep_dds_local`
before rclpy starts; the children it starts inherit the domain.
"""

from __future__ import annotations

import os

from fftsm_msgs_py.domain_lease import lease_domain_id


def keep_dds_local() -> int:
    """Loopback discovery, and a leased domain id unless ``ROS_DOMAIN_ID`` is set (a shell of
    ``scripts/ros_env.sh`` holds one already): the id."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if not os.environ.get('ROS_DOMAIN_ID'):
        os.environ['ROS_DOMAIN_ID'] = str(lease_domain_id())
    return int(os.environ['ROS_DOMAIN_ID'])
