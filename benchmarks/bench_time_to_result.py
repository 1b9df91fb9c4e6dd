"""Time to result of the main job: `fftsm run` end to end, split into its phases.

    .venv/bin/python benchmarks/bench_time_to_result.py                   # paper_case1, 5 s
    .venv/bin/python benchmarks/bench_time_to_result.py --no-report --pairs 3 \\
        --baseline-rev 9dddcc2

Runs `fftsm run --scenario SCENARIO --quiet` (lockstep, recorded, as `./run-main` does) and
times, from the wall clock of this process and the epoch stamps of the nodes' log lines:

* start: from the launch of `fftsm run` to the controller's first state (its log line
  ``first state``);
* stepping: from the simulator's ``consumers matched: stepping`` to its ``duration reached``
  (and the real-time factor: simulated s per wall s of it);
* stop and /tf: from the end of the stepping to the launcher's ``/tf added`` line (the nodes'
  shutdown, the bag's finalisation and `fftsm bag add-tf`);
* report: from ``writing the report`` to the summary line (absent with ``--no-report``);
* total: the launch to the exit.

With ``--baseline-rev REV`` the same run of commit ``REV`` (a ``git archive`` of its src/ and
config/ first on ``PYTHONPATH``, run once beforehand so that numba's cache is warm) alternates
with this checkout's, ``--pairs`` times, and every phase is also given as the ratio this /
REV of each pair (the machine's load drifts: only neighbouring runs compare). Each run checks
that its bag holds every state (duration / dt + 1). Not a test: the figures depend on the
machine and its load (docs/performance.md quotes them).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from pathlib import Path

from ros_domain import keep_dds_local

keep_dds_local()  # (loopback, a leased domain: benchmarks/ros_domain.py)
os.environ.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools')
PHASES = ('start', 'stepping', 'stop_tf', 'report', 'total')
#: An rcutils log line's epoch stamp: ``[INFO] [1797780686.704937443] [sim_node]: ...``.
_STAMP = re.compile(r'^\[\w+\] \[(\d+\.\d+)\] \[[^\]]+\]: (.*)$')


def checkout_env(src: Path | None) -> dict[str, str]:
    """The environment of a run of this checkout (``src`` None) or of the tree at ``src``."""
    env = dict(os.environ)
    if src is not None:
        env['FFTSM_CONFIG_DIR'] = str(src.parent / 'config')
        env['PYTHONPATH'] = os.pathsep.join(str(src / p) for p in PACKAGES)
    return env


def extract(rev: str, tmp: Path) -> Path:
    """src/ and config/ of commit ``rev`` under ``tmp``/rev (``git archive``); its src/."""
    archive = tmp / 'rev.tar'
    subprocess.run(['git', '-C', str(ROOT), 'archive', '--format=tar', '-o', str(archive), rev,
                    'src', 'config'], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(tmp / 'rev', filter='data')
    return tmp / 'rev' / 'src'


def log_times(log: Path, *patterns: str) -> list[float | None]:
    """The epoch stamp of the first line of ``log`` containing each of ``patterns``."""
    found: list[float | None] = [None] * len(patterns)
    for line in log.read_text(encoding='utf-8', errors='replace').splitlines():
        if match := _STAMP.match(line):
            for i, pattern in enumerate(patterns):
                if found[i] is None and pattern in match.group(2):
                    found[i] = float(match.group(1))
    return found


#: The children of `fftsm run`, by a word of their command line.
CHILDREN = {'recorder': 'record', 'controller': 'controller_node', 'sim': 'sim_node'}


def _cpu_seconds(pid: str) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class ChildCpu(threading.Thread):
    """The CPU seconds (user + system) of each child of the run in ``out``, sampled every
    0.1 s from /proc while it runs (the last sample before a child ends)."""

    def __init__(self, out: Path) -> None:
        super().__init__(daemon=True)
        self.out = str(out)
        self.seconds = dict.fromkeys(CHILDREN, 0.0)
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.wait(0.1):
            for pid in (p for p in os.listdir('/proc') if p.isdigit()):
                try:
                    argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
                    if not any(self.out.encode() in a for a in argv):
                        continue
                    name = next(n for n, word in CHILDREN.items()
                                if any(word.encode() == a.rsplit(b'.', 1)[-1] for a in argv))
                    self.seconds[name] = max(self.seconds[name], _cpu_seconds(pid))
                except (OSError, StopIteration, IndexError):
                    continue


def one_run(env: dict[str, str], out: Path, scenario: str, duration: float | None,
            report: bool) -> dict[str, float]:
    """One `fftsm run`: its phases (wall s) and the stepping's real-time factor ('rtf')."""
    argv = [sys.executable, '-m', 'fftsm_tools.cli', 'run', '--scenario', scenario, '--quiet',
            '--out', str(out)]
    if duration is not None:
        argv += ['--duration', str(duration)]
    if not report:
        argv.append('--no-report')
    lines: list[tuple[float, str]] = []
    cpu = ChildCpu(out)
    cpu.start()
    launched = time.time()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stderr is not None
    for line in proc.stderr:
        lines.append((time.time(), line.rstrip('\n')))
    code = proc.wait()
    ended = time.time()
    cpu.stop.set()
    cpu.join()
    if code != 0:
        text = '\n'.join(line for _, line in lines)
        raise RuntimeError(f'fftsm run failed ({code}):\n{text[-3000:]}')

    def said(text: str) -> float:
        for stamp, line in lines:
            if text in line:
                return stamp
        raise RuntimeError(f'fftsm run never said {text!r}')

    (first_state,) = log_times(out / 'logs' / 'controller.log', 'first state')
    stepping, reached = log_times(out / 'logs' / 'sim.log', 'consumers matched: stepping',
                                  'duration reached')
    if first_state is None or stepping is None or reached is None:
        raise RuntimeError(f'no first state or stepping in the logs of {out}')
    phases = {'start': first_state - launched, 'stepping': reached - stepping,
              'stop_tf': said('/tf added') - reached, 'total': ended - launched}
    if report:
        phases['report'] = said('settling time') - said('writing the report')
    from rosbags.rosbag2 import Reader

    with Reader(out / 'bag') as reader:
        states = reader.topics['/joint_states'].msgcount
        simulated = (reader.duration or 0) * 1e-9
    phases['rtf'] = simulated / phases['stepping']
    phases['states'] = states
    phases.update({f'cpu_{name}': seconds for name, seconds in cpu.seconds.items()})
    return phases


