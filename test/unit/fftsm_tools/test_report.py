"""``fftsm report``: bags back to series and metrics, checked against ``compute_metrics`` of the
same arrays (a tiny bag written here) and against the headless run (a recorded lockstep run)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from report_bags import C_HAT, DT_NS, REFERENCE, URDF, KnownRun, RunCdr

from fftsm_msgs_py.contract import (
    BASE_ODOM,
    COMMANDS,
    CONTROLLER_NODE,
    JOINT_NAMES,
    JOINT_STATES,
    ROBOT_DESCRIPTION,
    expand_private,
)
from fftsm_tools.cli import main as fftsm_main
from fftsm_tools.errors import ToolsError
from fftsm_tools.headless.loop import SERIES
from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.recording.bag import BagWriter
from fftsm_tools.report import read_bag, write_report, write_reports


def test_a_bag_gives_back_the_series_and_the_metrics_of_the_same_arrays(tmp_path: Path) -> None:
    run = KnownRun()
    run.write(tmp_path / 'bag')
    report = read_bag(tmp_path / 'bag')
    s = report.series
    assert set(s) <= set(SERIES)
    np.testing.assert_array_equal(s['t'], run.t)
    for key in ('q', 'qdot', 'q_d', 'qdot_d', 'qddot_d', 'tau', 'c_hat'):
        np.testing.assert_array_equal(s[key], getattr(run, key), err_msg=key)
    np.testing.assert_array_equal(s['e1'], run.q - run.q_d)
    np.testing.assert_array_equal(s['e2'], run.qdot - run.qdot_d)
    odom = run.odom_rows
    np.testing.assert_array_equal(s['base_quaternion'][odom], run.quat[odom])
    np.testing.assert_array_equal(s['base_twist'][odom], run.twist[odom])
    assert np.isnan(s['base_position'][1]).all()
    assert report.metrics == {**run.metrics(), 'not_computable': {}}
    assert report.completeness is not None and report.completeness.complete
    assert report.metrics['saturation_count'] > 0 and report.metrics['missed_steps'] == 3
    # The change arrived between the states 20 and 21: marked at the state 20.
    (change,) = report.changes
    assert (change.t, change.node, change.name, change.value) == (0.02, '/controller_node',
                                                                  'k_a', 2)
    assert change.label == 'k_a=2'
    assert report.topics[JOINT_STATES] == run.K + 1
    assert any('1 repeated state' in note for note in report.notes), report.notes


def test_c_hat_pairs_in_order_with_the_timing_messages_when_either_lost_its_first_ones(
        tmp_path: Path) -> None:
    """A real-time bag: c_hat and ~/timing every 3rd step. The timing writer matched the
    recorder 2 messages late, the recorder stopped before the last timing message, and it
    logged the first 3 c_hat messages in a burst (it had fallen behind): c_hat message k is
    timing message k - 2, whatever the log times of the burst say."""
    from fftsm_msgs_py.contract import TIMING_LABELS

    timing_topic = expand_private('~/timing')
    cdr = RunCdr()
    K = 40
    rng = np.random.default_rng(3)
    c_hat = rng.uniform(0, 1, size=(K, 3))
    bag = BagWriter(tmp_path / 'bag')
    bag.describe({})
    try:
        states = bag.add_topic(JOINT_STATES, 'sensor_msgs/msg/JointState')
        hat = bag.add_topic(C_HAT, 'std_msgs/msg/Float64MultiArray')
        timing = bag.add_topic(timing_topic, 'std_msgs/msg/Float64MultiArray')
        reference = bag.add_topic(REFERENCE, 'sensor_msgs/msg/JointState')
        bag.write(bag.add_topic(ROBOT_DESCRIPTION, 'std_msgs/msg/String'), 0,
                  cdr.raw(cdr.make('std_msgs/msg/String', data=URDF)))
        decimated = list(range(0, K, 3))
        for k in range(K):
            stamp = k * DT_NS
            bag.write(states, stamp + 1, cdr.joints(stamp, np.zeros(7), np.zeros(7), np.zeros(7)))
            bag.write(reference, stamp + 2, cdr.joints(stamp, np.zeros(7), np.zeros(7),
                                                       np.zeros(7)))
            if k not in decimated:
                continue
            i = decimated.index(k)
            log = 7 * DT_NS if i < 3 else stamp + 2  # the burst
            bag.write(hat, log, cdr.array(c_hat[k], 'c_hat'))
            if 2 <= i < len(decimated) - 1:
                values = dict.fromkeys(TIMING_LABELS, 0.0) | {'stamp_s': stamp / 1e9}
                bag.write(timing, stamp + 3, cdr.array(np.array(list(values.values()))))
    finally:
        bag.close()
    report = read_bag(tmp_path / 'bag')
    got = report.series['c_hat']
    paired = decimated[2:-1]
    np.testing.assert_array_equal(got[paired], c_hat[paired])
    assert np.isnan(np.delete(got, paired, axis=0)).all()
    assert any('paired in order, c_hat message k with timing message k-2' in n
               for n in report.notes), report.notes


def test_a_change_is_marked_at_its_own_stamp_when_the_recorder_logged_it_late(
        tmp_path: Path) -> None:
    run = KnownRun()
    # Logged 30 steps late, as by a recorder whose sim-time clock jumped ahead over a queue:
    # the event's stamp (the controller's clock) still puts it between the states 20 and 21.
    run.write(tmp_path / 'late', event_log_delay_ns=30 * DT_NS)
    (change,) = read_bag(tmp_path / 'late').changes
    assert change.t == 0.02
    # A node on wall time stamps off the states' axis: then the log time places the change.
    run.write(tmp_path / 'wall', event_log_delay_ns=30 * DT_NS,
              event_stamp_ns=1_797_000_000 * 10**9)
    (change,) = read_bag(tmp_path / 'wall').changes
    assert change.t == 0.05


_FINISHED = {'dt_s': '0.001', 'end_step': 59, 'finished': 1}


@pytest.mark.parametrize(('drop', 'sim', 'said', 'blanked', 'kept'), [
    (range(0, 10), _FINISHED, 'the bag starts after t = 0: 10 state(s) missing between t = 0 '
     'and t = 0.010 s', {'settling_time_s.position', 'peak_torque_Nm', 'saturation_count',
                         'base_attitude_drift_rad', 'rms_after_settling.velocity'},
     {'final_abs_error.position', 'missed_steps'}),
    (range(20, 30), _FINISHED, 'gap: 10 state(s) missing between t = 0.019 s and t = 0.030 s',
     {'settling_time_s.velocity', 'torque_total_variation_Nm', 'chattering_index'},
     {'final_abs_error.velocity', 'base_attitude_drift_rad', 'missed_steps'}),
    (range(50, 60), _FINISHED, 'the bag ends before the run did: 10 state(s) missing between '
     't = 0.049 s and the end', {'final_abs_error.position', 'peak_torque_Nm',
                                 'base_attitude_drift_rad'}, {'missed_steps'}),
    (range(0), {**_FINISHED, 'finished': 0, 'sim_time_s': '0.059', 'end_step': 2000},
     "the run was interrupted: the simulator's last status is at t = 0.059 s of the planned "
     '2.000 s, not at its end', {'settling_time_s.position', 'final_abs_error.position',
                                 'missed_steps'}, {'peak_torque_Nm', 'saturation_count'}),
])
def test_a_bag_that_lacks_part_of_the_run_says_so_and_gives_no_metric_that_needs_it(
        tmp_path: Path, drop: range, sim: dict[str, Any], said: str, blanked: set[str],
        kept: set[str]) -> None:
    run = KnownRun()
    run.write(tmp_path / 'bag', drop=drop, sim=sim)
    report = read_bag(tmp_path / 'bag')
    c = report.completeness
    assert c is not None and not c.complete
    assert said in c.sentences() and any(said in note for note in report.notes), report.notes
    flat = {f'{k}.{kk}' if isinstance(v, dict) else k: vv
            for k, v in report.metrics.items() if k not in ('not_computable', 'tolerances')
            for kk, vv in (v.items() if isinstance(v, dict) else [(None, v)])}
    for name in blanked:
        assert flat[name] is None and name in report.metrics['not_computable'], name
    for name in kept:
        assert flat[name] is not None and name not in report.metrics['not_computable'], name
    out = tmp_path / 'report'
    write_reports([report], out, plots=False)
    page = (out / 'index.html').read_text(encoding='utf-8')
    assert 'INCOMPLETE' in page and 'not computable: ' in page
    details = json.loads((out / 'report.json').read_text(encoding='utf-8'))
    assert details['completeness']['complete'] is False


def test_a_complete_bag_of_a_finished_run_is_complete_and_keeps_every_metric(
        tmp_path: Path) -> None:
    run = KnownRun()
    run.write(tmp_path / 'bag', sim=_FINISHED)
    report = read_bag(tmp_path / 'bag')
    assert report.completeness is not None and report.completeness.complete
    assert report.completeness.expected == run.K == report.completeness.states
    assert report.metrics == {**run.metrics(), 'not_computable': {}}


def test_the_report_directory_holds_metrics_plots_and_a_page_that_shows_them(
        tmp_path: Path) -> None:
    run = KnownRun()
    run.write(tmp_path / 'bag')
    out = tmp_path / 'report'
    assert fftsm_main(['report', str(tmp_path / 'bag'), '--out', str(out), '--quiet']) == 0
    metrics = json.loads((out / 'metrics.json').read_text(encoding='utf-8'))
    assert metrics['bag'] == str(tmp_path / 'bag')
    expected = json.loads(json.dumps(run.metrics()))
    assert {k: metrics[k] for k in expected} == expected
    page = (out / 'index.html').read_text(encoding='utf-8')
    images = re.findall(r'<img src="([^"]+)"', page)
    assert 'position_error.png' in images and 'base_attitude.png' in images
    assert all((out / name).is_file() for name in images)
    assert '<code>k_a</code>' in page and '<td>0.020</td>' in page
    details = json.loads((out / 'report.json').read_text(encoding='utf-8'))
    assert details['parameter_changes'][0]['name'] == 'k_a'
    series = np.load(out / 'timeseries.npz')
    np.testing.assert_array_equal(series['tau'], run.tau)
    # The error figures draw every joint of the series on a panel of its own, beside the norm.
    from fftsm_tools.figures.runs import FIGURE_DATA

    drawn = np.load(out / FIGURE_DATA)
    for figure, key in (('position_error', 'e1'), ('velocity_error', 'e2')):
        for i in range(7):
            np.testing.assert_array_equal(drawn[f'{figure}|joint {i + 1}|y'], series[key][:, i])
        np.testing.assert_allclose(drawn[f'{figure}|norm|y'],
                                   np.linalg.norm(series[key], axis=1), rtol=1e-15)
        np.testing.assert_array_equal(drawn[f'{figure}|norm|t'], run.t)


def test_a_report_is_written_without_numba(tmp_path: Path) -> None:
    """The report's process never imports numba (a quarter of a second of its start, for
    kernels it does not run): with numba unimportable it writes the metrics of the bag's
    arrays and every figure."""
    run = KnownRun()
    run.write(tmp_path / 'bag')
    out = tmp_path / 'report'
    code = ('import sys\n'
            'sys.modules["numba"] = None  # (an import of it raises ImportError)\n'
            'from fftsm_tools.cli import main\n'
            'sys.exit(main(sys.argv[1:]))\n')
    done = subprocess.run([sys.executable, '-c', code, 'report', str(tmp_path / 'bag'), '--out',
                           str(out), '--quiet'], env=ros_env(), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((out / 'metrics.json').read_text(encoding='utf-8'))
    expected = json.loads(json.dumps(run.metrics()))
    assert {k: metrics[k] for k in expected} == expected
    images = re.findall(r'<img src="([^"]+)"', (out / 'index.html').read_text(encoding='utf-8'))
    assert {'position_error.png', 'base_attitude.png'} <= set(images), images
    assert all((out / name).is_file() for name in images)


def test_the_fast_mcap_reading_gives_what_rosbags_reader_gives(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The report reads a one-file MCAP bag through its message indexes
    (reading._read_fast): the same messages, bytes and log times, in the same order, as
    rosbags' reader, and the same for a bag it leaves to rosbags (several files)."""
    from fftsm_tools.report import reading

    run = KnownRun(K=80, seed=3)
    run.write(tmp_path / 'bag')
    topics = reading.topic_names(CONTROLLER_NODE)
    used: list[bool] = []
    fast = reading._read_fast

    def spy(*args: Any) -> bool:
        used.append(fast(*args))
        return used[-1]

    monkeypatch.setattr(reading, '_read_fast', spy)
    got = reading._read_raw(tmp_path / 'bag', topics, False)
    monkeypatch.setattr(reading, '_read_fast', lambda *args: False)
    want = reading._read_raw(tmp_path / 'bag', topics, False)
    assert used == [True]
    assert got[0] == want[0] and got[2] == want[2] and got[1].keys() == want[1].keys()
    assert sum(len(r.data) for r in want[1].values()) > 4 * 80
    for kind, raw in want[1].items():
        assert (got[1][kind].topic, got[1][kind].data, got[1][kind].log_ns) == (
            raw.topic, raw.data, raw.log_ns), kind


