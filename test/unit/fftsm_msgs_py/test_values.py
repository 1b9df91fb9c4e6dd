"""The value checks every configuration parser shares (fftsm_msgs_py.values): one
implementation, bound to each parser's error type, with the parser's wording where it has its
own."""

from __future__ import annotations

import math

import numpy as np
import pytest
from repo_paths import DATA

from fftsm_controller.trajectory import TrajectoryError, parse_trajectory
from fftsm_msgs_py.values import ValueChecks
from fftsm_sim import _parsing
from fftsm_sim.errors import SimError
from fftsm_tools.scenario import ScenarioError, load_scenario, parse_scenario
from fftsm_tools.studies.sweep import SweepError, parse_study


class _MineError(ValueError):
    pass


CHECKS = ValueChecks(_MineError)


@pytest.mark.parametrize(('call', 'message'), [
    (lambda: CHECKS.as_float(True, 'x'), 'x: expected a finite number, got True'),
    (lambda: CHECKS.as_float(math.inf, 'x'), 'x: expected a finite number, got inf'),
    (lambda: CHECKS.as_float('1', 'x'), "x: expected a finite number, got '1'"),
    (lambda: CHECKS.as_float(0, 'x', strictly_positive=True), 'x: expected a number > 0, got 0'),
    (lambda: CHECKS.as_float(-1.0, 'x', minimum=0.0), 'x: expected a number >= 0.0, got -1.0'),
    (lambda: CHECKS.as_float(None, 'x', strictly_positive=True, expect='a number > 0'),
     'x: expected a number > 0, got None'),
    (lambda: CHECKS.as_int(1.5, 'n', minimum=1), 'n: expected an integer, got 1.5'),
    (lambda: CHECKS.as_int(0, 'n', minimum=1), 'n: expected an integer >= 1, got 0'),
    (lambda: CHECKS.as_int(1.5, 'n', minimum=1, expect='an integer >= 1'),
     'n: expected an integer >= 1, got 1.5'),
    (lambda: CHECKS.as_vector([1.0], 'v', 2), 'v: expected a list of 2 finite numbers, got 1: '
     '[1.0]'),
    (lambda: CHECKS.as_vector('ab', 'v', 2), "v: expected a list of 2 finite numbers, got 'ab'"),
    (lambda: CHECKS.as_vector([1.0], 'v', 2, expect='a list of 2 numbers'),
     'v: expected a list of 2 numbers, got [1.0]'),
    (lambda: CHECKS.as_vector([1.0, math.nan], 'v', 2),
     'v[1]: expected a finite number, got nan'),
    (lambda: CHECKS.as_mapping([], 'm'), 'm: expected a mapping, got []'),
    (lambda: CHECKS.as_mapping({1: 2}, 'm'), 'm: expected string keys, got 1'),
    (lambda: CHECKS.check_keys({'b': 1}, ('a',), 'm'),
     "m.b: unknown key 'b'; expected one of ['a']"),
    (lambda: CHECKS.as_scale([1.0, -1.0], 's', 2), 's[1]: expected a scale factor > 0, got -1.0'),
    (lambda: CHECKS.as_broadcast_vector([[1.0], ['a']], 'b', 2),
     "b: expected a list of numbers, got [[1.0], ['a']]"),
    (lambda: CHECKS.as_broadcast_vector([1.0, 2.0, 3.0], 'b', 2),
     'b: expected 2 finite numbers, got [1.0, 2.0, 3.0]'),
])
def test_each_check_refuses_with_the_key_path_and_the_value(call: object, message: str
                                                            ) -> None:
    with pytest.raises(_MineError) as caught:
        call()  # type: ignore[operator]
    assert str(caught.value) == message


def test_what_the_checks_return() -> None:
    assert CHECKS.as_float(np.int64(3), 'x') == 3.0 and CHECKS.as_int(np.int64(3), 'n',
                                                                      minimum=0) == 3
    np.testing.assert_array_equal(CHECKS.as_vector((1, 2.5), 'v', 2), [1.0, 2.5])
    np.testing.assert_array_equal(CHECKS.as_broadcast_vector(0.5, 'b', 3), [0.5] * 3)
    assert CHECKS.as_scale(2, 's', 3) == 2.0 and CHECKS.as_scale([1, 2], 's', 2) == (1.0, 2.0)


def test_every_parser_refuses_through_the_same_checks_with_its_own_error() -> None:
    assert _parsing.as_float.__self__.error is SimError  # type: ignore[attr-defined]
    with pytest.raises(SimError, match='expected a finite number'):
        _parsing.as_float('x', 'p')
    with pytest.raises(TrajectoryError, match='trajectory.center: expected 7 finite numbers'):
        parse_trajectory({'type': 'sinusoid', 'center': [0.0, 1.0]}, 7, 'trajectory')
    with pytest.raises(ScenarioError, match=r'duration: expected a number > 0, got inf'):
        parse_scenario({**load_scenario('paper_case1').document, 'duration': math.inf})
    with pytest.raises(SweepError, match=r'^samples: expected an integer >= 1, got 1\.5'):
        parse_study({'study': 's', 'base': 'paper_case1', 'samples': 1.5,
                     'vary': {'controller.gains.k_a': [1.0]}})


@pytest.mark.parametrize('joints', ['j1', [1, 2], ['j1', None], {'j1': 1}, 3.0])
def test_a_joint_list_is_refused_alike_by_the_robot_parser_and_the_controller_node(
        joints: object) -> None:
    from fftsm_controller.errors import FftsmControllerError
    from fftsm_controller.node_params import robot_joints
    from fftsm_sim.robot import parse_robot

    said = f'robot.joints: expected a list of joint names, got {joints!r}'
    with pytest.raises(_MineError) as mine:
        CHECKS.as_names(joints, 'robot.joints')
    assert str(mine.value) == said
    with pytest.raises(FftsmControllerError) as node:
        robot_joints({'robot': {'urdf': 'arm.urdf', 'joints': joints}})
    assert str(node.value) == said
    urdf = DATA / 'robots' / 'arm6.urdf'
    with pytest.raises(SimError) as sim:
        parse_robot({'urdf': str(urdf), 'joints': joints}, None)
    assert str(sim.value) == said


def test_a_joint_list_is_given_back_as_a_tuple_in_its_order() -> None:
    assert CHECKS.as_names(['b', 'a'], 'x') == ('b', 'a')
    assert CHECKS.as_names(('a',), 'x') == ('a',)
    assert CHECKS.as_names([], 'x') == ()
