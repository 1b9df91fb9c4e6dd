"""Every test that starts ROS carries the ``ros`` marker: the ROS test loops select their tests
by it (``scripts/ros_test_loops.py``, docs/testing.md), and three tests that started ROS
without it (a lockstep run through ``fftsm run``, nodes in the test process, DDS through a raw
reader, a diverged plant in the test process) were never counted there.

A test starts ROS when it calls, directly or through a function, class or fixture of its own
module, one of :data:`STARTERS` (the helpers of ``test/ros_helpers.py`` that start nodes or an
rclpy context, rclpy's own, and a node's class).
"""

from __future__ import annotations

import ast
from pathlib import Path

from repo_paths import TESTS

#: Calls that start ROS: by name (a helper or class imported into the module) ...
STARTERS = frozenset({'ros_context', 'start_sim', 'start_controller', 'launch',
                      'record_lockstep_run', 'Spinner', 'Node', 'node_argv'})
#: ... and as an attribute of rclpy (``rclpy.init``, ``rclpy.create_node``).
RCLPY_STARTERS = frozenset({'init', 'create_node'})


def _calls(node: ast.AST) -> set[str]:
    """The names a body calls (``f(...)``, ``rclpy.init(...)`` as ``rclpy.init``)."""
    out = set()
    for call in ast.walk(node):
        if isinstance(call, ast.Call):
            if isinstance(call.func, ast.Name):
                out.add(call.func.id)
            elif isinstance(call.func, ast.Attribute) and isinstance(call.func.value, ast.Name):
                out.add(f'{call.func.value.id}.{call.func.attr}')
    return out


def _starts(name: str) -> bool:
    return name in STARTERS or (name.startswith('rclpy.') and
                                name.removeprefix('rclpy.') in RCLPY_STARTERS)


def _marked_ros(decorators: list[ast.expr]) -> bool:
    return any(isinstance(d, ast.Attribute) and d.attr == 'ros' for d in decorators)


def unmarked_ros_tests(path: Path) -> list[str]:
    """The tests of one module that start ROS without the ``ros`` marker."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    module_marked = any(
        isinstance(stmt, ast.Assign) and any(isinstance(t, ast.Name) and t.id == 'pytestmark'
                                             for t in stmt.targets)
        and 'mark.ros' in ast.unparse(stmt.value) for stmt in tree.body)
    defs = {stmt.name: stmt for stmt in tree.body
            if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)}
    calls = {name: _calls(stmt) for name, stmt in defs.items()}
    starting = {name for name, called in calls.items() if any(_starts(c) for c in called)}
    while True:  # through the module's own functions, classes and fixtures
        more = {name for name, called in calls.items() if called & starting} - starting
        if not more:
            break
        starting |= more
    found = []
    for name, stmt in defs.items():
        if not name.startswith('test_') or isinstance(stmt, ast.ClassDef):
            continue
        params = {a.arg for a in stmt.args.args}
        if (name in starting or params & starting) and not module_marked \
                and not _marked_ros(stmt.decorator_list):
            found.append(f'{path}::{name}')
    return found


def test_every_test_that_starts_ros_is_marked() -> None:
    unmarked = [t for path in sorted(TESTS.rglob('test_*.py')) for t in unmarked_ros_tests(path)]
    assert not unmarked, unmarked


def test_the_rule_finds_an_unmarked_test_through_a_helper_and_a_fixture(tmp_path: Path) -> None:
    sample = tmp_path / 'test_sample.py'
    sample.write_text(
        'import pytest\n'
        'from ros_helpers import ros_context, start_sim\n'
        'def _run(tmp_path):\n    return start_sim(tmp_path)\n'
        '@pytest.fixture\n'
        'def node():\n    with ros_context() as c:\n        yield c\n'
        'def test_through_a_helper(tmp_path):\n    _run(tmp_path)\n'
        'def test_through_a_fixture(node):\n    pass\n'
        'def test_rclpy_itself():\n    import rclpy\n    rclpy.init()\n'
        '@pytest.mark.ros\n'
        'def test_marked(tmp_path):\n    _run(tmp_path)\n'
        'def test_no_ros():\n    assert 1\n', encoding='utf-8')
    found = [t.split('::')[-1] for t in unmarked_ros_tests(sample)]
    assert found == ['test_through_a_helper', 'test_through_a_fixture', 'test_rclpy_itself']
