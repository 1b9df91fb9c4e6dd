"""The true plant's Pinocchio model: the robot description under a free-flyer root joint with
zero gravity, its joints checked against the controlled ones, then the parametric
uncertainty (:mod:`fftsm_sim.uncertainty`) and the actuators' armature
(:mod:`fftsm_sim.actuation`) applied (docs/plant.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import pinocchio as pin

from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.free_flyer import arm_mismatch, free_flyer_model
from fftsm_sim.errors import SimError
from fftsm_sim.uncertainty import Uncertainty


def build_free_floating_model(urdf: str, joint_names: Sequence[str] = JOINT_NAMES) -> pin.Model:
    """Parse ``urdf`` (XML text) under a free-flyer root joint, with zero gravity.

    Raises:
        SimError: if the URDF does not parse, or its moving joints are not exactly
            ``joint_names`` (each one-DoF).
    """
    try:
        model = free_flyer_model(urdf, 'the URDF')
        missing, extra = arm_mismatch(model, joint_names)
    except InterfaceError as err:
        raise SimError(str(err)) from err
    if missing or extra:
        raise SimError(
            f'the URDF joints must be exactly {list(joint_names)!r}: '
            f'missing {missing!r}, unexpected {extra!r}'
        )
    return model


def plant_model(urdf: str, uncertainty: Uncertainty | None, joint_names: Sequence[str],
                armature: Sequence[float] | None) -> pin.Model:
    """The model of the plant: :func:`build_free_floating_model` of ``urdf``, with
    ``uncertainty`` applied (``None``: the URDF robot) and the joints' ``armature`` (kg*m^2,
    one a joint of ``joint_names``; ``None``: the URDF's, zero) added.

    Raises:
        SimError: on a bad URDF, or an armature of the wrong length.
    """
    nominal = build_free_floating_model(urdf, joint_names)
    model = nominal if uncertainty is None else uncertainty.apply(nominal, joint_names)
    if armature is not None:
        from fftsm_sim.actuation import with_armature

        if len(armature) != len(joint_names):
            raise SimError(f'armature: {len(armature)} values for the '
                           f'{len(joint_names)} joints')
        model = with_armature(model, armature, [
            model.joints[model.getJointId(j)].idx_v for j in joint_names])
    return model
