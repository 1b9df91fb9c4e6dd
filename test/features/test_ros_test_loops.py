"""scripts/ros_test_loops.py reads each test's outcome from pytest's JUnit XML report."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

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
