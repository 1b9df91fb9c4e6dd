"""Run the ROS tests (``pytest -m ros``) N times in a row and count each test's failures.

    .venv/bin/python scripts/ros_test_loops.py --loops 20 --out ros-loops.json

Each loop is one pytest process (its own DDS domain, from conftest.py) with a JUnit XML
report; the script reads every report and prints, per loop, its wall time, the load average
before it and its failures, then every test that failed at least once with its count. A
flaky test is a bug in the product or in the test (docs/testing.md): this finds them, it does
not retry anything. Exit status 1 when any test failed in any loop.

``--out`` is rewritten after every loop, with the commit each loop ran and the test modules
it ran, so that a run cut short (a reboot, the end of a working day) keeps what it counted;
``--resume`` goes on from such a file up to ``--loops`` in all. It refuses when the code under
test differs between the file's commit and this checkout: ``src/``, ``config/`` (but its
mutation configs), the requirements and ``pyproject.toml``, and of ``test/`` the helpers, the
data and the modules the loops ran (a change to another test does not change what they ran).
The loops must count one code.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: What a loop's counts are of: a resumed run must find these the same as its file's commit
#: (of test/, the modules the loops did not run are left out: :func:`changed_code`).
CODE_UNDER_TEST = ('src', 'test', 'config', 'requirements.txt', 'pyproject.toml')
#: Not code under test: how the mutation runs are configured.
NOT_UNDER_TEST = ('config/mutation/',)


def outcomes(junit: Path) -> dict[str, str]:
    """test id -> 'passed', 'failed' or 'skipped', from one JUnit XML report."""
    return {test: outcome for test, (outcome, _) in results(junit).items()}


def results(junit: Path) -> dict[str, tuple[str, str]]:
    """test id -> (outcome, the failure's message, '' unless it failed)."""
    out: dict[str, tuple[str, str]] = {}
    for case in ET.parse(junit).getroot().iter('testcase'):
        test = f"{case.get('classname', '')}::{case.get('name', '')}"
        failure = case.find('failure')
        if failure is None:
            failure = case.find('error')
        if failure is not None:
            out[test] = ('failed', failure.get('message', '') or (failure.text or ''))
        elif case.find('skipped') is not None:
            out[test] = ('skipped', '')
        else:
            out[test] = ('passed', '')
    return out


def head_commit(root: Path = ROOT) -> str:
    return subprocess.run(['git', '-C', str(root), 'rev-parse', 'HEAD'], capture_output=True,
                          text=True, check=True).stdout.strip()


def module_files(tests: Iterable[str]) -> set[str]:
    """The files of the modules of these test ids (``test.features.test_x::test_y``, as
    :func:`results` gives them, to ``test/features/test_x.py``)."""
    return {test.split('::', 1)[0].replace('.', '/') + '.py' for test in tests}


def changed_code(commit: str, modules: set[str], root: Path = ROOT) -> list[str]:
    """The files of :data:`CODE_UNDER_TEST` that differ between ``commit`` and the working
    tree of ``root`` (``git diff``), or why that cannot be told. A test module (``test_*.py``)
    counts only if it is one of ``modules``, those the loops ran."""
    proc = subprocess.run(['git', '-C', str(root), 'diff', '--name-only', commit, '--',
                           *CODE_UNDER_TEST], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        return [f'(git cannot compare with {commit}: {proc.stderr.strip()})']
    return [path for path in proc.stdout.split()
            if not path.startswith(NOT_UNDER_TEST)
            and (not (path.startswith('test/') and Path(path).name.startswith('test_'))
                 or path in modules)]


def _write(path: Path, record: dict[str, object]) -> None:
    """``record`` as JSON at ``path``, replaced whole (a reader never sees half a file)."""
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(json.dumps(record, indent=1) + '\n', encoding='utf-8')
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--loops', type=int, default=20,
                        help='how many runs (default 20; in all, with --resume)')
    parser.add_argument('--marker', default='ros', help='pytest -m expression (default ros)')
    parser.add_argument('--out', type=Path,
                        help='write the counts as JSON here as well, after every loop')
    parser.add_argument('--keep', type=Path, metavar='DIR',
                        help="where a failed loop's test folders (each test's tmp_path: its "
                        "bags and the nodes' logs) are kept, as DIR/loop<N>/ (default: "
                        'beside --out, <out>.failed/; without --out, none are kept)')
    parser.add_argument('--resume', action='store_true',
                        help='go on from the loops --out already holds; refused if the '
                        'code under test has changed since (src/, config/, the requirements, '
                        "pyproject.toml, test/'s helpers, data and the modules the loops ran)")
    parser.add_argument('pytest_args', nargs='*', help='more pytest arguments (after --)')
    args = parser.parse_args(argv)
    if args.loops < 1:
        parser.error(f'--loops must be >= 1, got {args.loops}')
    if args.resume and args.out is None:
        parser.error('--resume needs --out (the file to go on from)')
    commit = head_commit()
    failures: Counter[str] = Counter()
    runs: Counter[str] = Counter()
    loops: list[dict[str, object]] = []
    messages: dict[str, list[str]] = {}
    modules: set[str] = set()
    if args.resume and args.out.exists():
        done = json.loads(args.out.read_text(encoding='utf-8'))
        for old in sorted({str(loop['commit']) for loop in done['loops']}):
            changed = changed_code(old, set(done['modules']))
            if changed:
                print(f'{args.out}: its loops ran {old[:7]}, and the code under test has '
                      f'changed since: {", ".join(changed[:10])}', file=sys.stderr)
                return 2
        loops, messages, modules = done['loops'], done['messages'], set(done['modules'])
        failures.update(done['failures'])
        runs.update(done['runs'])
        print(f'resuming after {len(loops)} loops of {args.out}', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(len(loops), args.loops):
            junit = Path(tmp) / f'loop{k}.xml'
            # The loop's own base folder: pytest keeps only its three latest, and any other
            # pytest on the machine (a mutation run starts one a mutant) spends them.
            basetemp = Path(tmp) / f'loop{k}'
            load = os.getloadavg()[0]
            start = time.monotonic()
            subprocess.run([sys.executable, '-m', 'pytest', '-q', '-m', args.marker,
                            '-p', 'no:cacheprovider', f'--junitxml={junit}',
                            f'--basetemp={basetemp}',
                            *args.pytest_args], cwd=ROOT, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=False)
            wall = time.monotonic() - start
            if not junit.exists():
                print(f'loop {k + 1}: pytest wrote no report (collection failed?)',
                      file=sys.stderr)
                return 2
            reported = results(junit)
            seen = {test: outcome for test, (outcome, _) in reported.items()}
            modules |= module_files(seen)
            failed = sorted(t for t, o in seen.items() if o == 'failed')
            for test, (_, message) in reported.items():
                if message:
                    messages.setdefault(test, []).append(message.splitlines()[0][:300])
            for test, outcome in seen.items():
                if outcome != 'skipped':
                    runs[test] += 1
                if outcome == 'failed':
                    failures[test] += 1
            loops.append({'wall_s': round(wall, 1), 'load_before': round(load, 2),
                          'tests': len(seen), 'failed': failed, 'commit': commit})
            print(f'loop {k + 1}/{args.loops}: {len(seen)} tests in {wall:.0f} s (load '
                  f'{load:.1f} before), {len(failed)} failed'
                  + (': ' + ', '.join(failed) if failed else ''), flush=True)
            keep = args.keep or (args.out.with_name(args.out.name + '.failed')
                                 if args.out is not None else None)
            if failed and keep is not None and basetemp.is_dir():
                keep.mkdir(parents=True, exist_ok=True)
                shutil.move(str(basetemp), str(keep / f'loop{k + 1}'))
                print(f'  its test folders: {keep / f"loop{k + 1}"}', flush=True)
            shutil.rmtree(basetemp, ignore_errors=True)
            if args.out is not None:
                _write(args.out, {'loops': loops, 'failures': dict(failures.most_common()),
                                  'messages': messages, 'tests': len(runs),
                                  'runs': dict(runs), 'modules': sorted(modules)})
    print(f'\n{len(runs)} tests, {len(loops)} loops: '
          f'{sum(1 for t in runs if failures[t])} failed at least once')
    for test, count in failures.most_common():
        print(f'  {count}/{runs[test]}  {test}')
        for message in messages.get(test, []):
            print(f'      {message}')
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