def test_the_page_says_what_did_not_settle_and_the_missed_steps_beside_the_verdict(
        tmp_path: Path) -> None:
    run = KnownRun()  # random errors: neither the position nor the velocity settles
    run.write(tmp_path / 'bag', sim=_FINISHED, missed=3)
    out = tmp_path / 'report'
    write_report([tmp_path / 'bag'], out, plots=False, scenario='paper_case1')
    metrics = json.loads((out / 'metrics.json').read_text(encoding='utf-8'))
    assert metrics['settling_time_s'] == {'position': None, 'velocity': None}
    assert metrics['scenario'] == 'paper_case1'
    page = (out / 'index.html').read_text(encoding='utf-8')
    tol = metrics['tolerances']
    assert (f'<td class="ns">did not settle (tolerance {tol["position_rad"]:g} rad)</td>'
            in page)
    assert (f'<td class="ns">did not settle (tolerance {tol["velocity_rad_s"]:g} rad/s)</td>'
            in page)
    steps = run.K - 1  # the simulator's count, in its last /diagnostics status
    verdict = re.search(r'<li><b>bag: complete</b>: the bag holds (.*)</li>', page)
    assert verdict is not None, page
    assert verdict.group(1).endswith(
        f'; <b>3 missed control step(s) of {steps} ({100 * 3 / steps:.2f} %)</b>')
    assert '<td>paper_case1</td>' in page


