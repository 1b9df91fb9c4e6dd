"""The value checks of the configuration parsers of fftsm_sim (uncertainty, disturbance,
plant, robot): :class:`fftsm_msgs_py.values.ValueChecks` raising
:class:`~fftsm_sim.errors.SimError`, whose message starts with the key path of the offending
value (``plant.uncertainty.mass_scale: expected ...``) and shows the value.
"""

from __future__ import annotations

from fftsm_msgs_py.values import ValueChecks
from fftsm_sim.errors import SimError

_checks = ValueChecks(SimError)
as_mapping = _checks.as_mapping
check_keys = _checks.check_keys
as_names = _checks.as_names
as_float = _checks.as_float
as_int = _checks.as_int
as_vector = _checks.as_vector
as_scale = _checks.as_scale
