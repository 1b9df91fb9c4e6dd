"""Every public function and method of the law, the plant, the cores and the simulator node's
ROS-free decisions says what it computes: a docstring, and where it takes or gives numbers
(floats, vectors, matrices), the equation it implements or the units of what it handles
(python-control's docstrings_test.py does the same for its API). Read from the source with
``ast``, so nothing is imported."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from repo_paths import ROOT

CONTROLLER = ROOT / 'src' / 'fftsm_controller' / 'fftsm_controller'
SIM = ROOT / 'src' / 'fftsm_sim' / 'fftsm_sim'
#: The law, the plant, the two cores, and the decisions taken out of the simulator node.
MODULES = (*sorted((CONTROLLER / 'law').glob('*.py')), CONTROLLER / 'core.py',
           SIM / 'plant.py', SIM / 'plant_model.py', SIM / 'integrators.py', SIM / 'core.py',
           *(SIM / f'{name}.py' for name in ('start_gate', 'recorder_hold', 'state_messages',
                                             'run_end', 'status', 'node_params')))
#: An equation of the paper (or of a cited source): "eq. (24)", "eqs. (10)-(15)", "Theorem 1".
EQUATION = re.compile(r'\beqs?\.\s*\(?\d|\b(theorem|lemma|remark|definition)\s*\d|\bequation\b',
                      re.IGNORECASE)
#: A unit written as the docs write them: "(rad)", ", rad/s", "N*m", "s:" ..., or "units".
UNIT = re.compile(r'(?:^|[\s(,\[])(rad/s\^2|rad/s|rad|N\*m\*s|N\*m|N\*s|N|kg\*m\^2/s|kg\*m\^2|'
                  r'kg\*m/s|kg|m/s\^2|m/s|m|s|ms|us|ns|J|-)(?=[\s).,;:\]]|$)'
                  r'|\bunits?\b|\bdimensionless\b|\bseconds\b')
#: What a signature that takes or gives numbers mentions.
NUMERIC = re.compile(r'\b(float|NDArray|Vector|Matrix|FloatArray|ArrayLike)\b')


def public_functions(path: Path) -> list[tuple[str, ast.FunctionDef]]:
    """(qualified name, node) of the module's public functions and of its public classes'
    public methods (a property's setter excepted: its getter says it)."""
    out: list[tuple[str, ast.FunctionDef]] = []
    for node in ast.parse(path.read_text(encoding='utf-8')).body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith('_'):
            out.append((node.name, node))
        elif isinstance(node, ast.ClassDef) and not node.name.startswith('_'):
            out += [(f'{node.name}.{m.name}', m) for m in node.body
                    if isinstance(m, ast.FunctionDef) and not m.name.startswith('_')
                    and not any(isinstance(d, ast.Attribute) and d.attr == 'setter'
                                for d in m.decorator_list)]
    return out


def what_is_missing(node: ast.FunctionDef) -> str | None:
    doc = ast.get_docstring(node) or ''
    if not doc:
        return 'no docstring'
    signature = ast.unparse(node.args) + ' -> ' + (ast.unparse(node.returns)
                                                    if node.returns else '')
    if NUMERIC.search(signature) and not (EQUATION.search(doc) or UNIT.search(doc)):
        return 'numbers in, or out, but neither an equation nor a unit named'
    return None


@pytest.mark.parametrize('path', MODULES, ids=lambda p: str(p.relative_to(ROOT / 'src')))
def test_every_public_function_names_its_equation_or_its_units(path: Path) -> None:
    missing = [f'{name} (line {node.lineno}): {why}' for name, node in public_functions(path)
               if (why := what_is_missing(node)) is not None]
    assert not missing, '\n'.join(missing)


def test_the_rule_tells_a_docstring_that_says_nothing_from_one_that_says_enough() -> None:
    def first(source: str) -> ast.FunctionDef:
        node = ast.parse(source).body[0]
        assert isinstance(node, ast.FunctionDef)
        return node

    assert what_is_missing(first('def f(x: float) -> float: pass')) == 'no docstring'
    assert what_is_missing(first('def f(x: float) -> float:\n    """Twice x."""')) is not None
    for said in ('"""Twice x, rad."""', '"""Twice x (N*m)."""', '"""The sum, eq. (22)."""',
                 '"""Theorem 1\'s bound, s."""', '"""Twice x, in the units of x."""'):
        assert what_is_missing(first(f'def f(x: float) -> float:\n    {said}')) is None, said
    assert what_is_missing(first('def name(x: str) -> str:\n    """The name."""')) is None
    assert len(MODULES) >= 15 and all(path.is_file() for path in MODULES)
