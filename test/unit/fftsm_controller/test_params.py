"""The controller's parameter schema: generated files, whole-set validation."""

from __future__ import annotations

from pathlib import Path

import pytest
from repo_paths import ROOT

from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.law.gains import Gains
from fftsm_controller.params import (
    check_gain_value,
    check_node_value,
    controller_yaml,
    parameters_markdown,
    parse_c_hat0,
    propose_gains,
)

REPO = ROOT


def test_config_and_docs_are_generated_from_the_schema() -> None:
    assert (REPO / 'config' / 'controller.yaml').read_text() == controller_yaml(), \
        'regenerate: python -m fftsm_controller.params --write .'
    assert (REPO / 'docs' / 'parameters.md').read_text() == parameters_markdown(), \
        'regenerate: python -m fftsm_controller.params --write .'


def test_a_proposed_change_is_validated_as_a_whole_set() -> None:
    current = Gains.paper()
    gains, reason = propose_gains(current, {'k_a': 2, 'gamma1': 1.0})
    assert reason == '' and gains is not None and gains.k_a == 2.0 and gains.gamma1 == 1.0
    gains, reason = propose_gains(current, {'k_a': 2.0, 'beta2': 0.6})
    assert gains is None
    assert 'beta2=0.6 violates 0.75 < beta2 < 1' in reason and 'misprint 5' in reason
    gains, reason = propose_gains(current, {'delta': 1e-150, 'beta1': 0.76})
    assert gains is None and 'delta=1e-150 with beta1=0.76' in reason


def test_a_single_value_check_names_only_that_parameter() -> None:
    assert check_gain_value('k_b', 0.3) is None
    reason = check_gain_value('k_b', -1)
    assert reason is not None and reason.startswith('k_b=-1')


@pytest.mark.parametrize('value', [[0.5, 0.2, 0.1], [1, 2, 3], (0.0, 0.0, 0.0), [1.0, 2.0],
                                   [1.0, 2.0, 3.0, 4.0], [float('nan'), 0.0, 0.0],
                                   [0.0, float('inf'), 0.0], []])
def test_c_hat0_is_one_check_for_the_parameter_and_the_scenario(value: list[float]) -> None:
    """parse_c_hat0 (a scenario's controller.c_hat0, the value configure reads) accepts
    exactly what the node parameter's rule accepts, and gives the values as floats."""
    accepted = check_node_value('c_hat0', value) is None
    if accepted:
        c = parse_c_hat0(value)
        assert c == tuple(float(x) for x in value) and all(type(x) is float for x in c)
    else:
        with pytest.raises(FftsmControllerError,
                           match=r'^controller\.c_hat0: expected 3 finite numbers, got '):
            parse_c_hat0(value, 'controller.c_hat0')
    assert accepted == (len(value) == 3 and all(abs(x) < float('inf') for x in value))


def test_a_scenario_c_hat0_is_read_as_numbers_first_with_its_key_path() -> None:
    from fftsm_controller.core import parse_controller_config

    section = {'trajectory': {'type': 'sinusoid', 'center': [0.0] * 7},
               'c_hat0': ['0.5', '0', '1e-3']}
    config = parse_controller_config(section, Gains.paper())
    assert config.c_hat0 == (0.5, 0.0, 1e-3)  # (as YAML strings always were)
    with pytest.raises(FftsmControllerError,
                       match=r"^ctl\.c_hat0: expected 3 numbers, got \['a', 'b', 'c'\]$"):
        parse_controller_config({**section, 'c_hat0': ['a', 'b', 'c']}, Gains.paper(), 'ctl')
    with pytest.raises(FftsmControllerError, match=r'^controller\.c_hat0: expected 3 numbers, '
                                                   r'got 7$'):
        parse_controller_config({**section, 'c_hat0': 7}, Gains.paper())


def test_sim_config_and_docs_are_generated_from_the_sim_schema() -> None:
    from fftsm_sim.params import sim_parameters_markdown, sim_yaml

    assert (REPO / 'config' / 'sim.yaml').read_text() == sim_yaml(), \
        'regenerate: python -m fftsm_sim.params --write .'
    assert (REPO / 'docs' / 'sim_parameters.md').read_text() == sim_parameters_markdown()


