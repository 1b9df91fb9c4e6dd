"""The interface contract's lookups with names made at run time, and its script entry.

A node's name comes from rclpy or a parameter, not from a literal of the contract: the
lookups compare by value. ``python -m fftsm_msgs_py.interfaces_doc`` prints the field tables
(docs/interfaces.md) and an import prints nothing. config/mutation/codecs.toml and
contract.toml run these.
"""

from __future__ import annotations

import runpy

import pytest

from fftsm_msgs_py import contract, interfaces_doc


def fresh(text: str) -> str:
    """An equal string that is not the same object (as rclpy's get_name() returns)."""
    made = ''.join(list(text))
    assert made == text and made is not text
    return made


def test_published_by_compares_node_names_by_value() -> None:
    publishers = sorted({t.publisher for t in contract.FIELDS.values()})
    assert len(publishers) >= 2
    for node in publishers:
        topics = [name for name, t in contract.FIELDS.items() if t.publisher == node]
        assert contract.published_by(fresh(node)) == tuple(topics) != ()
        per_step = [name for name in topics if contract.FIELDS[name].qos in
                    {'stream', 'clock', 'introspection'}]
        assert contract.published_by(fresh(node), per_step=True) == tuple(per_step)
    assert contract.published_by('no_such_node') == ()


def test_run_as_a_script_it_prints_the_field_tables_and_imported_nothing(
        capsys: pytest.CaptureFixture[str]) -> None:
    runpy.run_path(interfaces_doc.__file__, run_name='fftsm_msgs_py.interfaces_doc')
    assert capsys.readouterr().out == ''
    runpy.run_path(interfaces_doc.__file__, run_name='__main__')
    assert capsys.readouterr().out == interfaces_doc.fields_markdown()
