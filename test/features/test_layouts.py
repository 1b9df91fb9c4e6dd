"""The shipped Foxglove and PlotJuggler layouts name only topics and fields that exist: those
of the interface contract (fftsm_msgs_py.contract), /diagnostics and the /tf that fftsm adds."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from typing import Any

import pytest
from repo_paths import ROOT

from fftsm_msgs_py import contract
from fftsm_tools.recording.tf import TF, TF_STATIC

LAYOUTS = ROOT / 'config' / 'layouts'
#: Every topic of the contract, ``~/`` names under the controller node.
TOPICS = {contract.expand_private(name): spec for name, spec in contract.FIELDS.items()}
#: Topics a layout may name without fields: the nodes' statuses and the transforms.
WHOLE_TOPICS = {contract.DIAGNOSTICS, TF, TF_STATIC}


def field_exists(topic: str, field: str) -> bool:
    """Whether ``field`` (``position[2]``, ``data[0]``) is a field of ``topic`` in the contract:
    named as it is, or as ``name[i]`` with ``i`` a joint index."""
    paths = {f.path for f in TOPICS[topic].fields}
    match = re.fullmatch(r'(\w+)\[(\d+)\]', field)
    return field in paths or (match is not None and f'{match[1]}[i]' in paths
                              and int(match[2]) < contract.N_JOINTS)


def check_name(name: str) -> None:
    """A topic, a Foxglove message path (``/topic.field[i]``) or a PlotJuggler series
    (``/topic/joint_3/position``, ``/topic/data[0]``)."""
    if name in WHOLE_TOPICS or name in TOPICS:
        return
    if '.' in name:
        topic, field = name.split('.', 1)
    else:
        topic = max((t for t in TOPICS if name.startswith(t + '/')), key=len, default='')
        field = name[len(topic) + 1:]
        joint, sep, slot = field.partition('/')
        if sep:
            assert joint in contract.JOINT_NAMES, f'{name}: no joint {joint!r}'
            field = f'{slot}[0]'
    assert topic in TOPICS, f'{name}: {topic!r} is not a topic of the contract'
    assert field_exists(topic, field), f'{name}: {topic} has no field {field!r}'


def _foxglove_names(node: Any) -> Iterator[str]:
    if isinstance(node, dict):
        for key, value in node.items():
            if key.startswith('/'):
                yield key
            yield from _foxglove_names(value)
    elif isinstance(node, list):
        for value in node:
            yield from _foxglove_names(value)
    elif isinstance(node, str) and node.startswith('/'):
        yield node


def foxglove_names() -> list[str]:
    return list(_foxglove_names(json.loads((LAYOUTS / 'foxglove.json').read_text('utf-8'))))


def plotjuggler_names() -> list[str]:
    root = ET.parse(LAYOUTS / 'plotjuggler.xml').getroot()
    names = [c.attrib['name'] for c in root.iter('curve')]
    for topics in root.iter('selected_topics'):
        names += topics.attrib['value'].split(';')
    return names


@pytest.mark.parametrize('names', [foxglove_names, plotjuggler_names])
def test_every_topic_and_field_a_layout_names_is_in_the_contract(names: Any) -> None:
    found = names()
    assert any('/controller_node/e1' in n for n in found), found  # (the layout was read)
    for name in found:
        check_name(name)


def test_the_foxglove_layout_shows_the_arm_the_errors_the_torques_parameters_diagnostics(
        ) -> None:
    doc = json.loads((LAYOUTS / 'foxglove.json').read_text('utf-8'))
    kinds = {panel.split('!')[0] for panel in doc['configById']}
    assert kinds == {'3D', 'Plot', 'Parameters', 'DiagnosticSummary'}
    arm = next(c for p, c in doc['configById'].items() if p.startswith('3D!'))
    assert {contract.ROBOT_DESCRIPTION, TF} <= set(arm['topics'])
    placed = set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9_]+)"', json.dumps(doc['layout'])))
    assert placed == set(doc['configById'])  # every panel is in the layout tree, once
    plotted = {p['value'].split('.')[0] for c in doc['configById'].values()
               for p in c.get('paths', [])}
    assert plotted == {contract.expand_private(contract.E1), contract.expand_private(
        contract.E2), contract.COMMANDS}


def test_the_check_refuses_a_field_or_a_joint_the_contract_does_not_have() -> None:
    with pytest.raises(AssertionError, match='has no field'):
        check_name('/controller_node/e1.velocity[0]')
    with pytest.raises(AssertionError, match='has no field'):
        check_name('/controller_node/e1.position[7]')
    with pytest.raises(AssertionError, match="no joint 'joint_8'"):
        check_name('/controller_node/e1/joint_8/position')
    with pytest.raises(AssertionError, match='is not a topic of the contract'):
        check_name('/controller_node/e3.position[0]')
