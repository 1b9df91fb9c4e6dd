"""The tests are where a newcomer looks for them: test/unit mirrors src/ (a module's unit tests
in a file named after it, as rosbags' tests mirror its source), test/features holds the tests
of what crosses modules (the paper's results, the stack, faults, the docs), and nothing else
under test/ is a test file."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from repo_paths import ROOT, TESTS

PACKAGES = ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools')


def names_in(folder: Path) -> set[str]:
    """The modules and packages directly in a source folder."""
    return ({p.stem for p in folder.glob('*.py') if p.stem != '__init__'}
            | {p.name for p in folder.iterdir() if (p / '__init__.py').is_file()})


def misplaced(tests: Path, src: Path) -> list[str]:
    """Every test file under ``tests`` that breaks the layout, with why."""
    wrong = []
    for path in sorted(tests.rglob('test_*.py')):
        rel = path.relative_to(tests)
        if rel.parts[0] == 'features' and len(rel.parts) == 2:
            continue
        if rel.parts[0] != 'unit' or len(rel.parts) < 3 or rel.parts[1] not in PACKAGES:
            wrong.append(f'{rel}: neither test/unit/<package>/... nor test/features/')
            continue
        folder = src / rel.parts[1] / rel.parts[1] / Path(*rel.parts[2:-1])
        if not folder.is_dir():
            wrong.append(f'{rel}: no source folder {folder.relative_to(src)}')
            continue
        name = path.stem.removeprefix('test_')
        if not any(name == m or name.startswith(m + '_') for m in names_in(folder)):
            wrong.append(f'{rel}: names no module of {folder.relative_to(src)}')
    return wrong


def test_every_unit_test_file_is_named_after_a_module_where_its_source_is() -> None:
    assert misplaced(TESTS, ROOT / 'src') == []


def test_test_file_names_are_unique_so_that_pytest_can_import_them_by_name() -> None:
    # pytest's default import mode imports test files by their base name (no __init__.py).
    count = Counter(p.name for p in TESTS.rglob('test_*.py'))
    assert [name for name, n in count.items() if n > 1] == []


def test_the_layout_rule_finds_a_misplaced_file(tmp_path: Path) -> None:
    src = tmp_path / 'src'
    law = src / 'fftsm_controller' / 'fftsm_controller' / 'law'
    law.mkdir(parents=True)
    (law / '__init__.py').write_text('')
    (law / 'gains.py').write_text('')
    (law.parent / 'core.py').write_text('')
    tests = tmp_path / 'test'
    for rel in ('unit/fftsm_controller/law/test_gains.py', 'unit/fftsm_controller/test_law.py',
                'unit/fftsm_controller/test_core_gaps.py', 'features/test_anything.py',
                'unit/fftsm_controller/law/test_nominal.py', 'test_flat.py',
                'unit/fftsm_sim/test_plant.py', 'unit/fftsm_controller/test_corex.py'):
        (tests / rel).parent.mkdir(parents=True, exist_ok=True)
        (tests / rel).write_text('')
    assert misplaced(tests, src) == [
        'test_flat.py: neither test/unit/<package>/... nor test/features/',
        'unit/fftsm_controller/law/test_nominal.py: names no module of '
        'fftsm_controller/fftsm_controller/law',
        'unit/fftsm_controller/test_corex.py: names no module of '
        'fftsm_controller/fftsm_controller',
        'unit/fftsm_sim/test_plant.py: no source folder fftsm_sim/fftsm_sim',
    ]


def _test_module_imports(path: Path) -> list[str]:
    """The test modules (``test_*``) that the file at ``path`` imports."""
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
            [node.module or ''] if isinstance(node, ast.ImportFrom) else []
        found += [n for n in names if n.split('.')[-1].startswith('test_')]
    return found


def test_no_test_module_imports_another_so_each_runs_on_its_own(tmp_path: Path) -> None:
    """A test module found by importing another works only when pytest has collected that one
    first (it puts each test file's folder on sys.path): run alone, it fails. Shared code goes
    in a helper module at test/ (bag_helpers, report_bags, ...)."""
    offenders = {str(p.relative_to(ROOT)): found for p in sorted(TESTS.rglob('*.py'))
                 if (found := _test_module_imports(p))}
    assert offenders == {}
    planted = tmp_path / 'test_planted.py'
    planted.write_text('from test_report import KnownRun\nimport test_cdr as c\n')
    assert _test_module_imports(planted) == ['test_report', 'test_cdr']
