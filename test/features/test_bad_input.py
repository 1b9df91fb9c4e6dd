"""First contact: a bad input is refused up front with exit code 2 and one line that names the
input and the rule, no traceback, and nothing left behind that looks like a result
(docs/faults.md lists every input tried)."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from repo_paths import DATA, ROOT

from fftsm_tools.launch.procenv import fftsm_argv, ros_env


def _refused(argv: list[str], *expect: str, cwd: Path | None = None) -> str:
    done = subprocess.run(argv, env=ros_env(), capture_output=True, text=True, timeout=120,
                          cwd=cwd, stdin=subprocess.DEVNULL)
    err = done.stderr.strip()
    assert done.returncode == 2, (done.returncode, err)
    assert 'Traceback' not in err and len(err.splitlines()) == 1, err
    for text in expect:
        assert text in err, err
    return err


@pytest.mark.parametrize(('args', 'expect'), [
    (['--set', 'sim_node.command_timeout=-1'],
     ['sim_node.command_timeout', 'command_timeout=-1', '> 0']),
    (['--set', 'controller_node.law=nosuch'], ["law='nosuch'", 'known: nfsms']),
    (['--set', 'controller_node.k_a=.inf'], ['k_a=inf', 'must be a finite number']),
    (['--set', 'controller_node.k_a=.nan'], ['k_a=nan', 'must be a finite number']),
    (['--set', 'sim_node.thread_priority=50.0'], ['thread_priority=50.0', 'an integer']),
    (['--set', 'controller_node.introspection_every=0'], ['introspection_every=0', '>= 1']),
    (['--set', 'sim_node.recorder_window=12'], ['recorder_window=12', 'from 0 to 9']),
    (['--duration', '-1'], ['--duration', '> 0']),
    (['--set', 'controller_node.k_zz=1'], ["unknown controller_node parameter(s) ['k_zz']"]),
    (['--set', 'controller_node.scenario=paper_case2'],
     ["--set controller_node.scenario='paper_case2'", "--scenario ('paper_case1')"]),
    (['--set', 'sim_node.scenario=paper_case2'],
     ["--set sim_node.scenario='paper_case2'", 'give --scenario instead']),
])
def test_fftsm_run_refuses_what_a_node_would_refuse_before_anything_starts(
        tmp_path: Path, args: list[str], expect: list[str]) -> None:
    out = tmp_path / 'run'
    _refused(fftsm_argv('run', '--quiet', '--out', str(out), *args), *expect)
    assert not out.exists()


def test_scenarios_that_are_not_files_or_not_text_are_one_line(tmp_path: Path) -> None:
    bad = tmp_path / 'latin1.yaml'
    bad.write_bytes(b'name: caf\xe9\n')
    for command in ('simulate', 'run'):
        _refused(fftsm_argv(command, '--scenario', str(bad), '--out', str(tmp_path / command)),
                 str(bad), 'not UTF-8')
        _refused(fftsm_argv(command, '--scenario', str(tmp_path), '--out',
                            str(tmp_path / command)), 'is a directory')
        assert not (tmp_path / command).exists()


def test_a_study_file_that_is_not_text_is_the_line_a_scenario_file_gives(tmp_path: Path
                                                                          ) -> None:
    bad = tmp_path / 'latin1.yaml'
    bad.write_bytes(b'study: caf\xe9\n')
    scenario = _refused(fftsm_argv('simulate', '--scenario', str(bad), '--out',
                                   str(tmp_path / 'sim')), 'not UTF-8')
    study = _refused(fftsm_argv('sweep', str(bad), '--out', str(tmp_path / 'study')))
    assert study.removeprefix('fftsm sweep: ') == scenario.removeprefix('fftsm simulate: ')
    assert not (tmp_path / 'study').exists()


def test_report_into_a_file_or_an_impossible_place_is_one_line(tmp_path: Path) -> None:
    from report_bags import KnownRun

    KnownRun().write(tmp_path / 'bag')
    file = tmp_path / 'a_file'
    file.write_text('x')
    _refused(fftsm_argv('report', str(tmp_path / 'bag'), '--out', str(file), '--quiet'),
             str(file), 'is a file')
    _refused(fftsm_argv('report', str(tmp_path / 'bag'), '--out', str(file / 'sub'),
                        '--quiet'), f'cannot create --out {str(file / "sub")!r}: '
                                    f'{str(file)!r} is not a directory')


#: Every command that writes into --out, with arguments it would otherwise run with (long runs:
#: a command that computed before it looked at --out would not end within _refused's timeout).
WRITERS = {
    'simulate': ['--scenario', 'paper_case1', '--duration', '1000'],
    'reproduce': ['--duration', '1000'],
    'compare': ['--duration', '1000'],
    'fixed-time': ['--points', '100000'],
    'report': ['BAG'],
    'run': ['--duration', '1000'],
    'record': ['--duration', '1000'],
    'sweep': [str(ROOT / 'config' / 'studies'
                  / 'initial_error_step.yaml')],
    'tune': ['paper_case1', '--trials', '100000'],
    'bench': ['--trials', '100000'],
}


def test_every_command_that_writes_is_one_of_writers() -> None:
    from fftsm_tools.cli import WRITES_OUT

    assert set(WRITERS) == WRITES_OUT


@pytest.mark.parametrize('command', WRITERS)
def test_an_output_directory_that_cannot_be_created_is_refused_before_any_computation(
        command: str, tmp_path: Path) -> None:
    if command == 'report':
        from report_bags import KnownRun

        KnownRun().write(tmp_path / 'bag')
    args = [str(tmp_path / 'bag') if a == 'BAG' else a for a in WRITERS[command]]
    file = tmp_path / 'a_file'
    file.write_text('x')
    for out, ancestor in (('/dev/null/x', '/dev/null'), (str(file / 'sub' / 'dir'), str(file))):
        _refused(fftsm_argv(command, *args, '--out', out),
                 f'fftsm {command}: cannot create --out {out!r}: {ancestor!r} is not a '
                 'directory')
    assert file.read_text() == 'x'


def test_check_writable_creates_nothing_and_accepts_a_new_or_existing_directory(
        tmp_path: Path) -> None:
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.outputs import check_writable

    check_writable(tmp_path)
    check_writable(tmp_path / 'new' / 'deeper')
    check_writable(Path('relative_dir_that_is_not_there'))
    assert list(tmp_path.iterdir()) == []
    (tmp_path / 'f').write_text('x')
    with pytest.raises(ToolsError, match=r"--out '.*/f' is a file, not a directory"):
        check_writable(tmp_path / 'f')
    with pytest.raises(ToolsError, match=r"cannot create --out '.*/f/g': '.*/f' is not a "):
        check_writable(tmp_path / 'f' / 'g')
    (tmp_path / 'dangling').symlink_to(tmp_path / 'nowhere')
    with pytest.raises(ToolsError, match=r"'.*/dangling' is not a directory"):
        check_writable(tmp_path / 'dangling' / 'x')


def test_record_refuses_a_type_that_cannot_be_recorded(tmp_path: Path) -> None:
    out = tmp_path / 'bag'
    _refused(fftsm_argv('record', '--out', str(out), '/x:nosuch/msg/Foo'),
             "'nosuch/msg/Foo'", 'type store')
    assert not out.exists()


@pytest.mark.ros
def test_a_node_given_a_value_of_the_wrong_type_says_so_in_one_line(tmp_path: Path) -> None:
    from fftsm_tools.launch.processes import node_argv

    params = tmp_path / 'controller.yaml'
    params.write_text('controller_node:\n  ros__parameters:\n    k_zz: 1.0\n    k_a: 0.9\n')
    law = tmp_path / 'law.yaml'
    law.write_text('controller_node:\n  ros__parameters:\n    law: nosuch\n')
    for package, node, args, expect in (
            ('fftsm_sim', 'sim_node', ['-p', 'thread_priority:=50.0'], 'thread_priority'),
            ('fftsm_sim', 'sim_node', ['-p', 'mode:=sideways'],
             "expected 'lockstep' or 'realtime'"),
            ('fftsm_sim', 'sim_node', ['-p', 'comand_timeout:=0.1'],
             "unknown parameter(s) ['comand_timeout']"),
            ('fftsm_controller', 'controller_node', ['-p', 'k_a:=.inf'],
             'must be a finite number'),
            ('fftsm_controller', 'controller_node', ['--params-file', str(params)],
             "unknown parameter(s) ['k_zz']"),
            ('fftsm_controller', 'controller_node', ['--params-file', str(law)],
             "law='nosuch': unknown control law")):
        err = _refused(node_argv(package, node, *args), expect)
        assert err.startswith(f'{node}: '), err


def test_progress_off_a_terminal_is_a_line_every_few_seconds(monkeypatch: Any) -> None:
    from fftsm_tools.launch import progress as run_cmd

    stream = io.StringIO()  # not a TTY
    monkeypatch.setattr(sys, 'stderr', stream)
    monkeypatch.setattr(run_cmd, 'PROGRESS_LINE_PERIOD_S', 0.0)
    progress = run_cmd.Progress(8.0, enabled=True)

    class Executor:
        def spin_until_future_complete(self, _future: Any, timeout_sec: float) -> None:
            progress.sim_time += 1.5

    progress._executor = Executor()
    for _ in range(3):
        progress.poll(0.0)
    lines = stream.getvalue().splitlines()
    assert lines == ['fftsm run: t = 1.50 of 8 sim s', 'fftsm run: t = 3.00 of 8 sim s',
                     'fftsm run: t = 4.50 of 8 sim s']
    assert '\r' not in stream.getvalue()


def test_an_output_directory_holds_one_invocation_of_one_command(tmp_path: Path) -> None:
    import json

    from fftsm_tools.outputs import MARKER

    out = tmp_path / 'sim'
    argv = fftsm_argv('simulate', '--scenario', 'paper_case1', '--duration', '0.05',
                      '--no-plots', '--out', str(out))
    assert subprocess.run(argv, env=ros_env(), capture_output=True, timeout=120).returncode == 0
    assert json.loads((out / MARKER).read_text())['complete'] is True
    (out / 'old_plot.png').write_bytes(b'stale')
    assert subprocess.run(argv, env=ros_env(), capture_output=True, timeout=120).returncode == 0
    assert not (out / 'old_plot.png').exists() and (out / 'metrics.json').is_file()
    # Another command's directory, and one that something else wrote, are refused untouched.
    from report_bags import KnownRun

    KnownRun().write(tmp_path / 'bag')
    _refused(fftsm_argv('report', str(tmp_path / 'bag'), '--out', str(out), '--quiet'),
             'holds the output of fftsm simulate')
    foreign = tmp_path / 'mine'
    foreign.mkdir()
    (foreign / 'notes.txt').write_text('keep me')
    _refused([*argv[:-1], str(foreign)], 'was not written by fftsm simulate', 'notes.txt')
    assert [p.name for p in foreign.iterdir()] == ['notes.txt']


def test_torques_are_drawn_on_a_symlog_axis_and_overlaid_runs_apart(
        tmp_path: Path, monkeypatch: Any) -> None:
    """The 3 kN*m start must not flatten the rest of the torque panel, and runs whose curves
    coincide (paper cases 1 and 3) must both be visible."""
    import matplotlib.figure
    import numpy as np

    from fftsm_tools.figures.runs import TORQUE_LINTHRESH, plot_run

    figures: dict[str, Any] = {}

    def keep(fig: Any, path: Any, **_kw: Any) -> None:
        figures[Path(path).name] = fig

    monkeypatch.setattr(matplotlib.figure.Figure, 'savefig', keep)
    t = np.linspace(0.0, 1.0, 101)
    series = {'t': t, 'e1': np.tile(np.exp(-5 * t)[:, None], 7),
              'e2': np.tile(np.exp(-4 * t)[:, None], 7),
              'tau': np.tile((3000 * np.exp(-200 * t) + 20 * np.sin(t))[:, None], 7),
              'c_hat': np.tile(t[:, None], 3)}
    plot_run({'case1': series, 'case3': dict(series)}, tmp_path)
    torque = figures['torque.png'].axes[0]
    assert torque.get_yscale() == 'symlog'
    assert f'{TORQUE_LINTHRESH:g}' in torque.get_ylabel()
    lines = figures['position_error_norm.png'].axes[0].get_lines()[:2]
    assert lines[0].get_linestyle() != lines[1].get_linestyle()
    assert lines[0].get_linewidth() > lines[1].get_linewidth()
    legend = [t.get_text() for t in figures['adaptive_estimates.png'].axes[0].get_legend()
              .get_texts()]
    assert legend == ['c1_sq', 'c2_sq', 'c3_sq']


@pytest.mark.parametrize('command', ['simulate', 'run'])
def test_a_robot_the_loader_refuses_is_one_line_before_anything_starts(
        command: str, tmp_path: Path) -> None:
    urdf = DATA / 'robots' / 'arm6.urdf'
    scenario = tmp_path / 'bad_robot.yaml'
    scenario.write_text(
        'name: bad_robot\nduration: 0.1\ndt: 0.001\n'
        f'robot: {{urdf: {urdf}, locked: {{nope: 0.1}}}}\n'
        'controller: {trajectory: {type: sinusoid, center: [0, 0, 0, 0, 0, 0], '
        'amplitude: 0.1, omega: 1}}\n'
        'plant: {initial_state: {q: [0, 0, 0, 0, 0, 0]}}\n')
    _refused(fftsm_argv(command, '--scenario', str(scenario), '--out', str(tmp_path / 'o')),
             "locked joint 'nope' is not a movable joint", "'arm6_joint_1'")
