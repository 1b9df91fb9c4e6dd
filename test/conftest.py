"""Test-suite set-up: every test process keeps DDS on loopback, in a domain of its own.

This runs at collection, before any test module can import rclpy, so no participant is ever
created with the default (multicast on every interface) discovery range.
"""

from __future__ import annotations

import os

# Network rule: loopback discovery only; a per-run domain so parallel runs do not talk.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if 'FFTSM_TEST_DOMAIN_ID' not in os.environ:
    os.environ['FFTSM_TEST_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ['ROS_DOMAIN_ID'] = os.environ['FFTSM_TEST_DOMAIN_ID']
# The nodes' Fast DDS profile (announcements every 0.2 s) for the test process's own nodes too.
from fftsm_msgs_py.dds_profile import use_default_profile

use_default_profile()