def test_several_bags_give_one_metrics_mapping_per_bag(tmp_path: Path) -> None:
    runs = {'a': KnownRun(seed=1), 'b': KnownRun(K=40, seed=2)}
    for name, run in runs.items():
        run.write(tmp_path / name)
    out = tmp_path / 'report'
    reports = write_report([tmp_path / name for name in runs], out, plots=False)
    assert [r.path for r in reports] == [tmp_path / name for name in runs]
    metrics = json.loads((out / 'metrics.json').read_text(encoding='utf-8'))
    assert set(metrics) == {'a', 'b'}
    for name, run in runs.items():
        expected = json.loads(json.dumps(run.metrics()))
        assert {k: metrics[name][k] for k in expected} == expected
    assert (out / 'timeseries_a.npz').is_file() and (out / 'index.html').is_file()


def test_the_page_says_what_the_bags_say_of_their_runs_how_they_differ_and_their_timing(
        tmp_path: Path) -> None:
    from fftsm_msgs_py.loop_timing import LoopTiming
    from fftsm_tools.recording.description import describe

    timing = LoopTiming(window=50)
    for t in np.cumsum(np.random.default_rng(3).uniform(0.9e-3, 1.2e-3, size=80)):
        timing.tick(float(t))
        timing.execution_time.add(float(t) * 1e-3)
    fields = timing.fields()
    for name, k_a in (('a', 0.8), ('b', 1.2)):
        KnownRun().write(tmp_path / name, sim={**fields}, custom=describe(
            {'controller_node': {'scenario': 'paper_case1', 'k_a': k_a}}, {}))
    out = tmp_path / 'report'
    reports = write_report([tmp_path / 'a', tmp_path / 'b'], out)
    assert [r.scenario for r in reports] == ['paper_case1', 'paper_case1']
    page = (out / 'index.html').read_text(encoding='utf-8')
    assert '<li><code>controller_node.k_a: a 0.8, b 1.2</code></li>' in page
    assert f'<td>{fields["periodicity.average_us"]}</td>' in page
    assert '<img src="timing.png"' in page and (out / 'timing.png').is_file()
    details = json.loads((out / 'report.json').read_text(encoding='utf-8'))
    assert details['b']['description']['parameters']['controller_node']['k_a'] == 1.2
    assert details['a']['timing']['sim_node']['periodicity']['sample_count'] == '50'


