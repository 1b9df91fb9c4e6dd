"""docs/testing.md's mutation figures are those of the committed reports (docs/mutation/).

scripts/mutation.sh writes ``docs/mutation/<config>/summary.json``, ``report.txt`` and
``survivors.txt``. The table of docs/testing.md's "Committed reports" section gives, per
config, the commit, the counts and the wall time; this test reads both and wants them equal,
and each report consistent with itself (its counts add up, its lists hold what it counts).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from repo_paths import ROOT

sys.path.insert(0, str(ROOT / 'scripts'))
import mutation_recheck

REPORTS = ROOT / 'docs' / 'mutation'
COLUMNS = ('config', 'commit', 'mutants', 'left out', 'run', 'killed', 'survived',
           'explained', 'wall time')


RECHECK_COLUMNS = ('config', 'survivors', 'rechecked at', 'now killed', 'still surviving',
                   'explained')


def doc_table(text: str, heading: str = '### Committed reports',
              columns: tuple[str, ...] = COLUMNS) -> dict[str, dict[str, str]]:
    """The rows of the first table under ``heading``, by config."""
    section = text.split(heading + '\n', 1)[1].split('\n#', 1)[0]
    lines = [ln for ln in section.splitlines() if ln.startswith('|')]
    header = [c.strip() for c in lines[0].strip('|').split('|')]
    assert tuple(header) == columns, header
    rows = {}
    for line in lines[2:]:
        if not line.startswith('|'):
            break
        cells = [c.strip().strip('`') for c in line.strip().strip('|').split('|')]
        rows[cells[0]] = dict(zip(header, cells, strict=True))
    return rows


def summaries() -> dict[str, dict[str, Any]]:
    return {p.parent.name: json.loads(p.read_text()) for p in REPORTS.glob('*/summary.json')}


def minutes(seconds: float) -> str:
    return f'{round(seconds / 60)} min'


def check(row: dict[str, str], summary: dict[str, Any]) -> list[str]:
    """The cells of ``row`` that differ from ``summary``."""
    want = {
        'commit': summary['commit'][:7],
        'mutants': str(summary['mutants']),
        'left out': str(summary['left_out']),
        'run': str(summary['run']),
        'killed': str(summary['killed'] + summary['timeouts']),
        'survived': str(summary['survived']),
        'wall time': minutes(summary['wall_time_s']),
    }
    return [f'{k}: docs say {row[k]!r}, the report {v!r}' for k, v in want.items()
            if row[k] != v]


def test_every_report_has_its_row_in_docs_testing_and_the_figures_agree() -> None:
    rows = doc_table((ROOT / 'docs' / 'testing.md').read_text())
    reports = summaries()
    assert reports, 'no committed report under docs/mutation/'
    assert set(rows) == set(reports)
    for name, summary in reports.items():
        assert check(rows[name], summary) == [], name
        explained = int(rows[name]['explained'])
        assert 0 <= explained <= summary['survived'], name


CONFIG_COLUMNS = ('config', 'modules', 'tests', 'mutants run', 'time of a full run')


def test_the_configs_table_gives_each_reported_configs_count_and_times() -> None:
    """The configs table's "time of a full run" of a config with a report is the report's wall
    time (and its recheck's, when it has one), and its mutants run are the report's."""
    rows = doc_table((ROOT / 'docs' / 'testing.md').read_text(), '## Mutation testing',
                     CONFIG_COLUMNS)
    by_config = {cell.split('.toml')[0]: row for cell, row in rows.items()}
    found = rechecks()
    for name, summary in summaries().items():
        if summary['since'] is not None:
            continue
        row = by_config[name]
        assert row['mutants run'] == str(summary['run']), name
        time = row['time of a full run']
        assert time.startswith(minutes(summary['wall_time_s']) + ' ('), (name, time)
        if name in found:
            want = f"`--recheck`: {minutes(found[name]['wall_time_s'])}"
            assert want in time, (name, time, want)


def rechecks() -> dict[str, dict[str, Any]]:
    return {p.parent.name: json.loads(p.read_text()) for p in REPORTS.glob('*/recheck.json')}


def check_recheck(row: dict[str, str], recheck: dict[str, Any]) -> list[str]:
    want = {'survivors': str(recheck['survivors']), 'rechecked at': recheck['commit'][:7],
            'now killed': str(recheck['killed']), 'still surviving': str(recheck['surviving'])}
    return [f'{k}: docs say {row[k]!r}, the recheck {v!r}' for k, v in want.items()
            if row[k] != v]


def test_every_recheck_has_its_row_in_docs_testing_and_the_figures_agree() -> None:
    rows = doc_table((ROOT / 'docs' / 'testing.md').read_text(), '### Survivors rechecked',
                     RECHECK_COLUMNS)
    found = rechecks()
    assert set(rows) == set(found)
    for name, recheck in found.items():
        assert check_recheck(rows[name], recheck) == [], name
        assert recheck['survivors'] == summaries()[name]['survived'], name
        assert recheck['not_applied'] == [], name
        # Every survivor still alive is one docs/testing.md explains.
        assert int(rows[name]['explained']) == recheck['surviving'], name


def test_a_changed_figure_is_caught() -> None:
    summary = {'commit': 'a' * 40, 'mutants': 10, 'left_out': 2, 'run': 8, 'killed': 6,
               'timeouts': 1, 'survived': 1, 'wall_time_s': 125}
    row = {'config': 'x', 'commit': 'aaaaaaa', 'mutants': '10', 'left out': '2', 'run': '8',
           'killed': '7', 'survived': '1', 'explained': '1', 'wall time': '2 min'}
    assert check(row, summary) == []
    for key in ('commit', 'mutants', 'left out', 'run', 'killed', 'survived', 'wall time'):
        assert len(check({**row, key: row[key] + '0'}, summary)) == 1, key
    text = ('### Committed reports\n\n| ' + ' | '.join(COLUMNS) + ' |\n|' + '---|' * 9 + '\n'
            '| `x` | `aaaaaaa` | 10 | 2 | 8 | 7 | 1 | 1 | 2 min |\n')
    assert doc_table(text) == {'x': row}
    recheck = {'commit': 'b' * 40, 'survivors': 5, 'killed': 3, 'surviving': 2}
    row = {'config': 'x', 'survivors': '5', 'rechecked at': 'bbbbbbb', 'now killed': '3',
           'still surviving': '2', 'explained': '2'}
    assert check_recheck(row, recheck) == []
    for key in ('survivors', 'rechecked at', 'now killed', 'still surviving'):
        assert len(check_recheck({**row, key: row[key] + '1'}, recheck)) == 1, key


@pytest.mark.parametrize('name', sorted(summaries()))
def test_each_report_is_consistent_with_itself(name: str) -> None:
    s = summaries()[name]
    folder = REPORTS / name
    assert re.fullmatch('[0-9a-f]{40}', s['commit'])
    assert s['mutants'] == s['left_out'] + s['run'] + s['pending'] + s['other']
    assert s['run'] == s['killed'] + s['timeouts'] + s['incompetent'] + s['survived']
    assert s['left_out'] == sum(s['left_out_by'].values())
    assert s['pending'] == 0 and s['other'] == 0, 'an unfinished or broken run'
    assert (s['since'] is None) == ('-since-' not in name)
    report = (folder / 'report.txt').read_text().splitlines()
    assert len(report) == s['mutants']
    assert sum(line.endswith(': survived') for line in report) == s['survived']
    assert sum(line.endswith(': killed') for line in report) == s['killed']
    survivors = (folder / 'survivors.txt').read_text()
    assert len(re.findall(r'^\S+:\d+:\d+ \S+ \d+$', survivors, re.M)) == s['survived']
    # The recheck reads the same survivors, each with a diff.
    read = mutation_recheck.survivors(survivors)
    assert len(read) == s['survived']
    assert all(diff.startswith('--- a/') and '\n+++ b/' in diff for _, diff in read)


def test_the_survivors_of_a_report_are_read_with_their_diffs_and_none_from_an_empty_one() -> None:
    text = ('src/a.py:3:4 core/NumberReplacer 0\n--- mutation diff ---\n--- a/src/a.py\n'
            '+++ b/src/a.py\n@@ -3 +3 @@\n-x = 1\n+x = 2\n\n'
            'src/b.py:7:0 core/AddNot 1\n--- mutation diff ---\n--- a/src/b.py\n'
            '+++ b/src/b.py\n@@ -7 +7 @@\n-if y:\n+if not y:\n')
    read = mutation_recheck.survivors(text)
    assert [where for where, _ in read] == ['src/a.py:3:4 core/NumberReplacer 0',
                                            'src/b.py:7:0 core/AddNot 1']
    assert read[0][1].endswith('+x = 2\n') and read[1][1].startswith('--- a/src/b.py\n')
    assert mutation_recheck.survivors('') == []  # (a run that killed every mutant)


def test_a_survivor_of_a_moved_module_is_applied_where_the_module_now_is() -> None:
    diff = ('--- a/src/pkg/old.py\n+++ b/src/pkg/old.py\n@@ -1,3 +1,3 @@\n'
            ' x = 1\n--- a/src/pkg/old.py is text here\n-y = 2\n+y = 3\n')
    paths = {'src/pkg/old.py': 'src/pkg/room/new.py', 'src/pkg/other.py': 'src/pkg/o2.py'}
    out = mutation_recheck.moved(diff, paths).splitlines()
    assert out[:2] == ['--- a/src/pkg/room/new.py', '+++ b/src/pkg/room/new.py']
    # A removed line that looks like a header, inside a hunk, is left as it is.
    assert out[2:] == diff.splitlines()[2:]
    # A file that did not move keeps its name.
    assert mutation_recheck.moved(diff, {}) == diff


def test_the_renames_are_those_git_finds_between_the_commit_and_head(tmp_path: Path) -> None:
    def git(*args: str) -> str:
        return subprocess.run(['git', '-c', 'user.name=t', '-c', 'user.email=t@t', *args],
                              cwd=tmp_path, check=True, capture_output=True, text=True).stdout
    git('init', '-q')
    (tmp_path / 'pkg').mkdir()
    for name in ('old.py', 'kept.py'):
        (tmp_path / 'pkg' / name).write_text(''.join(f'line {i} of {name}\n' for i in range(40)))
    git('add', '.')
    git('commit', '-qm', 'first')
    first = git('rev-parse', 'HEAD').strip()
    (tmp_path / 'pkg' / 'room').mkdir()
    git('mv', 'pkg/old.py', 'pkg/room/new.py')
    git('commit', '-qm', 'moved')
    assert mutation_recheck.renames(first, tmp_path) == {'pkg/old.py': 'pkg/room/new.py'}
    assert mutation_recheck.renames(git('rev-parse', 'HEAD').strip(), tmp_path) == {}


def test_a_mutant_of_a_files_last_line_is_applied_by_its_text(tmp_path: Path) -> None:
    """cosmic-ray's diffs split the source on newlines, so a mutant of the last line can also
    remove and add an empty line past the file's end, which patch cannot find: the recheck
    replaces the hunk's text instead. The case met: law_rest's module-level assert, the last
    line of gains.py."""
    text = (REPORTS / 'law_rest' / 'survivors.txt').read_text()
    where = ('src/fftsm_controller/fftsm_controller/law/gains.py:305:18 '
             'core/ReplaceComparisonOperator_Eq_GtE 2')
    diff = dict(mutation_recheck.survivors(text))[where]
    assert diff.endswith('\n-\n+assert GAIN_NAMES >= tuple(f.name for f in fields(Gains)), '
                         "'Gains fields must follow GAIN_SPECS'\n+\n")  # (the phantom line)
    path, old, new = mutation_recheck.by_content(diff) or ('', '', '')
    assert path == 'src/fftsm_controller/fftsm_controller/law/gains.py'
    original = (ROOT / path).read_text()
    target = tmp_path / 'gains.py'
    target.write_text(original)
    assert mutation_recheck.replace_once(target, old, new)
    assert target.read_text() == original.replace('assert GAIN_NAMES ==', 'assert GAIN_NAMES >=')
    assert mutation_recheck.replace_once(target, new, old)
    assert target.read_text() == original
    # A text that is not there, or there twice, is not replaced; several hunks are not read.
    assert not mutation_recheck.replace_once(target, 'y = 3', 'y = 4')
    target.write_text(original + original)
    assert not mutation_recheck.replace_once(target, old, new)
    assert mutation_recheck.by_content(diff + '@@ -1 +1 @@\n-x = 1\n+x = 2\n') is None
