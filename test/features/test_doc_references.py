"""The project stands alone: every document a file of the repository refers to is in it (a
markdown link, a ``docs/...`` path, a bare ``NAME.md``), and nothing points outside it."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from repo_paths import ROOT

TEXT = {'.py', '.md', '.yaml', '.yml', '.toml', '.sh', '.cfg', '.xml', '.txt', '.urdf', ''}
LINK = re.compile(r'\[[^\]]*\]\(([^)#\s]+)(?:#[^)]*)?\)')
DOC = re.compile(r'(?<![\w./-])([\w./-]*[A-Za-z_]\w*\.md)\b')
OUTSIDE = re.compile(r'\.\./shared|(?<![\w.])shared/(?:seed|DESIGN|CONTROL|STYLE)')
#: Files the commands write (not documents of the repository), and this test's own examples.
OUTPUTS = {'summary.md', 'bench.md'}
PLACEHOLDER = re.compile(r'^[A-Z]+/')  # DIR/comparison.md: a path under a command's --out


def _files() -> list[Path]:
    names = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    return [ROOT / n for n in names if Path(n).suffix in TEXT and (ROOT / n).is_file()
            and not n.startswith('test/data/') and n != 'test/features/test_doc_references.py']


def _exists(name: str, where: Path) -> bool:
    name = name.strip('`\'"')
    candidates = [where / name, ROOT / name, ROOT / 'docs' / name]
    return any(c.exists() for c in candidates)


def test_every_referenced_document_is_in_the_repository() -> None:
    missing: list[str] = []
    for path in _files():
        text = path.read_text(encoding='utf-8', errors='replace')
        rel = path.relative_to(ROOT)
        for line_no, line in enumerate(text.splitlines(), 1):
            for target in LINK.findall(line) if path.suffix == '.md' else ():
                if '://' in target or target.startswith('mailto:'):
                    continue
                if not (path.parent / target).exists():
                    missing.append(f'{rel}:{line_no}: link to {target}')
            for name in DOC.findall(line):
                if name in OUTPUTS or PLACEHOLDER.match(name):
                    continue
                if not _exists(name, path.parent):
                    missing.append(f'{rel}:{line_no}: {name}')
            if OUTSIDE.search(line):
                missing.append(f'{rel}:{line_no}: points outside the repository: {line.strip()}')
    assert not missing, 'references to documents that are not in the repository:\n' + \
        '\n'.join(missing)


def test_the_check_sees_a_missing_document(tmp_path: Path) -> None:
    """The patterns catch what they are meant to (so the test above can fail)."""
    line = 'see NOWHERE.md "Metrics", [law](control_law.md) and docs/nowhere.md'
    assert DOC.findall(line) == ['NOWHERE.md', 'control_law.md', 'docs/nowhere.md']
    assert LINK.findall(line) == ['control_law.md']
    assert not _exists('NOWHERE.md', tmp_path) and not _exists('docs/nowhere.md', tmp_path)
    assert _exists('control_law.md', tmp_path) and _exists('docs/design.md', tmp_path)
    outside = '../' + 'shared/nowhere.md'  # (built: this file must not name one itself)
    assert OUTSIDE.search(f'read {outside}') is not None


def test_the_architecture_lists_every_module_with_a_sentence() -> None:
    """docs/architecture.md's module list names each module of the four packages once, and
    nothing that is not one (a moved or deleted module must take its line along)."""
    listed = re.findall(r'^- `([\w.]+)`: \S', (ROOT / 'docs' / 'architecture.md').read_text(
        encoding='utf-8'), flags=re.M)
    modules = []
    for package in ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools'):
        base = ROOT / 'src' / package
        for path in sorted((base / package).rglob('*.py')):
            parts = path.relative_to(base).with_suffix('').parts
            modules.append('.'.join(parts[:-1] if parts[-1] == '__init__' else parts))
    assert len(listed) == len(set(listed)), 'a module is listed twice'
    assert sorted(listed) == sorted(modules)