def test_what_is_not_a_bag_or_has_no_joint_states_is_refused(tmp_path: Path) -> None:
    (tmp_path / 'empty').mkdir()
    with pytest.raises(ToolsError, match='is not a readable rosbag2 bag'):
        read_bag(tmp_path / 'empty')
    with pytest.raises(ToolsError, match='is not a readable rosbag2 bag'):
        read_bag(tmp_path / 'missing')
    bag = BagWriter(tmp_path / 'bag')
    conn = bag.add_topic('/chatter', 'std_msgs/msg/String')
    cdr = RunCdr()
    bag.write(conn, 1, cdr.raw(cdr.make('std_msgs/msg/String', data='hi')))
    bag.close()
    with pytest.raises(ToolsError, match=r"has no /joint_states topic; its topics: \['/chatter'"):
        read_bag(tmp_path / 'bag')
    code = fftsm_main(['report', str(tmp_path / 'bag'), '--out', str(tmp_path / 'r')])
    assert code == 2


def test_two_different_states_at_one_stamp_are_refused_as_two_runs(tmp_path: Path) -> None:
    cdr = RunCdr()
    bag = BagWriter(tmp_path / 'bag')
    conn = bag.add_topic(JOINT_STATES, 'sensor_msgs/msg/JointState')
    for k, q in enumerate((0.0, 0.1, 0.2)):  # the simulator restarted at t = 0
        bag.write(conn, k, cdr.joints(0 if k == 2 else k * DT_NS, np.full(7, q), np.zeros(7)))
    bag.close()
    with pytest.raises(ToolsError, match=r'two different states at t = 0\.0 s'):
        read_bag(tmp_path / 'bag')


