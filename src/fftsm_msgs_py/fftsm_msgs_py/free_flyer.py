"""The robot description as a free-floating Pinocchio model: the one builder of the plant
(``fftsm_sim.plant_model``) and of the nominal model (``fftsm_controller.nominal``).

A free-flyer root joint carries the URDF's root link, gravity is zero, and the moving joints
must be exactly the controlled ones, each with one degree of freedom (docs/robots.md).
Pinocchio is imported when a model is built, so the contract package imports without it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.errors import InterfaceError

if TYPE_CHECKING:
    import pinocchio as pin


def free_flyer_model(urdf: object, what: str = 'the robot description') -> pin.Model:
    """Parse ``urdf`` (XML text) under a free-flyer root, with zero gravity. ``what`` names the
    description in the messages.

    Raises:
        InterfaceError: not text, or not a URDF Pinocchio can parse.
    """
    import pinocchio as pin  # (here: the contract package imports without it)

    if not isinstance(urdf, str):
        raise InterfaceError(f'urdf must be the XML text of a URDF, got {type(urdf).__name__}')
    try:
        model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    except (ValueError, RuntimeError) as err:
        raise InterfaceError(f'cannot parse {what} ({err}); it starts {urdf[:80]!r}') from err
    model.gravity = pin.Motion.Zero()
    return model


def arm_mismatch(model: pin.Model, joint_names: Sequence[str]) -> tuple[list[str], list[str]]:
    """The joints of ``joint_names`` that a free-flyer-rooted ``model`` lacks, and the moving
    joints it has beyond them (each caller words the refusal for its users).

    Raises:
        InterfaceError: the root is not a free flyer, or a named joint is not one-DoF.
    """
    if model.njoints < 2 or model.joints[1].shortname() != 'JointModelFreeFlyer':
        root = model.joints[1].shortname() if model.njoints > 1 else None
        raise InterfaceError(f'the model root must be a free-flyer joint, got {root!r}')
    arm = list(model.names)[2:]  # 0 is the universe, 1 the free-flyer root
    missing = [name for name in joint_names if name not in arm]
    extra = [name for name in arm if name not in joint_names]
    for name in joint_names:
        if name in arm:
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise InterfaceError(f'joint {name!r} must have one DoF, got '
                                     f'{joint.shortname()!r}')
    return missing, extra


def joint_index(indices: Sequence[int]) -> slice | NDArray[np.intp]:
    """The arm joints' entries of a configuration or velocity vector, from their ``idx_q`` or
    ``idx_v``: a slice when they are consecutive and increasing (a chain in tree order, the
    cheap case of every step), else an index array."""
    if all(b == a + 1 for a, b in zip(indices, indices[1:], strict=False)):
        return slice(indices[0], indices[0] + len(indices))
    return np.asarray(indices, dtype=np.intp)
