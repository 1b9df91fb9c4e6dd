"""scripts/ros_test_loops.py: each test's outcome from pytest's JUnit XML report, the counts kept
after every loop, and a resumed run that goes on from them (over the same code only)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
from repo_paths import ROOT

SCRIPT = ROOT / 'scripts' / 'ros_test_loops.py'


def _module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location('ros_test_loops', SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_report_of_real_pytest_gives_each_tests_outcome(tmp_path: Path) -> None:
    (tmp_path / 'test_sample.py').write_text(
        'import pytest\n'
        'def test_ok(): pass\n'
        'def test_bad(): assert False\n'
        '@pytest.fixture\n'
        'def broken(): raise RuntimeError\n'
        'def test_error(broken): pass\n'
        '@pytest.mark.skip\n'
        'def test_skipped(): pass\n', encoding='utf-8')
    junit = tmp_path / 'report.xml'
    subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                    f'--junitxml={junit}', '--rootdir', str(tmp_path), str(tmp_path)],
                   cwd=tmp_path, capture_output=True, check=False)
    assert _module().outcomes(junit) == {
        'test_sample::test_ok': 'passed', 'test_sample::test_bad': 'failed',
        'test_sample::test_error': 'failed', 'test_sample::test_skipped': 'skipped'}


_FLAKY_SAMPLE = """
import pathlib
import pytest

COUNTER = pathlib.Path(__file__).with_name('runs.txt')


@pytest.mark.sample
def test_fails_in_the_second_run(tmp_path) -> None:
    with COUNTER.open('a') as f:
        f.write('x')
    (tmp_path / 'evidence.txt').write_text(str(len(COUNTER.read_text())))
    assert len(COUNTER.read_text()) != 2


@pytest.mark.sample
def test_sees_the_counts_of_every_loop_before_its_own() -> None:
    import json
    runs = len(COUNTER.read_text())  # (the loop's number: the test above ran first)
    out = COUNTER.with_name('loops.json')
    assert runs == 1 or len(json.loads(out.read_text())['loops']) == runs - 1
"""


def _sample_args(tmp_path: Path) -> list[str]:
    (tmp_path / 'test_flaky_sample.py').write_text(_FLAKY_SAMPLE, encoding='utf-8')
    (tmp_path / 'pytest.ini').write_text('[pytest]\nmarkers =\n    sample: a sample\n',
                                         encoding='utf-8')
    return ['--marker', 'sample', '--', str(tmp_path / 'test_flaky_sample.py'),
            '-c', str(tmp_path / 'pytest.ini'), '--rootdir', str(tmp_path)]


def test_the_counts_are_written_after_each_loop_and_a_resumed_run_goes_on_from_them(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    module = _module()
    out = tmp_path / 'loops.json'
    assert module.main(['--loops', '2', '--out', str(out), *_sample_args(tmp_path)]) == 1
    first = json.loads(out.read_text())
    test = 'test_flaky_sample::test_fails_in_the_second_run'
    sees = 'test_flaky_sample::test_sees_the_counts_of_every_loop_before_its_own'
    assert [loop['failed'] for loop in first['loops']] == [[], [test]]
    assert {loop['commit'] for loop in first['loops']} == {module.head_commit()}
    assert first['failures'] == {test: 1}
    # The failed loop's test folders are kept beside the counts, and only those.
    kept = sorted(p.relative_to(tmp_path / 'loops.json.failed').parts[0]
                  for p in (tmp_path / 'loops.json.failed').rglob('evidence.txt'))
    assert kept == ['loop2']
    assert next((tmp_path / 'loops.json.failed').rglob('evidence.txt')).read_text() == '2'
    assert first['runs'] == {test: 2, sees: 2}
    # Two more, in all four: the file's two loops are not run again, their counts go on. (The
    # code under test is taken as unchanged: a checkout being edited differs from its HEAD,
    # and the comparison has its own test below.)
    module.changed_code = lambda commit, modules: []
    assert module.main(['--loops', '4', '--resume', '--out', str(out),
                        *_sample_args(tmp_path)]) == 1
    assert len((tmp_path / 'runs.txt').read_text()) == 4  # (two runs of the sample, not four)
    after = json.loads(out.read_text())
    assert after['loops'][:2] == first['loops']
    assert [loop['failed'] for loop in after['loops']] == [[], [test], [], []]
    assert after['failures'] == {test: 1}
    assert after['runs'] == {test: 4, sees: 4}
    printed = capsys.readouterr().out
    assert 'resuming after 2 loops' in printed and 'loop 4/4' in printed
    assert '2 tests, 4 loops: 1 failed at least once' in printed


def test_a_resume_over_other_code_under_test_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    module = _module()
    first = subprocess.run(['git', '-C', str(ROOT), 'rev-list', '--max-parents=0', 'HEAD'],
                           capture_output=True, text=True, check=False).stdout.split()
    old = first[0] if first else '0' * 40  # (the first commit had no src/ of today's)
    out = tmp_path / 'loops.json'
    out.write_text(json.dumps({'loops': [{'commit': old, 'failed': []}], 'failures': {},
                               'messages': {}, 'runs': {}, 'tests': 0, 'modules': []}))
    assert module.main(['--loops', '2', '--resume', '--out', str(out),
                        *_sample_args(tmp_path)]) == 2
    assert 'the code under test has changed since' in capsys.readouterr().err
    assert not (tmp_path / 'runs.txt').exists()


def test_the_code_under_test_is_compared_file_by_file(tmp_path: Path) -> None:
    module = _module()

    def git(*args: str) -> str:
        return subprocess.run(['git', '-C', str(tmp_path), *args], capture_output=True,
                              text=True, check=True).stdout.strip()

    git('init', '-q')
    names = ('src/a.py', 'test/test_ran.py', 'test/test_other.py', 'test/helpers.py',
             'config/mutation/m.toml', 'config/s.yaml', 'notes/c.txt', 'scripts/d.py')
    for name in names:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text('one\n')
    git('add', '.')
    git('-c', 'user.name=t', '-c', 'user.email=t@t', 'commit', '-qm', 'one')
    commit = git('rev-parse', 'HEAD')
    ran = {'test/test_ran.py'}
    for name in ('notes/c.txt', 'scripts/d.py', 'config/mutation/m.toml', 'test/test_other.py'):
        (tmp_path / name).write_text('two\n')
    assert module.changed_code(commit, ran, tmp_path) == []
    for name in ('test/test_ran.py', 'test/helpers.py', 'config/s.yaml', 'src/a.py'):
        (tmp_path / name).write_text('two\n')
        assert name in module.changed_code(commit, ran, tmp_path)
    assert sorted(module.changed_code(commit, ran, tmp_path)) == [
        'config/s.yaml', 'src/a.py', 'test/helpers.py', 'test/test_ran.py']
    assert 'cannot compare' in module.changed_code('f' * 40, ran, tmp_path)[0]


def test_the_modules_run_are_read_from_the_report(tmp_path: Path) -> None:
    junit = tmp_path / 'r.xml'
    junit.write_text('<testsuites><testsuite>'
                     '<testcase classname="test.features.test_run" name="test_a"/>'
                     '<testcase classname="test.features.test_run" name="test_b"/>'
                     '<testcase classname="test.unit.fftsm_sim.test_node" name="test_c"/>'
                     '</testsuite></testsuites>')
    module = _module()
    assert module.module_files(module.outcomes(junit)) == {'test/features/test_run.py',
                                                           'test/unit/fftsm_sim/test_node.py'}