# --- a recorded lockstep run ------------------------------------------------------------------


def _record_lockstep_run(tmp_path: Path, duration: float,
                         mid_run: Any = None) -> tuple[Path, str]:
    from ros_helpers import record_lockstep_run

    return record_lockstep_run(tmp_path, duration, mid_run=mid_run)


def _report(bag: Path, out: Path) -> dict[str, Any]:
    done = subprocess.run(fftsm_argv('report', str(bag), '--out', str(out), '--quiet'),
                          env=ros_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert (out / 'index.html').is_file()
    return json.loads((out / 'report.json').read_text(encoding='utf-8'))  # type: ignore[no-any-return]


def _assert_same_metrics(got: dict[str, Any], want: dict[str, Any], dt: float) -> None:
    for kind in ('position', 'velocity'):
        assert got['settling_time_s'][kind] == pytest.approx(
            want['settling_time_s'][kind], abs=dt + 1e-12), kind
        for group in ('final_abs_error', 'rms_after_settling'):
            assert got[group][kind] == pytest.approx(want[group][kind], rel=1e-6), group
    for key in ('peak_torque_Nm', 'torque_total_variation_Nm', 'chattering_index',
                'base_attitude_drift_rad', 'duration_s'):
        assert got[key] == pytest.approx(want[key], rel=1e-6), key
    assert (got['samples'], got['saturation_count']) == (want['samples'],
                                                         want['saturation_count'])


@pytest.mark.ros
def test_the_report_of_a_recorded_lockstep_run_has_the_headless_metrics(
        tmp_path: Path) -> None:
    from bag_helpers import distinct_stamps, joint_states_of, once_per_stamp

    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 1.5
    scenario = load_scenario('paper_case1').with_duration(duration)
    bag, log = _record_lockstep_run(tmp_path, duration)
    details = _report(bag, tmp_path / 'report')
    # Did the recorder keep up at lockstep speed? One message per step on every stream.
    states = scenario.steps + 1
    # A lockstep re-send (a state unanswered for lockstep_timeout, on a loaded machine) repeats
    # a state and its /clock, and the controller answers it again: the stamped topics are
    # counted by their distinct stamps, the others (the command, c_hat, timing) may hold one
    # more message for each re-send.
    stamped = [JOINT_STATES, '/clock'] + [
        expand_private(f'~/{name}') for name in ('reference', 'e1', 'e2', 's', 'u_eq', 'u_sw',
                                                 'u_ad')]
    unstamped = [COMMANDS] + [expand_private(f'~/{name}') for name in ('c_hat', 'timing')]
    counts = {**details['topics'], JOINT_STATES: len(once_per_stamp(joint_states_of(bag))[0]),
              **{topic: distinct_stamps(bag, topic) for topic in stamped[1:]}}
    resent = details['topics'][JOINT_STATES] - counts[JOINT_STATES]
    dropped = {t: states - counts.get(t, 0) for t in stamped if counts.get(t, 0) != states}
    dropped |= {t: states - counts.get(t, 0) for t in unstamped
                if not states <= counts.get(t, 0) <= states + resent}
    assert not dropped, (f'messages missing per topic (of {states}, {resent} re-sent): '
                         f'{dropped}; {log}')
    assert counts[BASE_ODOM] == scenario.steps // 10 + 1
    odom = counts[BASE_ODOM]
    assert details['coverage'] == {**{k: states for k in details['coverage']},
                                   'base_position': odom, 'base_quaternion': odom,
                                   'base_twist': odom}
    got = json.loads((tmp_path / 'report' / 'metrics.json').read_text(encoding='utf-8'))
    want = run_headless(scenario).metrics
    _assert_same_metrics(got, want, scenario.dt)
    assert got['missed_steps'] == 0
    page = (tmp_path / 'report' / 'index.html').read_text(encoding='utf-8')
    images = re.findall(r'<img src="([^"]+)"', page)
    assert len(images) >= 8 and all((tmp_path / 'report' / i).is_file() for i in images)


@pytest.mark.ros
def test_a_gain_set_during_a_recorded_run_is_on_the_time_axis_where_it_took_effect(
        tmp_path: Path) -> None:
    from ros_helpers import wait_for

    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 8.0  # long enough that the change surely comes mid-run (4 s of wall time at 2x)
    scenario = load_scenario('paper_case1').with_duration(duration)

    def retune(rec: Any, procs: Any) -> None:
        def states() -> int:
            found = re.findall(r'/joint_states=(\d+)', rec.tail(3))
            return int(found[-1]) if found else 0

        wait_for(lambda: states() > 200, 40.0, '200 recorded states', procs)
        done = subprocess.run(fftsm_argv('param', 'set', 'controller_node', 'k_a', '1.5'),
                              env=ros_env(), capture_output=True, text=True, timeout=30)
        assert done.returncode == 0 and 'Set parameter successful' in done.stdout, done

    bag, _ = _record_lockstep_run(tmp_path, duration, retune)
    details = _report(bag, tmp_path / 'report')
    (change,) = [c for c in details['parameter_changes'] if c['name'] == 'k_a']
    assert change['node'] == '/controller_node' and change['value'] == 1.5
    series = np.load(tmp_path / 'report' / 'timeseries.npz')
    plain = run_headless(scenario).series
    differs = np.flatnonzero(np.abs(series['tau'] - plain['tau']).max(axis=1) > 1e-6)
    assert differs.size, f'the change at t = {change["t"]} s never changed the torque'
    k_star = int(differs[0])  # the first step computed with k_a = 1.5
    # Marked at the state the run was in when the change arrived: k* or the step before.
    assert series['t'][k_star] - scenario.dt - 1e-12 <= change['t'] <= series['t'][k_star], (
        change, k_star)
    got = json.loads((tmp_path / 'report' / 'metrics.json').read_text(encoding='utf-8'))
    want = run_headless(scenario, gain_schedule={k_star: {'k_a': 1.5}}).metrics
    _assert_same_metrics(got, want, scenario.dt)
    page = (tmp_path / 'report' / 'index.html').read_text(encoding='utf-8')
    assert f'<td>{change["t"]:.3f}</td>' in page and '<code>1.5</code>' in page


def test_the_report_replays_the_motion_and_a_browser_shows_it(tmp_path: Path) -> None:
    """replay.gif: frames of the arm that move, drawn at the joints' forward kinematics, on the
    page; headless Chromium (the set-up's Debian package) renders it with the arm visible."""
    import shutil
    import subprocess

    from PIL import Image

    from fftsm_sim.description import URDF_PATH
    from fftsm_tools.figures.replay import ARM_COLOUR, joint_origins
    from fftsm_tools.recording.tf import LinkTransforms

    arm = URDF_PATH.read_text(encoding='utf-8')  # (the tiny URDF has no links to draw)
    run = KnownRun()
    run.write(tmp_path / 'bag', urdf=arm)
    out = tmp_path / 'report'
    assert fftsm_main(['report', str(tmp_path / 'bag'), '--out', str(out), '--quiet']) == 0
    page = (out / 'index.html').read_text(encoding='utf-8')
    assert '<figure id="replay"><img src="replay.gif"' in page
    with Image.open(out / 'replay.gif') as gif:
        assert gif.n_frames > 5
        first = np.asarray(gif.convert('RGB'))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert('RGB'))
    assert (first != last).any(axis=2).mean() > 0.001  # the arm moved (and the cursor)
    # The geometry drawn: each joint origin where the chain of the bag's /tf edges puts it.
    k = 7
    points, segments = joint_origins(arm, JOINT_NAMES, run.q[k:k + 1], run.position[k:k + 1],
                                     run.quat[k:k + 1])
    links = LinkTransforms(arm)
    base = links.base_transform(run.position[k], run.quat[k])
    import pinocchio as pin

    placement = {base[1]: pin.XYZQUATToSE3(np.concatenate([base[2], base[3]]))}
    for parent, child, xyz, xyzw in links.joint_transforms(dict(zip(JOINT_NAMES, run.q[k],
                                                                     strict=True))):
        placement[child] = placement[parent] * pin.XYZQUATToSE3(np.concatenate([xyz, xyzw]))
    np.testing.assert_allclose(points[0, -1], placement['link_7'].translation, atol=1e-12)
    assert len(segments) == len(JOINT_NAMES)
    chromium = shutil.which('chromium')
    if chromium is None:
        pytest.skip('chromium is not installed (scripts/system_packages.sh installs it)')
    frame = tmp_path / 'frame.html'
    frame.write_text(f'<html><body style="margin:0"><img src="{out / "replay.gif"}" '
                     'width="720"></body></html>', encoding='utf-8')
    shot = tmp_path / 'shot.png'
    subprocess.run([chromium, '--headless', '--no-sandbox', '--disable-gpu', '--hide-scrollbars',
                    '--window-size=720,360', f'--screenshot={shot}', frame.as_uri()],
                   capture_output=True, timeout=60, check=True)
    with Image.open(shot) as image:
        pixels = np.asarray(image.convert('RGB')).astype(int)
    colour = np.array([int(ARM_COLOUR[i:i + 2], 16) for i in (1, 3, 5)])

    def arm_mask(rgb: np.ndarray) -> np.ndarray:
        return np.asarray(np.abs(rgb.astype(int) - colour).sum(axis=2) < 40)

    # The browser shows one frame of the GIF (which one depends on when the shot is taken:
    # the animation plays): the arm's pixels, in place, of the frame Pillow decodes there.
    shown = arm_mask(pixels)
    assert shown.sum() > 50, f'{shown.sum()} pixels of the arm colour in the rendered page'
    with Image.open(out / 'replay.gif') as gif:
        overlaps = []
        for index in range(gif.n_frames):
            gif.seek(index)
            drawn = arm_mask(np.asarray(gif.convert('RGB')))
            overlaps.append((shown & drawn).sum() / max(shown.sum(), drawn.sum()))
    assert max(overlaps) > 0.8, overlaps
