"""What a bag says of its run (fftsm_tools.recording.description): written, read back, compared."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import yaml

from fftsm_msgs_py.scenario_files import scenario_path
from fftsm_tools.commands.record import parse_custom_data
from fftsm_tools.errors import ToolsError
from fftsm_tools.recording.bag import BagWriter
from fftsm_tools.recording.description import (
    BagDescription,
    code_facts,
    describe,
    differences,
    git_commit,
    read_description,
    scenario_facts,
    scenario_seeds,
)

PARAMS = {'sim_node': {'scenario': 'paper_case1', 'mode': 'lockstep', 'dt': 0.0},
          'controller_node': {'scenario': 'paper_case1', 'k_a': 0.8, 'c_hat0': [0.1, 0.2]}}


def _description(**controller: object) -> BagDescription:
    params = {**PARAMS, 'controller_node': {**PARAMS['controller_node'], **controller}}
    return read_description(describe(params, {**code_facts(),
                                              **scenario_facts('paper_case1')}))


def test_a_description_gives_back_the_parameters_the_scenario_digest_and_the_mode() -> None:
    d = _description()
    assert d.parameters == PARAMS
    digest = hashlib.sha256(scenario_path('paper_case1').read_bytes()).hexdigest()
    assert d.facts['scenario_sha256'] == digest and d.scenario == 'paper_case1'
    assert d.facts['mode'] == 'lockstep'
    assert d.facts['seed'].startswith('none')
    assert set(d.versions) >= {'fftsm_tools', 'numpy'}


def test_every_seed_of_a_scenario_is_named_by_its_path(tmp_path: Path) -> None:
    doc = yaml.safe_load(scenario_path('paper_case1').read_text(encoding='utf-8'))
    doc['plant']['disturbance'] = {'type': 'sum', 'terms': [
        {'type': 'noise', 'std': 0.1, 'cutoff_hz': 5.0, 'seed': 7}]}
    path = tmp_path / 'noisy.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    assert scenario_seeds(str(path)) == 'plant.disturbance.terms[0].seed=7'


def test_a_node_whose_parameters_are_not_known_says_why_and_unknown_facts_say_so() -> None:
    d = read_description(describe({'sim_node': 'not seen by the recorder'}, {}))
    assert d.unknown_parameters == {'sim_node': 'not seen by the recorder'}
    assert d.scenario is None and d.facts['mode'] == 'unknown'


def test_a_directory_outside_a_checkout_has_no_commit(tmp_path: Path) -> None:
    assert git_commit(tmp_path) == 'not a git checkout'


def test_bags_that_differ_say_how_and_bags_that_agree_say_nothing() -> None:
    a, b = _description(), _description(k_a=1.2)
    assert differences({'a': a, 'b': a}) == []
    assert differences({'a': a, 'b': b}) == ['controller_node.k_a: a 0.8, b 1.2']
    assert differences({'a': a, 'old': BagDescription()}) == []  # (only one describes itself)


def test_the_bag_writes_its_description_into_metadata_yaml(tmp_path: Path) -> None:
    entries = describe(PARAMS, {})
    bag = BagWriter(tmp_path / 'bag')
    bag.describe(entries)
    bag.close()
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text(encoding='utf-8'))
    custom = info['rosbag2_bagfile_information']['custom_data']
    assert custom == entries
    assert json.loads(custom['fftsm.parameters.controller_node'])['k_a'] == 0.8
    with pytest.raises(ToolsError, match='is closed; cannot describe it'):
        bag.describe({'x': 'y'})


def test_user_custom_data_is_key_value_and_cannot_take_the_recorders_keys() -> None:
    assert parse_custom_data(['site=lab=2']) == {'site': 'lab=2'}
    with pytest.raises(ToolsError, match="'fftsm.mode=x': keys beginning 'fftsm.'"):
        parse_custom_data(['fftsm.mode=x'])
    with pytest.raises(ToolsError, match="'oops': expected KEY=VALUE"):
        parse_custom_data(['oops'])
