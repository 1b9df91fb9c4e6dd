"""``fftsm run``, the launcher: nodes and recorder as processes; a finalised bag always."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from bag_helpers import once_per_stamp
from ros_helpers import finish, launch

pytestmark = pytest.mark.ros

REQUIRED_METADATA = ('version', 'storage_identifier', 'duration', 'starting_time',
                     'message_count', 'topics_with_message_count', 'compression_format',
                     'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                     'ros_distro')
REQUIRED_TOPIC = ('name', 'type', 'serialization_format', 'offered_qos_profiles',
                  'type_description_hash')


def test_the_launcher_pins_sim_and_controller_apart_in_lockstep_and_set_overrides_it() -> None:
    from fftsm_tools.launch.params import node_parameters, parse_sets, rt_tuning
    from fftsm_tools.scenario import load_scenario

    fifo = {'thread_priority': 50}
    assert rt_tuning([3, 1, 2], 'lockstep', False) == ({**fifo, 'cpu_affinity': '1'},
                                                       {**fifo, 'cpu_affinity': '2'})
    assert rt_tuning([0], 'lockstep', False) == (fifo, fifo)
    assert rt_tuning([0, 1], 'lockstep', True) == ({'cpu_affinity': '0'}, {'cpu_affinity': '1'})
    # Real time: FIFO, not pinned (a node can then be woken on the CPU the host leaves it).
    assert rt_tuning([0, 1], 'realtime', True) == (fifo, fifo)
    assert rt_tuning([0, 1], 'realtime', False) == (fifo, fifo)
    sets = parse_sets(['controller_node.cpu_affinity=0-1', 'sim_node.thread_priority=0'])
    params = node_parameters('paper_case1', load_scenario('paper_case1'), 'lockstep', 1.0,
                             sets, False, rt_tuning([0, 1], 'lockstep', False))
    assert params['controller_node']['cpu_affinity'] == '0-1'
    assert params['controller_node']['thread_priority'] == 50
    assert params['sim_node']['cpu_affinity'] == '0'
    assert params['sim_node']['thread_priority'] == 0
    untuned = node_parameters('paper_case1', load_scenario('paper_case1'), 'lockstep', 1.0,
                              parse_sets([]), True)
    assert 'cpu_affinity' not in untuned['sim_node']
    assert 'thread_priority' not in untuned['controller_node']


def read_rosbags(bag: Path, topic: str) -> list[tuple[int, Any]]:
    from rosbags.rosbag2 import Reader

    from fftsm_tools.recording.bag import typestore

    store = typestore()
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(stamp, store.deserialize_cdr(raw, conn.msgtype))
                for conn, stamp, raw in reader.messages(connections=conns)]


def read_mcap(bag: Path, topic: str) -> list[tuple[int, Any]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = bag.glob('*.mcap')
    with path.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(message.log_time, decoded)
                for _schema, _channel, message, decoded in reader.iter_decoded_messages(
                    topics=[topic])]


def check_metadata(bag: Path) -> dict[str, Any]:
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    for key in REQUIRED_METADATA:
        assert key in info, f'metadata.yaml lacks {key}'
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    for entry in info['topics_with_message_count']:
        for key in REQUIRED_TOPIC:
            assert key in entry['topic_metadata'], f'topic metadata lacks {key}'
    counted = sum(e['message_count'] for e in info['topics_with_message_count'])
    assert counted == info['message_count']
    return info


def test_a_lockstep_run_writes_a_bag_both_readers_agree_on_and_the_headless_numbers(
        tmp_path: Path) -> None:
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 1.5
    code, out = finish(launch(tmp_path, '--scenario', 'paper_case1', '--duration',
                              str(duration)))
    assert code == 0, out
    bag = tmp_path / 'run' / 'bag'
    info = check_metadata(bag)
    counts = {e['topic_metadata']['name']: e['message_count']
              for e in info['topics_with_message_count']}
    assert '/sim/true_joint_states' not in counts  # (only for a plant with sensors, ...)
    steps = round(duration / 1e-3)
    # The bag describes its run (kept through the /tf rewrite), and its report shows it.
    from fftsm_msgs_py.scenario_files import scenario_path

    custom = info['custom_data']
    assert (custom['fftsm.scenario'], custom['fftsm.mode']) == ('paper_case1', 'lockstep')
    assert custom['fftsm.scenario_sha256'] == hashlib.sha256(
        scenario_path('paper_case1').read_bytes()).hexdigest()
    assert json.loads(custom['fftsm.parameters.controller_node'])['k_a'] == 0.8
    assert json.loads(custom['fftsm.parameters.sim_node'])['duration'] == duration
    page = (tmp_path / 'run' / 'report' / 'index.html').read_text(encoding='utf-8')
    assert '<tr><td>mode</td><td><code>lockstep</code></td></tr>' in page
    timing = json.loads((tmp_path / 'run' / 'report' / 'report.json').read_text())['timing']
    assert int(timing['sim_node']['periodicity']['sample_count']) > 0
    assert int(timing['controller_node']['execution_time']['sample_count']) > 0
    ours = read_rosbags(bag, '/joint_states')
    theirs = read_mcap(bag, '/joint_states')
    assert len(ours) == len(theirs) == counts['/joint_states']
    # One state a step, none lost; a lockstep re-send (an answer slower than lockstep_timeout)
    # repeats a state bit for bit, and each state the controller got has its answer.
    stamps, q, repeats = once_per_stamp([(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                          m.position, m.velocity) for _, m in ours])
    assert counts['/joint_states'] == steps + 1 + repeats
    for answers in ('/effort_controller/commands', '/controller_node/e1'):
        assert steps + 1 <= counts[answers] <= counts['/joint_states'], answers
    for (t1, a), (t2, b) in zip(ours, theirs, strict=True):
        assert t1 == t2
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.effort, b.effort)
    # Log times are the run's (sim) clock; the states are the headless run's.
    np.testing.assert_array_equal(stamps, np.arange(steps + 1) * 10**6)
    headless = run_headless(load_scenario('paper_case1').with_duration(duration))
    assert np.abs(q - headless.series['q']).max() <= 1e-9
    # The report of the bag gives the headless run's metrics.
    report = json.loads((tmp_path / 'run' / 'report' / 'metrics.json').read_text())
    assert report['settling_time_s'] == headless.metrics['settling_time_s']
    for key in ('peak_torque_Nm', 'chattering_index', 'base_attitude_drift_rad'):
        assert report[key] == pytest.approx(headless.metrics[key], rel=1e-6), key
    assert report['missed_steps'] == 0 and report['not_computable'] == {}
    assert (tmp_path / 'run' / 'report' / 'index.html').is_file()
    position = headless.metrics['settling_time_s']['position']
    assert f'settling time position {position:.3f} s' in out, out
    params = yaml.safe_load((tmp_path / 'run' / 'params' / 'controller_node.yaml').read_text())
    assert params['controller_node']['ros__parameters']['k_a'] == 0.8
    # By default each node runs on a CPU of its own (SCHED_FIFO only in real time).
    cpus = sorted(os.sched_getaffinity(0))
    for node, log, cpu in (('sim_node', 'sim', 0), ('controller_node', 'controller', 1)):
        params = yaml.safe_load((tmp_path / 'run' / 'params' / f'{node}.yaml').read_text())
        assert 'thread_priority' not in params[node]['ros__parameters']
        text = (tmp_path / 'run' / 'logs' / f'{log}.log').read_text()
        if len(cpus) >= 2:
            assert params[node]['ros__parameters']['cpu_affinity'] == str(cpus[cpu])
            assert f'threads pinned to CPU(s) [{cpus[cpu]}]' in text, text


def test_a_recorded_run_with_actuators_reports_the_command_and_what_the_joints_got(
        tmp_path: Path) -> None:
    """With plant.actuator and plant.sensor, the report of the bag keeps tau (the law's command)
    and tau_applied (what the joints got) apart, as the headless run's series do, and its
    q_measured is what the controller saw."""
    import copy

    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario, parse_scenario

    duration = 0.5
    base = load_scenario('paper_case1').with_duration(duration)
    doc = copy.deepcopy(dict(base.document))
    doc['name'] = 'actuated'
    doc['plant']['actuator'] = {'delay_steps': 3, 'lag_s': 0.004, 'torque_limit': 4000.0}
    doc['plant']['sensor'] = {'position_noise': 5e-5, 'seed': 2}
    path = tmp_path / 'actuated.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    headless = run_headless(parse_scenario(doc, path)).series
    code, out = finish(launch(tmp_path, '--scenario', str(path), '--duration', str(duration)))
    assert code == 0, out
    series = np.load(tmp_path / 'run' / 'report' / 'timeseries.npz')
    np.testing.assert_array_equal(series['t'], headless['t'])
    assert np.abs(headless['tau_applied'] - headless['tau']).max() > 100.0  # (they differ)
    np.testing.assert_allclose(series['tau'], headless['tau'], rtol=1e-9, atol=1e-6)
    # (the last state's applied torque: no step follows it in a bag)
    np.testing.assert_allclose(series['tau_applied'][:-1], headless['tau_applied'][:-1],
                               rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(series['q_measured'], headless['q_measured'], atol=1e-9)
    # The true state came on its own topic: the report's q and errors are the true ones.
    assert np.abs(headless['q_measured'] - headless['q']).max() > 1e-5  # (the noise is there)
    np.testing.assert_allclose(series['q'], headless['q'], atol=1e-9)
    np.testing.assert_allclose(series['qdot'], headless['qdot'], atol=1e-7)
    np.testing.assert_allclose(series['e1'], headless['e1'], atol=1e-9)
    info = check_metadata(tmp_path / 'run' / 'bag')
    counts = {e['topic_metadata']['name']: e['message_count']
              for e in info['topics_with_message_count']}
    assert counts['/sim/true_joint_states'] == counts['/joint_states']


def _wait_for_states(bag_dir: Path, proc: subprocess.Popen[bytes], seconds: float) -> None:
    deadline = time.monotonic() + 60.0
    log = bag_dir.parent / 'logs' / 'recorder.log'
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and '/joint_states' in log.read_text(errors='replace'):
            time.sleep(seconds)
            return
        time.sleep(0.1)
    raise AssertionError('the run did not start recording')


def test_a_realtime_report_draws_every_series_it_has(tmp_path: Path) -> None:
    """A recorded real-time run decimates its introspection (every 10th command): the report
    still draws e1 and e2 at every answered state and the decimated series as the samples it
    has, never an empty axis."""
    from fftsm_tools.figures.runs import FIGURE_DATA

    code, out = finish(launch(tmp_path, '--scenario', 'paper_case1', '--mode', 'realtime',
                              '--duration', '2'))
    assert code == 0, out
    report = tmp_path / 'run' / 'report'
    details = json.loads((report / 'report.json').read_text(encoding='utf-8'))
    states = details['states']
    drawn = np.load(report / FIGURE_DATA)
    points = {key.rsplit('|', 1)[0]: drawn[key].size for key in drawn.files
              if key.endswith('|y')}
    for figure in ('position_error', 'velocity_error', 'torque', 'sliding_variable',
                   'adaptive_estimates', 'position_error_norm', 'velocity_error_norm'):
        lines = {k: n for k, n in points.items() if k.startswith(f'{figure}|')}
        assert lines and all(n >= 2 for n in lines.values()), (figure, lines)
    # e1 from /joint_states and ~/reference at every state of the bag the controller answered,
    # the decimated ~/s (one in ten answers: ten steps apart at least) at every state of the
    # bag it has a sample of, each counted here from the bag's stamps; every drawn point a
    # finite sample.
    # How many states a real-time run answers depends on the machine's load (a loaded machine
    # answered 83 % once, and 58 % at a load average of 9); the benchmarks measure that.
    bag = tmp_path / 'run' / 'bag'
    check_metadata(bag)

    def stamps(topic: str) -> set[int]:
        return {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                for _, m in read_rosbags(bag, topic)}
    state_stamps = stamps('/joint_states')
    answered = stamps('/controller_node/reference') & state_stamps
    sampled = stamps('/controller_node/s') & state_stamps
    assert len(state_stamps) == states
    assert points['position_error|joint 1'] == details['coverage']['e1'] == len(answered)
    assert len(answered) >= 0.25 * states
    assert points['sliding_variable|joint 1'] == len(sampled) >= 0.025 * states
    assert np.diff(sorted(stamps('/controller_node/s'))).min() >= 10 * 1_000_000  # dt: 1 ms
    assert set(points) >= {'adaptive_estimates|c1_sq', 'adaptive_estimates|c3_sq'}
    for key in drawn.files:
        assert np.isfinite(drawn[key]).all(), key
    metrics = json.loads((report / 'metrics.json').read_text(encoding='utf-8'))
    # The metrics' rows: those with e1, e2 and tau (a state whose command did not come in
    # time has e1 and no tau, on a loaded machine).
    with np.load(report / 'timeseries.npz') as npz:
        known = (np.isfinite(npz['e1']).all(axis=1) & np.isfinite(npz['e2']).all(axis=1)
                 & np.isfinite(npz['tau']).all(axis=1))
    assert metrics['samples'] == int(np.count_nonzero(known)) <= details['coverage']['e1']
    assert 'states in the bag' in details['metric_rows']['peak_torque_Nm']


def test_sigint_mid_run_leaves_a_finalised_readable_bag(tmp_path: Path) -> None:
    proc = launch(tmp_path, '--scenario', 'paper_case1', '--duration', '30', '--no-report')
    _wait_for_states(tmp_path / 'run' / 'bag', proc, 1.0)
    proc.send_signal(signal.SIGINT)
    code, out = finish(proc, 60.0)
    assert code == 130, out
    bag = tmp_path / 'run' / 'bag'
    check_metadata(bag)
    states = read_rosbags(bag, '/joint_states')
    assert 10 < len(states) < 30000
    assert len(read_mcap(bag, '/joint_states')) == len(states)
    # Its report says the run was cut short and gives no settling time or final error.
    from fftsm_tools.report import read_bag

    report = read_bag(bag)
    assert report.completeness is not None and report.completeness.interrupted, report.notes
    assert 'of the planned 30.000 s' in report.completeness.interrupted
    assert report.metrics['settling_time_s'] == {'position': None, 'velocity': None}
    assert report.metrics['final_abs_error']['position'] is None
    assert report.metrics['not_computable']['final_abs_error.position'] == \
        'the run was interrupted'
    # Without a report, the run still ends with the summary line of the bag's metrics.
    from fftsm_tools.analysis.summary import summary_line
    from fftsm_tools.report import metrics_document

    last = out.strip().splitlines()[-1]
    assert last == f'fftsm run: {summary_line(metrics_document(report))}; no report (fftsm ' \
        f'report {bag} writes it)', out


def test_an_unrecorded_run_ends_with_the_simulators_missed_steps_and_says_what_it_cannot(
        tmp_path: Path) -> None:
    code, out = finish(launch(tmp_path, '--scenario', 'paper_case1', '--duration', '0.3',
                              '--no-record'))
    assert code == 0, out
    assert not (tmp_path / 'run' / 'bag').exists()
    import re

    log = (tmp_path / 'run' / 'logs' / 'sim.log').read_text()
    (missed,) = re.findall(r'duration reached at t = .*missed_commands (\d+)', log)
    last = out.strip().splitlines()[-1]
    assert last.startswith('fftsm run: settling time not computable, peak torque not '
                           'computable (no bag: --no-record'), out
    assert last.endswith(f'; missed steps {missed}'), out


def test_the_run_summary_says_did_not_settle_and_not_computable_in_words() -> None:
    from fftsm_tools.analysis.summary import summary_line

    metrics = {'settling_time_s': {'position': 0.70712, 'velocity': None},
               'tolerances': {'position_rad': 1e-3, 'velocity_rad_s': 1e-2},
               'peak_torque_Nm': 3112.4, 'missed_steps': 0, 'not_computable': {}}
    assert summary_line(metrics) == ('settling time position 0.707 s, velocity did not settle '
                                     '(tolerance 0.01 rad/s); peak torque 3112 N*m; missed '
                                     'steps 0')
    metrics['not_computable'] = {'settling_time_s.position': 'the bag starts after t = 0',
                                 'peak_torque_Nm': 'the bag starts after t = 0'}
    metrics['missed_steps'] = None
    line = summary_line(metrics)
    assert 'position not computable (the bag starts after t = 0)' in line
    assert 'peak torque not computable' in line and 'missed steps unknown' in line
    assert 'None' not in line


def test_a_controller_crash_is_reported_and_the_bag_is_still_finalised(tmp_path: Path) -> None:
    proc = launch(tmp_path, '--scenario', 'paper_case1', '--duration', '30', '--no-report')
    _wait_for_states(tmp_path / 'run' / 'bag', proc, 0.5)
    params = tmp_path / 'run' / 'params' / 'controller_node.yaml'
    pids = subprocess.run(['pgrep', '-f', str(params)], capture_output=True, text=True)
    assert pids.stdout.split(), 'controller process not found'
    for pid in pids.stdout.split():
        subprocess.run(['kill', '-9', pid], check=False)
    code, out = finish(proc, 90.0)
    assert code == 1, out
    assert 'controller exited with code -9' in out
    assert 'last log lines' in out
    bag = tmp_path / 'run' / 'bag'
    check_metadata(bag)
    assert len(read_rosbags(bag, '/joint_states')) == len(read_mcap(bag, '/joint_states')) > 0


def test_a_run_whose_simulator_never_starts_stops_with_the_reason(tmp_path: Path) -> None:
    """A simulator that waits for more subscribers than will ever come: the launcher gives up
    after --start-timeout instead of waiting forever, names the wait and the logs, exits 1."""
    start = time.monotonic()
    # 12 s: long enough for the simulator to have logged what it waits for on a loaded
    # machine (a start took up to 7.7 s at a load of 4-5; with 4 s this test failed once in
    # such a run, and passed alone).
    code, out = finish(launch(tmp_path, '--scenario', 'paper_case1', '--duration', '1',
                              '--set', 'sim_node.min_subscribers=9', '--start-timeout', '12',
                              '--no-report'))
    assert code == 1, out
    assert 'has not started stepping after 12 s' in out
    assert 'waiting for 9 subscriber(s)' in out  # the simulator's own words, from its log
    assert time.monotonic() - start < 40


@pytest.mark.parametrize(('node', 'setting', 'reason'), [
    ('sim', 'sim_node.cpu_affinity=7',
     'sim_node: cpu_affinity 7: CPUs [7] are not available to this process'),
    ('controller', 'controller_node.joints=[joint_1, thumb]',
     "controller_node: robot description rejected: the robot description lacks the joints "
     "['thumb']"),
])
def test_a_node_that_refuses_its_configuration_ends_the_run_at_once_with_its_reason(
        tmp_path: Path, node: str, setting: str, reason: str) -> None:
    """The launcher accepts these values (their rules hold), the node refuses them at start:
    the simulator exits (CPU 7 is not there), the controller waits for a description that fits
    its joints, which the simulator's never will. Either way the run ends with the node's own
    reason in one line, exit code 2, long before its start timeout; nothing was stepped, so
    neither /tf nor a report is attempted."""
    code, out = finish(launch(tmp_path, '--scenario', 'paper_case1', '--duration', '1',
                              '--set', setting, '--start-timeout', '600'), 300.0)
    lines = out.splitlines()
    assert code == 2, out
    assert len(lines) == 2 and lines[0].startswith('fftsm run: lockstep run of'), out
    assert lines[1].startswith(f'fftsm run: the {node} refused its configuration: {reason}'), out
    # The recorder finalised the bag it had opened. (On a loaded machine the refusal can come
    # while the recorder still imports: stopped so, it opened none, and left none.)
    bag = tmp_path / 'run' / 'bag'
    recorder_log = (tmp_path / 'run' / 'logs' / 'recorder.log').read_text(errors='replace')
    opened = 'recording to' in recorder_log or (bag.exists() and any(bag.iterdir()))
    assert not opened or (bag / 'metadata.yaml').is_file(), recorder_log
