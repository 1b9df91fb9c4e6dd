"""The reference robot description shipped with fftsm_sim (docs/design.md, "The reference robot").

The URDF is package data here and is also installed to ``share/fftsm_sim/urdf/`` for
``robot_description`` consumers.
"""

from __future__ import annotations

from pathlib import Path

#: Path of the reference URDF (a 7-DOF arm; the free-flyer root is added by the loader).
URDF_PATH: Path = Path(__file__).resolve().with_name('fftsm_arm.urdf')


def urdf_path() -> Path:
    """Return the path of the reference URDF file."""
    return URDF_PATH


def load_urdf() -> str:
    """Return the reference URDF as an XML string (the ``robot_description`` text)."""
    return URDF_PATH.read_text(encoding='utf-8')
