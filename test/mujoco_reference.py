"""The shipped robot compiled by MuJoCo for comparisons with the plant (test_plant_mujoco.py,
benchmarks/bench_plant.py): inertias as written, a free joint on the base, RK4 at 1 ms, and no
gravity, contacts, limits, damping or armature."""

from __future__ import annotations

from typing import Any

import mujoco

COMPILER = ('<mujoco><compiler balanceinertia="false" inertiafromgeom="false" '
            'fusestatic="false" discardvisual="true"/></mujoco>')


def mujoco_model(urdf: str) -> Any:
    start = urdf.index('>', urdf.index('<robot')) + 1
    spec = mujoco.MjSpec.from_string(urdf[:start] + COMPILER + urdf[start:])
    spec.worldbody.first_body().add_freejoint()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.timestep = 1e-3
    off = mujoco.mjtDisableBit
    spec.option.disableflags |= (off.mjDSBL_CONTACT | off.mjDSBL_LIMIT | off.mjDSBL_DAMPER
                                 | off.mjDSBL_SPRING)
    for joint in spec.joints:
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.damping = [0.0, 0.0, 0.0]
        joint.armature = 0.0
        joint.frictionloss = 0.0
    return spec.compile()
