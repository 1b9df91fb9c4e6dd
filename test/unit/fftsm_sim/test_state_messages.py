"""The messages of one published state (StateMessages) of a real SimCore, read back (no ROS).

Each message's bytes are decoded with the contract's readers and checked against the core's state
read directly: which topics go out, in which order, at which steps, with what.
"""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import JointStateReader, OdometryWriter, clock_from_bytes
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.scenario_files import read_scenario
from fftsm_sim.core import SimCore
from fftsm_sim.node_params import read_setup
from fftsm_sim.params import SIM_SPECS
from fftsm_sim.state_messages import StateMessages

DEFAULTS = {spec.name: spec.default for spec in SIM_SPECS}


def _core(tmp_path: Path | None = None, plant: dict[str, Any] | None = None) -> SimCore:
    """paper_case1's core; with ``plant``, its plant section updated (a scenario file of its
    own in ``tmp_path``)."""
    values = dict(DEFAULTS)
    if plant is not None:
        assert tmp_path is not None
        _, doc = read_scenario('paper_case1')
        doc = copy.deepcopy(doc)
        doc['plant'].update(plant)
        path = tmp_path / 'io.yaml'
        path.write_text(yaml.safe_dump(doc), encoding='utf-8')
        values['scenario'] = str(path)
    setup = read_setup(values)
    return SimCore(setup.robot.urdf, setup.config, setup.dt, setup.robot.joints)


def _states(core: SimCore) -> JointStateReader:
    return JointStateReader(core.plant.joint_names)


def test_a_lockstep_state_goes_out_after_its_clock_with_the_torque_applied() -> None:
    core = _core()
    out = StateMessages(core, lockstep=True, truth=False, odom_every=10)
    applied = np.linspace(-1.0, 1.0, 7)
    core.step(applied)
    core.step(applied)
    messages = list(out.messages(applied))
    assert [topic for topic, _ in messages] == [contract.CLOCK, contract.JOINT_STATES]
    assert clock_from_bytes(messages[0][1]) == core.time_ns == 2_000_000
    t_ns, state = _states(core).decode(messages[1][1])
    assert t_ns == core.time_ns
    np.testing.assert_array_equal(state.q, core.plant.q)
    np.testing.assert_array_equal(state.qdot, core.plant.qdot)
    assert state.effort is not None
    np.testing.assert_array_equal(state.effort, applied)


def test_odometry_goes_out_every_odom_every_steps_and_never_with_a_re_sent_state() -> None:
    core = _core()
    out = StateMessages(core, lockstep=False, truth=False, odom_every=4)
    sent: list[tuple[int, tuple[str, ...]]] = []
    for k in range(10):
        for resend in (False, True):
            sent.append((k, tuple(topic for topic, _ in out.messages(core.last_applied,
                                                                      resend))))
        core.step(np.zeros(7))
    states = (contract.JOINT_STATES,)  # (real time: no /clock)
    expected = [(k, states + ((contract.BASE_ODOM,) if k % 4 == 0 and not resend else ()))
                for k in range(10) for resend in (False, True)]
    assert sent == expected
    core.reset()
    topic, data = list(out.messages(core.last_applied))[-1]
    x, v = core.plant.configuration, core.plant.base_twist
    assert topic == contract.BASE_ODOM
    assert data == OdometryWriter().encode(0, x[:3], x[3:7], v[:3], v[3:6])


def test_a_plant_that_is_not_ideal_sends_the_measured_and_the_true_state(tmp_path: Path
                                                                        ) -> None:
    core = _core(tmp_path, {'sensor': {'position_noise': 1e-3, 'seed': 3},
                            'actuator': {'lag_s': 0.005}})
    assert not core.config.ideal_io and core.sensor is not None and core.actuator is not None
    out = StateMessages(core, lockstep=True, truth=True, odom_every=1)
    command = np.full(7, 2.0)
    for _ in range(3):
        core.step(command)
    messages = dict(out.messages(command))
    assert list(messages) == [contract.CLOCK, contract.JOINT_STATES, contract.TRUE_JOINT_STATES,
                              contract.BASE_ODOM]
    reader = _states(core)
    _, measured = reader.decode(messages[contract.JOINT_STATES])
    _, true = reader.decode(messages[contract.TRUE_JOINT_STATES])
    q, qdot = core.measured()
    np.testing.assert_array_equal(measured.q, q)
    np.testing.assert_array_equal(measured.qdot, qdot)
    assert not np.array_equal(measured.q, core.plant.q)  # (the noise)
    np.testing.assert_array_equal(true.q, core.plant.q)
    np.testing.assert_array_equal(true.qdot, core.plant.qdot)
    for state in (measured, true):  # what the joints got through the lag, not the command
        assert state.effort is not None
        np.testing.assert_array_equal(state.effort, core.last_applied)
        assert not np.array_equal(state.effort, command)


def test_a_state_that_is_not_finite_is_refused_after_its_clock_went_out() -> None:
    core = _core()
    out = StateMessages(core, lockstep=True, truth=False, odom_every=10)
    core.step(np.full(7, 1e308))  # (finite, absurd: the state it reaches is not finite)
    assert not np.isfinite(core.plant.qdot).all()
    messages = out.messages(core.last_applied)
    assert next(messages)[0] == contract.CLOCK  # made before the state is looked at
    with pytest.raises(InterfaceError, match='not finite'):
        next(messages)


def test_the_state_messages_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_sim.state_messages; '
            "print(sorted(m for m in ('rclpy',) if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
