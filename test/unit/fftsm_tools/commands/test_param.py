"""``fftsm param``: VALUE parsing and the dump layout, then the real command against a running
controller node (a child process; the CLI runs as a subprocess too)."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from fftsm_tools.commands.param import parse_value
from fftsm_tools.errors import ToolsError
from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.live.local_node import loopback_defaults, node_name
from fftsm_tools.live.params import dump_document


def test_values_parse_as_yaml_and_integers_stay_integers() -> None:
    assert parse_value('2') == 2 and isinstance(parse_value('2'), int)
    assert parse_value('1.5') == 1.5
    assert parse_value('1e-3') == 0.001  # PyYAML alone reads this as text
    assert parse_value('true') is True
    assert parse_value('text') == 'text'
    assert parse_value('[0.8, 0.3, 2.0]') == [0.8, 0.3, 2.0]
    assert parse_value('[0.8, 0.3, 2]') == [0.8, 0.3, 2.0]
    assert parse_value('[1, 2]') == [1, 2]
    assert parse_value('[a, b]') == ['a', 'b']
    with pytest.raises(ToolsError, match=r"'\[\]' is an empty list"):
        parse_value('[]')
    with pytest.raises(ToolsError, match=r"'\[1, a\]' mixes types"):
        parse_value('[1, a]')
    with pytest.raises(ToolsError, match="got '{a: 1}'"):
        parse_value('{a: 1}')


def test_node_names_are_made_absolute_and_bad_ones_refused() -> None:
    assert node_name('controller_node') == '/controller_node'
    assert node_name('/ns/controller_node') == '/ns/controller_node'
    for bad in ('', '/', 'a b', 'a//b', 'a/'):
        with pytest.raises(ToolsError, match=f'got {bad!r}'):
            node_name(bad)


def test_dump_is_a_params_file_with_dotted_names_nested() -> None:
    doc = dump_document('/n', {'b': 1.0, 'a.x': [1, 2], 'a.y': 'text'})
    assert doc == {'/n': {'ros__parameters': {'a': {'x': [1, 2], 'y': 'text'}, 'b': 1.0}}}


def test_loopback_is_the_default_but_a_users_choice_is_kept() -> None:
    env: dict[str, str] = {}
    loopback_defaults(env)
    assert env == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': '0'}
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '12'}
    loopback_defaults(env)
    assert env == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '12'}


# --- against a running node ---------------------------------------------------------------------


def _param(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(fftsm_argv('param', *args), env=ros_env(), capture_output=True,
                          text=True, timeout=30)


@pytest.fixture(scope='module')
def controller(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    from ros_helpers import start_controller

    from fftsm_sim.description import urdf_path

    tmp: Path = tmp_path_factory.mktemp('param')
    ctl = start_controller(tmp, '-p', f'urdf_path:={urdf_path()}')
    try:
        yield
    finally:
        assert ctl.stop() == 0, ctl.tail()


@pytest.mark.ros
def test_list_prints_the_sorted_parameter_names(controller: None) -> None:
    done = _param('list', 'controller_node')
    assert done.returncode == 0, done.stderr
    names = done.stdout.split()
    assert {'k_a', 'beta1', 'joints'} <= set(names) and names == sorted(names)


@pytest.mark.ros
def test_get_prints_the_value_with_its_type(controller: None) -> None:
    done = _param('get', '/controller_node', 'k_a')
    assert (done.returncode, done.stdout) == (0, 'Double value is: 0.8\n'), done.stderr
    done = _param('get', 'controller_node', 'no_such_parameter')
    assert done.returncode == 1 and 'no parameter' in done.stdout


@pytest.mark.ros
def test_set_applies_a_valid_gain_and_reports_the_nodes_reason_for_a_refusal(
        controller: None) -> None:
    done = _param('set', 'controller_node', 'k_a', '2')
    assert (done.returncode, done.stdout) == (0, 'Set parameter successful\n'), done.stderr
    # An integer for a double gain is taken, and the gain stays a double.
    assert _param('get', 'controller_node', 'k_a').stdout == 'Double value is: 2.0\n'
    done = _param('set', 'controller_node', 'beta1', '0.7')
    assert done.returncode == 1
    assert done.stdout.startswith('Setting parameter failed: ')
    assert 'beta1=0.7 violates 0.75 < beta1 < 1' in done.stdout
    assert _param('get', 'controller_node', 'beta1').stdout.startswith('Double value is: 0.88')
    done = _param('set', 'controller_node', 'joints', '[a]')
    assert done.returncode == 1 and 'read-only' in done.stdout, done.stdout
    done = _param('set', 'controller_node', 'k_zz', '1')
    assert done.returncode == 1 and "has no parameter 'k_zz'" in done.stdout, done.stdout


@pytest.mark.ros
def test_dump_prints_a_ros_params_yaml(controller: None) -> None:
    done = _param('dump', 'controller_node')
    assert done.returncode == 0, done.stderr
    params = yaml.safe_load(done.stdout)['/controller_node']['ros__parameters']
    assert params['k_a'] in (0.8, 2)  # 2 once the set test has run
    assert params['eta'] == [0.8, 0.3, 2.0] and params['law'] == 'nfsms'
    assert not params['joints']  # empty: the joints come from the robot


@pytest.mark.ros
def test_a_node_that_does_not_answer_is_an_error_within_the_timeout() -> None:
    start = time.monotonic()
    done = _param('get', 'no_such_node', 'k_a', '--timeout', '1')
    assert done.returncode == 2
    assert "node '/no_such_node' did not answer within 1 s" in done.stderr
    assert time.monotonic() - start < 10.0
