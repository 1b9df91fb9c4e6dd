"""How a parameter value is written in the generated ROS parameter YAMLs and docs tables
(``config/controller.yaml``, ``config/sim.yaml``, ``docs/*parameters.md``)."""

from __future__ import annotations

from typing import Any


def yaml_value(value: Any) -> str:
    """``value`` as YAML text: booleans ``true``/``false``, strings quoted, integers as
    integers, every other number as a float (so ``1.0`` stays a double parameter), lists
    element-wise."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list | tuple):
        return '[' + ', '.join(yaml_value(v) for v in value) + ']'
    if isinstance(value, int):
        return repr(value)
    return repr(float(value))
