"""The simulator node's parameters at work (fftsm_sim.node_params), without a node (no ROS).

What the values give (the scenario's robot, plant, dt and duration, or the parameters'), the
stepping protocol's timing from them, and the review of a change, each checked against the
scenario file read directly and the schema's own rules.
"""

from __future__ import annotations

import copy
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from repo_paths import DATA

from fftsm_msgs_py import contract
from fftsm_msgs_py.scenario_files import read_scenario
from fftsm_sim.errors import SimError
from fftsm_sim.node_params import apply_timing, make_protocol, read_setup, review
from fftsm_sim.params import SIM_SPECS, check_sim_value

DEFAULTS = {spec.name: spec.default for spec in SIM_SPECS}
ARM = DATA / 'robots' / 'arm6.yaml'
SHIPPED = 'package://fftsm_sim/description/fftsm_arm.urdf'


def _values(**changes: Any) -> dict[str, Any]:
    return {**DEFAULTS, **changes}


def test_the_scenario_gives_dt_and_duration_unless_the_parameters_do() -> None:
    path, doc = read_scenario('paper_case1')
    setup = read_setup(_values())
    assert setup.path == path and (setup.dt, setup.duration) == (doc['dt'], doc['duration'])
    assert setup.robot.joints == contract.JOINT_NAMES and setup.config.ideal_io
    assert read_setup(_values(dt=0.002, duration=0.0))[3:] == (0.002, 0.0)  # (0: unbounded)
    assert read_setup(_values(duration=2.5)).duration == 2.5
    assert read_setup(_values(duration=-0.5)).duration == doc['duration']


def test_a_scenario_with_its_own_robot_gives_its_joints() -> None:
    setup = read_setup(_values(scenario=str(ARM)))
    assert setup.robot.n == 6 and setup.config.q0.shape == (6,)


def test_urdf_path_gives_every_movable_joint_of_that_urdf() -> None:
    setup = read_setup(_values(urdf_path=SHIPPED))
    assert setup.robot.joints == contract.JOINT_NAMES
    assert setup.robot.source.endswith('fftsm_arm.urdf')


def test_urdf_path_beside_a_scenario_that_names_its_robot_is_refused() -> None:
    with pytest.raises(SimError, match=r"^scenario '.*arm6\.yaml': the scenario names its "
                                       r"robot \(robot\.urdf\): leave urdf_path empty, got "):
        read_setup(_values(scenario=str(ARM), urdf_path=SHIPPED))


@pytest.mark.parametrize(('drop', 'match'), [('plant', "'plant'"), ('dt', "'dt'")])
def test_a_scenario_without_its_sections_is_refused_naming_it(tmp_path: Path, drop: str,
                                                              match: str) -> None:
    _, doc = read_scenario('paper_case1')
    doc = copy.deepcopy(doc)
    del doc[drop]
    path = tmp_path / 'broken.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    with pytest.raises(SimError, match=rf"^scenario '{re.escape(str(path))}': .*{match}"):
        read_setup(_values(scenario=str(path)))
    with pytest.raises(SimError, match=r"^scenario 'no_such_case': "):
        read_setup(_values(scenario='no_such_case'))


def test_the_protocol_takes_the_timing_from_the_values_and_their_changes() -> None:
    protocol = make_protocol(6, True, _values(command_timeout=0.0125, lockstep_timeout=0.2,
                                              lockstep_retries=5, lockstep_patience=1.5))
    assert protocol.lockstep and protocol.tau.shape == (6,)
    assert (protocol.command_timeout_ns, protocol.lockstep_timeout, protocol.lockstep_retries,
            protocol.lockstep_patience) == (12_500_000, 0.2, 5, 1.5)
    apply_timing(protocol, _values(command_timeout=1e-9 * 7, lockstep_timeout=0.01,
                                   lockstep_retries=0, lockstep_patience=0.0))
    assert (protocol.command_timeout_ns, protocol.lockstep_timeout, protocol.lockstep_retries,
            protocol.lockstep_patience) == (7, 0.01, 0, 0.0)
    assert not make_protocol(7, False, _values()).lockstep


def test_a_change_is_refused_with_the_first_reason_the_schema_gives() -> None:
    bad = [('command_timeout', 0.02), ('lockstep_retries', -1), ('command_timeout', -1.0)]
    reason = review(bad)
    assert reason == check_sim_value('lockstep_retries', -1)
    assert reason is not None and 'lockstep_retries' in reason
    assert review([('command_timeout', 0.02), ('lockstep_patience', 3.0)]) is None
    assert review([('use_sim_time', 'not checked here'), ('start_delay', 0.25)]) is None
    assert review([]) is None


def test_the_node_params_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_sim.node_params; '
            "print(sorted(m for m in ('rclpy',) if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
