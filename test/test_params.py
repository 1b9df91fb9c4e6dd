"""The controller's parameter schema: generated files, whole-set validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from fftsm_controller.law.gains import Gains
from fftsm_controller.params import (
    check_gain_value,
    controller_yaml,
    parameters_markdown,
    propose_gains,
)

REPO = Path(__file__).resolve().parents[1]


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