def show(label: str, phases: dict[str, float]) -> str:
    parts = [f'{name} {phases[name]:6.2f} s' for name in PHASES if name in phases]
    cpu = ' '.join(f'{name} {phases[f"cpu_{name}"]:.1f}' for name in CHILDREN)
    return (f'  {label:10s} ' + ', '.join(parts) + f'; stepping {phases["rtf"]:.2f}x real time,'
            f' {phases["states"]:.0f} states; CPU s {cpu}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='paper_case1')
    parser.add_argument('--duration', type=float, help='override the scenario duration (s)')
    parser.add_argument('--no-report', action='store_true', help='`fftsm run --no-report`')
    parser.add_argument('--baseline-rev', metavar='REV',
                        help='also time commit REV, in alternating runs')
    parser.add_argument('--pairs', type=int, default=3,
                        help='runs of each (pairs with --baseline-rev; default 3)')
    args = parser.parse_args()
    report = not args.no_report
    with tempfile.TemporaryDirectory(prefix='bench_ttr_') as tmp_text:
        tmp = Path(tmp_text)
        envs: dict[str, dict[str, str]] = {'this': checkout_env(None)}
        if args.baseline_rev:
            envs[args.baseline_rev] = checkout_env(extract(args.baseline_rev, tmp))
        for label, env in envs.items():  # numba's cache, the imports' files: warm for both
            one_run(env, tmp / f'warm_{label}', args.scenario, 0.2, False)
        load = os.getloadavg()
        print(f'fftsm run --scenario {args.scenario}'
              f'{" --no-report" if args.no_report else ""}, wall s per phase (load average '
              f'{load[0]:.2f} {load[1]:.2f} at the start):')
        results: dict[str, list[dict[str, float]]] = {label: [] for label in envs}
        for i in range(args.pairs):
            for label, env in envs.items():
                phases = one_run(env, tmp / f'run_{label}_{i}', args.scenario, args.duration,
                                 report)
                results[label].append(phases)
                print(show(label, phases), flush=True)
        print('  median: ' + '; '.join(
            f'{label} ' + ', '.join(
                f'{name} {statistics.median(r[name] for r in runs):.2f}'
                for name in PHASES if name in runs[0])
            for label, runs in results.items()))
        if args.baseline_rev:
            base = results[args.baseline_rev]
            names = (*PHASES, 'rtf', *(f'cpu_{n}' for n in CHILDREN))
            ratios = {name: [new[name] / old[name] for new, old in zip(
                results['this'], base, strict=True)] for name in names if name in base[0]}
            print(f'  ratio this / {args.baseline_rev} per pair (below 1: faster; rtf above 1: '
                  'faster):')
            for name, values in ratios.items():
                print(f'    {name:9s} ' + ' '.join(f'{v:5.2f}' for v in values)
                      + f'  median {statistics.median(values):.2f}')
        print(f'load average at the end: {" ".join(f"{x:.2f}" for x in os.getloadavg())}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
