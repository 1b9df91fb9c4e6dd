"""Time to a report: ``fftsm report`` of a bag and ``fftsm bag add-tf`` on it, split by phase.

    .venv/bin/python benchmarks/bench_report.py                      # records a 5 s lockstep bag
    .venv/bin/python benchmarks/bench_report.py --bag runs/main/bag --baseline-rev 9dddcc2
    .venv/bin/python benchmarks/bench_report.py --bag DIR/bag --baseline-rev 9dddcc2 \
        --skip-report --pairs 5                                      # add-tf alone

Each measurement runs in a child process of its own (imports included, as a user waits for
them): the report of the bag into a scratch directory, and add-tf on a copy of the bag without
its /tf and /tf_static (the call, as ``fftsm run`` waits for it after the run, and the whole
child process, Python's start and the imports included). The report's time is split into
reading the bag (``read_bag`` without the metrics), the metrics (``compute_metrics``), the
plots (``plot_run``), the replay (``write_replay``), the page (``index_html``) and the rest
(JSON and series files); each phase is timed by wrapping those functions wherever the
report's modules hold them, so the same split works for the code of an older commit.
The report is written as ``fftsm report`` writes it: with ``default_workers()`` processes
where the code has them, and then the replay is drawn in the second process, where no wrapper
times it ("replay" is left out, and "rest" holds the wait for it).

With ``--baseline-rev REV`` the code of that commit (a ``git archive`` of its src/ and config/
first on ``PYTHONPATH``) is measured too, in turn with this checkout's, ``--pairs`` times, and
every figure is printed as a ratio (this / REV) of the medians: the machine's speed drifts, and
only figures measured side by side compare. Not a test: docs/performance.md quotes it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools')
PHASES = ('read', 'metrics', 'plots', 'replay', 'html', 'rest', 'report', 'add-tf')

#: Run in a child process: ``report BAG OUT`` or ``add-tf BAG COPY``; prints the phases (s).
DRIVER = r"""
import json, shutil, sys, time
kind, bag, out = sys.argv[1:4]
spent = {}
if kind == 'add-tf':
    try:
        from fftsm_tools.recording.tf import add_tf
    except ModuleNotFoundError:  # a --baseline-rev from before the recording package
        from fftsm_tools.bag_tf import add_tf
    shutil.copytree(bag, out)
    start = time.perf_counter()
    add_tf(out, keep_original=False)
    print(json.dumps({'add-tf': time.perf_counter() - start}))
    raise SystemExit(0)
import importlib
import fftsm_tools.report as report

def first_module(new, old):
    # A --baseline-rev from before the analysis and figures packages has the old flat names.
    try:
        return importlib.import_module(new)
    except ModuleNotFoundError:
        return importlib.import_module(old)

metrics = first_module('fftsm_tools.analysis.metrics', 'fftsm_tools.metrics')
plots = first_module('fftsm_tools.figures.runs', 'fftsm_tools.plots')
replay = first_module('fftsm_tools.figures.replay', 'fftsm_tools.replay')
originals = {'read': report.read_bag, 'metrics': metrics.compute_metrics,
             'plots': plots.plot_run, 'replay': replay.write_replay,
             'html': report.index_html}

def timed(key, f):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return f(*args, **kwargs)
        finally:
            spent[key] = spent.get(key, 0.0) + time.perf_counter() - start
    return wrapper

wrappers = {id(f): timed(key, f) for key, f in originals.items()}
for name, module in list(sys.modules.items()):
    if name.startswith('fftsm_tools') and module is not None:
        for attr, value in list(vars(module).items()):
            if callable(value) and id(value) in wrappers:
                setattr(module, attr, wrappers[id(value)])
from pathlib import Path
start = time.perf_counter()
import inspect
how = {}
if 'workers' in inspect.signature(report.write_report).parameters:  # as fftsm report does
    from fftsm_tools.figures.pool import default_workers
    how['workers'] = default_workers()
