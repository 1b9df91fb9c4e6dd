"""The plant against an engine nobody here wrote: MuJoCo's RK4 step on the same robot.

The shipped URDF is compiled by MuJoCo with its inertias as written (``balanceinertia``,
``inertiafromgeom`` and ``fusestatic`` off), a free joint on the base, and no gravity,
contacts, limits, damping or armature. Conventions mapped here: MuJoCo's free joint takes the
linear velocity in the world frame and the angular velocity in the body frame, its quaternion
is w-first; Pinocchio's free flyer takes both in the body frame, quaternion w-last.
"""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_sim.description import load_urdf
from fftsm_sim.plant import FreeFloatingPlant

mujoco = pytest.importorskip('mujoco')
from mujoco_reference import mujoco_model  # noqa: E402


@pytest.mark.parametrize('seed', [0, 1])
def test_the_plant_step_equals_mujocos_rk4_step_over_one_second(seed: int) -> None:
    urdf = load_urdf()
    model = mujoco_model(urdf)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    q0, qdot0 = rng.uniform(-1.0, 1.0, 7), rng.uniform(-0.5, 0.5, 7)
    twist = rng.uniform(-0.2, 0.2, 6)  # a moving base: [v (m/s), w (rad/s)] in the body frame
    plant = FreeFloatingPlant(urdf)
    plant.reset(q0, qdot0, twist)
    qadr = [model.joint(name).qposadr[0] for name in JOINT_NAMES]
    dadr = [model.joint(name).dofadr[0] for name in JOINT_NAMES]
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0  # w-first identity
    data.qpos[qadr], data.qvel[dadr] = q0, qdot0
    data.qvel[0:3] = twist[:3]  # the world frame is the body frame at the identity pose
    data.qvel[3:6] = twist[3:]
    worst = 0.0
    for k in range(1000):
        tau = 50.0 * np.sin(2 * np.pi * 1.3 * k * 1e-3 + np.arange(7))  # N*m
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[dadr] = tau
        mujoco.mj_step(model, data)
        plant.step(tau, np.zeros(7), 1e-3)
        worst = max(worst, float(np.abs(data.qpos[qadr] - plant.q).max()))
    assert worst <= 1e-9, worst
    np.testing.assert_allclose(data.qvel[dadr], plant.qdot, rtol=0, atol=1e-9)
    x = plant.configuration
    np.testing.assert_allclose(data.qpos[:3], x[:3], rtol=0, atol=1e-9)  # base position (m)
    w, *xyz = data.qpos[3:7]
    np.testing.assert_allclose([*xyz, w], x[3:7], rtol=0, atol=1e-9)  # base attitude
    assert np.abs(plant.q - q0).max() > 0.05  # the arm did move
