"""Run the ROS tests (``pytest -m ros``) N times in a row and count each test's failures.

    .venv/bin/python scripts/ros_test_loops.py --loops 20 --out ros-loops.json

Each loop is one pytest process (its own DDS domain, from conftest.py) with a JUnit XML
report; the script reads every report and prints, per loop, its wall time, the load average
before it and its failures, then every test that failed at least once with its count. A
flaky test is a bug in the product or in the test (docs/testing.md): this finds them, it does
not retry anything. Exit status 1 when any test failed in any loop.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--loops', type=int, default=20, help='how many runs (default 20)')
    parser.add_argument('--marker', default='ros', help='pytest -m expression (default ros)')
    parser.add_argument('--out', type=Path, help='write the counts as JSON here as well')
    parser.add_argument('pytest_args', nargs='*', help='more pytest arguments (after --)')
    args = parser.parse_args(argv)
    if args.loops < 1:
        parser.error(f'--loops must be >= 1, got {args.loops}')
    failures: Counter[str] = Counter()
    runs: Counter[str] = Counter()
    loops = []
    messages: dict[str, list[str]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.loops):
            junit = Path(tmp) / f'loop{k}.xml'
            load = os.getloadavg()[0]
            start = time.monotonic()
            subprocess.run([sys.executable, '-m', 'pytest', '-q', '-m', args.marker,
                            '-p', 'no:cacheprovider', f'--junitxml={junit}',
                            *args.pytest_args], cwd=ROOT, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=False)
            wall = time.monotonic() - start
            if not junit.exists():
                print(f'loop {k + 1}: pytest wrote no report (collection failed?)',
                      file=sys.stderr)
                return 2
            seen = outcomes(junit)
            failed = sorted(t for t, o in seen.items() if o == 'failed')
            for test, (_, message) in results(junit).items():
                if message:
                    messages.setdefault(test, []).append(message.splitlines()[0][:300])
            for test, outcome in seen.items():
                if outcome != 'skipped':
                    runs[test] += 1
                if outcome == 'failed':
                    failures[test] += 1
            loops.append({'wall_s': round(wall, 1), 'load_before': round(load, 2),
                          'tests': len(seen), 'failed': failed})
            print(f'loop {k + 1}/{args.loops}: {len(seen)} tests in {wall:.0f} s (load '
                  f'{load:.1f} before), {len(failed)} failed'
                  + (': ' + ', '.join(failed) if failed else ''), flush=True)
    print(f'\n{len(runs)} tests, {args.loops} loops: '
          f'{sum(1 for t in runs if failures[t])} failed at least once')
    for test, count in failures.most_common():
        print(f'  {count}/{runs[test]}  {test}')
        for message in messages.get(test, []):
            print(f'      {message}')
    if args.out is not None:
        args.out.write_text(json.dumps({
            'loops': loops, 'failures': dict(failures.most_common()), 'messages': messages,
            'tests': len(runs)}, indent=1) + '\n', encoding='utf-8')
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