report.write_report([Path(bag)], Path(out), **how)
total = time.perf_counter() - start
spent['read'] = spent.get('read', 0.0) - spent.get('metrics', 0.0)
spent['rest'] = total - sum(spent.values())
spent['report'] = total
print(json.dumps(spent))
"""


def checkout(rev: str, where: Path) -> dict[str, str]:
    """The environment that runs commit ``rev``'s code (its src/ and config/ under ``where``)."""
    archive = where / 'rev.tar'
    subprocess.run(['git', '-C', str(ROOT), 'archive', '--format=tar', '-o', str(archive), rev,
                    'src', 'config'], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(where, filter='data')
    return {**os.environ, 'FFTSM_CONFIG_DIR': str(where / 'config'),
            'PYTHONPATH': os.pathsep.join(str(where / 'src' / p) for p in PACKAGES)}


def this_checkout() -> dict[str, str]:
    return {**os.environ, 'PYTHONPATH': os.pathsep.join(str(ROOT / 'src' / p) for p in PACKAGES)}


def record(where: Path) -> Path:
    """A 5 s lockstep paper_case1 bag without /tf (``fftsm run --no-report --no-tf``)."""
    fftsm = Path(sys.executable).with_name('fftsm')
    subprocess.run([str(fftsm), 'run', '--scenario', 'paper_case1', '--out', str(where / 'run'),
                    '--no-report', '--no-tf', '--quiet'], env=this_checkout(), check=True,
                   capture_output=True)
    return where / 'run' / 'bag'


def without_tf(bag: Path, copy: Path) -> Path:
    """``bag`` rewritten without /tf and /tf_static (as fftsm run --no-tf leaves it)."""
    from rosbags.rosbag2 import Reader

    from fftsm_tools.recording.bag import BagWriter

    with Reader(bag) as reader:
        if '/tf' not in reader.topics:
            shutil.copytree(bag, copy)
            return copy
        writer = BagWriter(copy)
        try:
            connections = {}
            for c in reader.connections:
                if c.topic not in ('/tf', '/tf_static'):
                    connections[c.id] = writer.add_topic(
                        c.topic, c.msgtype, list(c.ext.offered_qos_profiles))  # type: ignore[union-attr]
            for conn, log_ns, data in reader.messages():
                if conn.id in connections:
                    writer.write(connections[conn.id], log_ns, data)
        finally:
            writer.close()
    return copy


def measure(env: dict[str, str], kind: str, bag: Path, out: Path) -> dict[str, float]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, '-c', DRIVER, kind, str(bag), str(out)], env=env,
                          check=True, capture_output=True, text=True)
    figures: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    figures[f'{kind} process'] = time.perf_counter() - start
    shutil.rmtree(out, ignore_errors=True)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--bag', type=Path, help='bag to report on (default: record one)')
    parser.add_argument('--baseline-rev', metavar='REV',
                        help='also measure the code of this commit, in turn with this one')
    parser.add_argument('--pairs', type=int, default=2, help='rounds of measurements (default 2)')
    parser.add_argument('--skip-tf', action='store_true', help='leave out add-tf')
    parser.add_argument('--skip-report', action='store_true',
                        help='leave out the report (add-tf alone)')
    args = parser.parse_args()
    if args.skip_tf and args.skip_report:
        parser.error('--skip-tf and --skip-report leave nothing to measure')
    with tempfile.TemporaryDirectory(prefix='bench_report_') as tmp:
        root = Path(tmp)
        bag = args.bag if args.bag is not None else record(root)
        plain = without_tf(bag, root / 'plain')
        codes = {'this': this_checkout()}
        if args.baseline_rev:
            (root / 'old').mkdir()
            codes[args.baseline_rev] = checkout(args.baseline_rev, root / 'old')
        figures: dict[str, dict[str, list[float]]] = {name: {} for name in codes}
        for round_ in range(args.pairs):
            for name, env in codes.items():
                kinds = ([] if args.skip_report else ['report']) + \
                    ([] if args.skip_tf else ['add-tf'])
                for kind in kinds:
                    got = measure(env, kind, bag if kind == 'report' else plain,
                                  root / f'{name}-{kind}-{round_}')
                    for key, value in got.items():
                        figures[name].setdefault(key, []).append(value)
        print(f'bag {bag}, {args.pairs} rounds, {os.cpu_count()} CPUs; seconds, median of the '
              'rounds' + (f'; ratio this / {args.baseline_rev}' if args.baseline_rev else ''))
        keys = [k for k in (*PHASES, 'report process', 'add-tf process') if k in figures['this']]
        for key in keys:
            mine = statistics.median(figures['this'][key])
            line = f'  {key:<16} {mine:8.3f}'
            if args.baseline_rev and key in figures[args.baseline_rev]:
                base = statistics.median(figures[args.baseline_rev][key])
                line += f'  {args.baseline_rev} {base:8.3f}  ratio {mine / base:6.3f}'
            print(line)


if __name__ == '__main__':
    main()
