"""Test-suite set-up: every test process keeps DDS on loopback, in a domain of its own.

This runs at collection, before any test module can import rclpy, so no participant is ever
created with the default (multicast on every interface) discovery range.
"""

from __future__ import annotations

import os

from fftsm_msgs_py.domain_lease import lease_domain_id

# Network rule: loopback discovery only; a domain no other process of ours holds, so that
# parallel runs (two worktrees, a run beside the suite) do not talk. A child pytest of a test
# inherits its parent's domain.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if 'FFTSM_TEST_DOMAIN_ID' not in os.environ:
    os.environ['FFTSM_TEST_DOMAIN_ID'] = str(lease_domain_id())
os.environ['ROS_DOMAIN_ID'] = os.environ['FFTSM_TEST_DOMAIN_ID']
# The nodes' Fast DDS profile (announcements every 0.2 s) for the test process's own nodes too.
from fftsm_msgs_py.dds_profile import use_default_profile

use_default_profile()