def test_the_params_commands_write_what_the_schemas_generate(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]
                                                             ) -> None:
    from fftsm_controller import params as controller_params
    from fftsm_sim import params as sim_params

    (tmp_path / 'config').mkdir()
    (tmp_path / 'docs').mkdir()
    assert controller_params.main(['--write', str(tmp_path)]) == 0
    assert sim_params.main(['--write', str(tmp_path)]) == 0
    assert (tmp_path / 'config/controller.yaml').read_text() == controller_params.controller_yaml()
    assert (tmp_path / 'docs/parameters.md').read_text() == controller_params.parameters_markdown()
    assert (tmp_path / 'config/sim.yaml').read_text() == sim_params.sim_yaml()
    assert (tmp_path / 'docs/sim_parameters.md').read_text() == \
        sim_params.sim_parameters_markdown()
    assert sim_params.main([]) == 0
    assert capsys.readouterr().out == sim_params.sim_yaml()


def test_one_param_spec_checks_type_then_rule_and_gives_the_descriptor() -> None:
    from fftsm_msgs_py.param_spec import ParamSpec, integer_range, positive

    timeout = ParamSpec('timeout', 0.5, 'double', 'a timeout (s)', dynamic=True,
                        rule=positive('timeout', ' (s)'), rule_text='> 0', unit=' (s)')
    assert timeout.check(float('nan')) == 'timeout=nan: expected a finite number (s)'
    assert timeout.check(True) == 'timeout=True: expected a finite number (s)'
    assert timeout.check(-1) == 'timeout=-1: expected a number > 0 (s)'
    assert timeout.check(2) is None and timeout.check(0.1) is None
    descriptor = timeout.descriptor()
    assert not descriptor.read_only and descriptor.dynamic_typing  # (an int is a real)
    assert descriptor.additional_constraints == '> 0'
    every = ParamSpec('every', 1, 'integer', 'a count', rule=integer_range('every', 1, 9))
    assert every.check(1.0) == 'every=1.0: expected an integer'
    assert every.check(10) == 'every=10: expected an integer from 1 to 9'
    assert every.descriptor().read_only and not every.descriptor().dynamic_typing
    vector = ParamSpec('v', [0.0] * 3, 'double_array', 'a vector', length=3)
    assert vector.check([1, 2.0, 3]) is None
    assert vector.check([1.0, 2.0]) == 'v=[1.0, 2.0]: expected 3 finite numbers'
    assert vector.check('abc') == "v='abc': expected 3 finite numbers"
    names = ParamSpec('names', [], 'string_array', 'names')
    assert names.check(None) is None and names.check(['a']) is None  # (None: a params file [])
    assert names.check([1]) == 'names=[1]: expected a list of names'
    assert ParamSpec('s', '', 'string', 'text').check(3) == 's=3: expected a string'


def test_both_nodes_and_the_gains_share_the_one_schema() -> None:
    """Every parameter of both nodes is a ParamSpec, checked by its own check(); the gains
    keep their record's messages; a name twice or unknown is refused."""
    from fftsm_controller.params import CONTROLLER_PARAMS, check_node_value
    from fftsm_msgs_py.param_spec import ParamSpec, by_name
    from fftsm_sim.params import SIM_PARAMS, check_sim_value

    for specs, check in ((SIM_PARAMS, check_sim_value), (CONTROLLER_PARAMS, check_node_value)):
        for name, spec in specs.items():
            assert isinstance(spec, ParamSpec) and spec.name == name
            assert spec.check(spec.default) is None, name  # every default is admissible
            assert check(name, spec.default) is None
    assert check_node_value('k_a', float('inf')) == 'k_a=inf: must be a finite number (0 < k_a)'
    assert check_sim_value('command_timeout', -1) == \
        'command_timeout=-1: expected a number > 0 (s)'
    assert 'unknown sim_node parameter' in str(check_sim_value('k_a', 1.0))
    with pytest.raises(ValueError, match="'x' is specified twice"):
        by_name([ParamSpec('x', 1, 'integer', ''), ParamSpec('x', 2, 'integer', '')])
