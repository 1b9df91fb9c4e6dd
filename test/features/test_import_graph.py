"""No import cycle among the project's modules: the graph of every import in the four packages'
source, function-level and ``TYPE_CHECKING`` imports included, built with ``ast`` (a cycle
closed by a deferred import is still one: the two modules cannot be read apart). An import by
a computed name (``importlib.import_module``) is not seen; the project makes those only of
the user's plug-in laws, of the subcommands ``fftsm_tools.cli`` lists and of ROS message
types.

``python test/features/test_import_graph.py`` prints the cycles the test would fail on.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path

from repo_paths import ROOT

SRC = ROOT / 'src'
PACKAGES = ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools')

Graph = dict[str, set[str]]


def project_modules(src: Path = SRC) -> dict[str, Path]:
    """Every module of the four packages by dotted name (a package by its ``__init__``)."""
    modules: dict[str, Path] = {}
    for package in PACKAGES:
        root = src / package
        for path in sorted((root / package).rglob('*.py')):
            parts = path.relative_to(root).with_suffix('').parts
            if parts[-1] == '__init__':
                parts = parts[:-1]
            modules['.'.join(parts)] = path
    return modules


def _imported(module: str, is_package: bool, node: ast.Import | ast.ImportFrom,
              modules: Mapping[str, Path]) -> Iterator[str]:
    """The project modules one import statement names: ``from a.b import c`` names ``a.b.c``
    when that is a module, else ``a.b`` (an attribute of it); parents are not counted (a
    package's ``__init__`` importing its own submodules is not a cycle)."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name in modules:
                yield alias.name
        return
    base = node.module or ''
    if node.level:
        anchor = module.split('.') if is_package else module.split('.')[:-1]
        anchor = anchor[:len(anchor) - (node.level - 1)]
        base = '.'.join([*anchor, base] if base else anchor)
    for alias in node.names:
        name = f'{base}.{alias.name}'
        if name in modules:
            yield name
        elif base in modules:
            yield base


def import_graph(src: Path = SRC) -> Graph:
    """module -> the project modules it imports, anywhere in its source."""
    modules = project_modules(src)
    graph: Graph = {name: set() for name in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                graph[name].update(_imported(name, path.name == '__init__.py', node, modules))
        graph[name].discard(name)
    return graph


def strongly_connected(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(graph)))
    try:
        for v in sorted(graph):
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    return sorted(components)


def a_cycle(graph: Mapping[str, set[str]], component: list[str]) -> list[str]:
    """One shortest cycle through the first module of a component, start repeated at the end."""
    start, members = component[0], set(component)
    paths = {start: [start]}
    queue = [start]
    for v in queue:
        for w in sorted(graph[v] & members):
            if w == start:
                return [*paths[v], start]
            if w not in paths:
                paths[w] = [*paths[v], w]
                queue.append(w)
    raise AssertionError(f'{component} is not a cycle')


def cycles(src: Path = SRC) -> list[list[str]]:
    """One cycle per strongly connected component of the import graph."""
    graph = import_graph(src)
    return [a_cycle(graph, component) for component in strongly_connected(graph)]


def test_the_graph_sees_imports_of_every_kind(tmp_path: Path) -> None:
    """A cycle closed by a function-level import, one closed under ``TYPE_CHECKING`` and one by
    a relative import are each found; a package importing its own submodule is none."""
    pkg = tmp_path / 'fftsm_tools' / 'fftsm_tools'
    (pkg / 'sub').mkdir(parents=True)
    for package in PACKAGES[:3]:
        (tmp_path / package / package).mkdir(parents=True)
        (tmp_path / package / package / '__init__.py').write_text('')
    files = {
        '__init__.py': '',
        'a.py': 'from fftsm_tools import b\n',
        'b.py': 'def f():\n    from fftsm_tools.a import g\n',
        'c.py': 'from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import fftsm_tools.d\n',
        'd.py': 'from fftsm_tools.c import x\n',
        'sub/__init__.py': 'from fftsm_tools.sub.e import y\n',
        'sub/e.py': 'from . import f\n',
        'sub/f.py': 'from .e import z\n',
        'sub/g.py': 'from fftsm_tools.sub import e\n',
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    assert cycles(tmp_path) == [['fftsm_tools.a', 'fftsm_tools.b', 'fftsm_tools.a'],
                                ['fftsm_tools.c', 'fftsm_tools.d', 'fftsm_tools.c'],
                                ['fftsm_tools.sub.e', 'fftsm_tools.sub.f', 'fftsm_tools.sub.e']]


def test_no_project_module_imports_itself_back_through_others() -> None:
    found = cycles()
    assert not found, 'import cycles:\n' + '\n'.join(' -> '.join(c) for c in found)


if __name__ == '__main__':
    for cycle in cycles():
        print(' -> '.join(cycle))
