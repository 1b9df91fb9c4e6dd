"""The default Fast DDS profiles of every fftsm process (``fastdds_loopback.xml``).

Two changes from Fast DDS's defaults, both for what a node waits for:

- Fast DDS sometimes misses the first discovery exchange between a participant that is
  already running and a newcomer, which then learns of the other only at its next periodic
  announcement: 3 s later by default. The shipped profile announces every 0.2 s
  (docs/recording.md).
- A node that ends waits for its last message to be acknowledged (the simulator's final
  status, the controller's zero command), and Fast DDS 2.14 asks its readers for that only
  at the writer's periodic heartbeat, 3 s by default: the shipped profile's writers beat every
  0.1 s (docs/performance.md).

It is used only where the user has set no profile of their own; call
:func:`use_default_profile` before rclpy creates its first context.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: The shipped profile file.
PROFILE = Path(__file__).with_name('fastdds_loopback.xml')
#: The variables that name a profile file: Fast DDS 3's, and Fast DDS 2's (Jazzy reads this one).
PROFILE_VARIABLES = ('FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE')


def use_default_profile(env: MutableMapping[str, str] | None = None) -> bool:
    """Point ``env`` (default ``os.environ``) at :data:`PROFILE` unless it names a profile
    file already; whether it did."""
    target = os.environ if env is None else env
    if any(target.get(name) for name in PROFILE_VARIABLES):
        return False
    for name in PROFILE_VARIABLES:
        target[name] = str(PROFILE)
    return True
