"""The headless loop end to end: the paper's claim, determinism, scenario validation, the CLI.

The paper-case runs use the real scenario files at their full 5 s: a settling time is "stays in
the band to the end of the run", so a shorter run could report a settling that a later
excursion would undo. Each run takes about a second; the module runs them once.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from fftsm_tools.analysis.metrics import compute_metrics
from fftsm_tools.cli import main
from fftsm_tools.commands.reproduce import PAPER_CASES
from fftsm_tools.headless.loop import RunResult, build_cores, run_headless
from fftsm_tools.scenario import ScenarioError, load_scenario


@pytest.fixture(scope='module')
def paper_runs() -> dict[str, RunResult]:
    return {name: run_headless(load_scenario(name)) for name in PAPER_CASES}


@pytest.mark.slow
def test_all_four_paper_cases_settle_within_one_second(
        paper_runs: dict[str, RunResult]) -> None:
    spread: dict[str, list[float]] = {'position': [], 'velocity': []}
    for name, result in paper_runs.items():
        assert result.scenario.duration == 5.0  # the full scenario, not a shortened one
        for key, t_s in result.metrics['settling_time_s'].items():
            assert t_s is not None and t_s < 1.0, f'{name} {key} settles at {t_s!r} s'
            spread[key].append(t_s)
    for key, values in spread.items():
        print(f'{key} settling time over the four cases: {min(values):.3f} .. '
              f'{max(values):.3f} s')
        assert min(values) < max(values)  # the initial state matters: a real spread


@pytest.mark.slow
def test_two_runs_of_the_same_scenario_give_identical_time_series(
        paper_runs: dict[str, RunResult]) -> None:
    first = paper_runs['paper_case1']
    second = run_headless(load_scenario('paper_case1'))
    assert first.series.keys() == second.series.keys()
    for name, array in first.series.items():
        assert np.array_equal(array, second.series[name]), name
    assert first.metrics == second.metrics


# -- scenario validation -----------------------------------------------------------------------

def _set(path: str, value: Any) -> Any:
    def edit(doc: dict[str, Any]) -> None:
        *parents, key = path.split('.')
        for part in parents:
            doc = doc[part]
        doc[key] = value
    return edit


def _drop(path: str) -> Any:
    def edit(doc: dict[str, Any]) -> None:
        *parents, key = path.split('.')
        for part in parents:
            doc = doc[part]
        del doc[key]
    return edit


@pytest.mark.parametrize('edit, match', [
    (_set('controler', {}), r"unknown key\(s\) \['controler'\]; expected \['name'"),
    (_set('controller.gainz', {}), r"controller: unknown key\(s\) \['gainz'\]"),
    (_set('plant.frobnicate', 1), r"plant\.frobnicate: unknown key 'frobnicate'"),
    (_set('plant.initial_state.omega', 1), r'plant\.initial_state\.omega: unknown key'),
    (_set('dt', -0.001), r'dt: expected a number > 0, got -0\.001'),
    (_set('duration', 'long'), r"duration: expected a number > 0, got 'long'"),
    (_set('controller.gains.beta1', 1.5),
     r'controller\.gains: invalid gains: beta1=1\.5 violates 0\.75 < beta1 < 1'),
    (_set('plant.initial_state.q', [0.0] * 6),
     r'plant\.initial_state\.q: expected a list of 7 finite numbers, got 6'),
    (_set('plant.uncertainty.mass_scale', -1), r'plant\.uncertainty\.mass_scale: expected a '
                                               r'number > 0, got -1'),
    (_set('controller.trajectory.omega', [1, 2]),
     r'controller\.trajectory\.omega: expected 7 finite numbers'),
    (_drop('plant'), r'plant: required key missing'),
    (_drop('controller.trajectory'), r'controller\.trajectory: missing'),
    (_drop('plant.initial_state.q'), r'plant\.initial_state\.q: required key missing'),
])
def test_a_wrong_scenario_file_is_rejected_with_its_key_path_and_reason(
        tmp_path: Path, edit: Any, match: str) -> None:
    document = copy.deepcopy(dict(load_scenario('paper_case1').document))
    edit(document)
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(document), encoding='utf-8')
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario(path)
    assert str(path) in str(info.value)  # the message names the file


# -- the command line --------------------------------------------------------------------------

def test_simulate_writes_the_time_series_and_metrics_that_match_them(tmp_path: Path) -> None:
    out = tmp_path / 'run'
    assert main(['simulate', '--scenario', 'paper_case1', '--out', str(out), '--duration',
                 '1.0', '--no-plots', '--quiet']) == 0
    with np.load(out / 'timeseries.npz') as npz:
        series = {name: npz[name] for name in npz.files}
    for name in ('t', 'q', 'qdot', 'q_d', 'qdot_d', 'tau', 'u_eq', 'u_sw', 'u_ad', 's',
                 'c_hat', 'base_position', 'base_quaternion'):
        assert name in series, name
    assert series['t'].shape == (1001,) and series['t'][-1] == pytest.approx(1.0)
    assert series['q'].shape == (1001, 7) and series['c_hat'].shape == (1001, 3)
    metrics = json.loads((out / 'metrics.json').read_text(encoding='utf-8'))
    assert set(metrics['settling_time_s']) == {'position', 'velocity'}
    for key in ('final_abs_error', 'peak_torque_Nm', 'chattering_index',
                'base_attitude_drift_rad'):
        assert key in metrics, key
    _, sim = build_cores(load_scenario('paper_case1'))
    recomputed = compute_metrics(series['t'], series['e1'], series['e2'], series['tau'],
                                 base_quat_xyzw=series['base_quaternion'],
                                 effort_limit=np.asarray(sim.plant.model.effortLimit)[6:])
    assert {k: v for k, v in metrics.items() if k != 'scenario'} == recomputed
    np.testing.assert_array_equal(series['e1'], series['q'] - series['q_d'])
    np.testing.assert_array_equal(series['tau'],
                                  series['u_eq'] + series['u_sw'] + series['u_ad'])


@pytest.mark.slow
def test_reproduce_writes_the_six_figures_and_the_summaries(tmp_path: Path) -> None:
    out = tmp_path / 'reproduce'
    assert main(['reproduce', '--out', str(out), '--duration', '2', '--quiet']) == 0
    for k in range(1, 7):
        assert len(list(out.glob(f'fig{k}_*.png'))) == 1, k
    # What the figures drew is the runs' series, recomputed here from their timeseries.npz.
    drawn = np.load(out / 'figure_data.npz')
    series = {name: dict(np.load(out / name / 'timeseries.npz')) for name in PAPER_CASES}
    case1 = series[PAPER_CASES[0]]
    for stem, key in (('fig1_position_errors', 'e1'), ('fig2_velocity_errors', 'e2'),
                      ('fig3_torques', 'tau')):
        for j in range(7):
            np.testing.assert_array_equal(drawn[f'{stem}|joint {j + 1}|t'], case1['t'])
            np.testing.assert_array_equal(drawn[f'{stem}|joint {j + 1}|y'], case1[key][:, j])
    for stem, key in (('fig5_position_error_cases', 'e1'), ('fig6_velocity_error_cases', 'e2')):
        for name, run in series.items():
            peak = np.array([max(abs(v) for v in row) for row in run[key]])
            np.testing.assert_array_equal(drawn[f'{stem}|{name}|y'], np.maximum(peak, 1e-12))
    summary = json.loads((out / 'summary.json').read_text(encoding='utf-8'))
    assert sorted(summary['cases']) == list(PAPER_CASES)
    table = (out / 'summary.md').read_text(encoding='utf-8')
    assert all(name in table for name in PAPER_CASES)


def test_compare_runs_every_law_on_the_same_scenario(tmp_path: Path) -> None:
    from fftsm_controller.law.comparison import COMPARISON_LAWS

    out = tmp_path / 'compare'
    assert main(['compare', '--out', str(out), '--duration', '0.3', '--quiet', '--series']) == 0
    document = json.loads((out / 'comparison.json').read_text(encoding='utf-8'))
    assert list(document['laws']) == ['nfsms', *COMPARISON_LAWS]
    assert document['scenario'] == 'paper_case1' and document['duration_s'] == 0.3
    for name, m in document['laws'].items():
        assert m['samples'] == 301 and m['peak_torque_Nm'] > 0.0, name
        assert set(m['second_half']) == {'from_s', 'rms_error', 'chattering_index', 'rms_s'}
        # Table 2's figures, each from the law's own series.
        with np.load(out / name / 'timeseries.npz') as series:
            t, tau, u_ad, s = series['t'], series['tau'], series['u_ad'], series['s']
        k, j = np.unravel_index(np.argmax(np.abs(tau)), tau.shape)
        start = m['transient']
        assert start['peak_torque_t_s'] == t[k] and np.abs(tau).max() == m['peak_torque_Nm']
        assert start['peak_u_ad_share'] == pytest.approx(abs(u_ad[k, j] / tau[k, j]))
        assert start['max_abs_s0'] == np.abs(s[0]).max()
        half = s[t >= m['second_half']['from_s']]
        assert m['second_half']['rms_s'] == pytest.approx(np.sqrt(np.mean(half ** 2)))
    # phi_1 at e1_1 = 1e-3 rad (= delta: the powers themselves), in closed form.
    gains = load_scenario('paper_case1').controller.gains
    e, k_a, k_b = 1e-3, gains.k_a, gains.k_b
    classic = k_a * e ** (2 * gains.alpha1 - 1) + k_b * e ** (2 * gains.beta1 - 1)
    ni = k_a * e + k_b * e ** (2 * gains.beta1 - 1)
    phi = {name: m['surface_phi_rad_s'] for name, m in document['laws'].items()}
    assert phi['classic_fixed_time'] == pytest.approx(classic, rel=1e-12)
    assert phi['ni'] == phi['cao'] == pytest.approx(ni, rel=1e-12)
    assert phi['nfsms'] == phi['nfsms_no_adaptive'] > 5 * phi['ni']
    assert phi['linear_boundary_layer'] is None and phi['computed_torque_pd'] is None
    table = (out / 'comparison.md').read_text(encoding='utf-8')
    assert all(f'| {name} |' in table for name in document['laws'])
    drawn = np.load(out / 'figure_data.npz')  # the three overlays: each law's own series
    for name in document['laws']:
        with np.load(out / name / 'timeseries.npz') as series:
            for stem, key, floor in (('position_error_norm', 'e1', 1e-12),
                                     ('velocity_error_norm', 'e2', 1e-12),
                                     ('torque_norm', 'tau', 1e-6)):
                assert (out / f'{stem}.png').is_file()
                peak = np.array([max(abs(v) for v in row) for row in series[key]])
                np.testing.assert_array_equal(drawn[f'{stem}|{name}|t'], series['t'])
                np.testing.assert_array_equal(drawn[f'{stem}|{name}|y'],
                                              np.maximum(peak, floor))
    assert main(['compare', '--out', str(out), '--laws', 'nfsms,pid', '--quiet']) == 2


def test_compare_runs_a_law_with_the_options_given_as_the_scenario_would(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from fftsm_tools.studies.comparison import with_law

    out = tmp_path / 'compare'
    assert main(['compare', '--out', str(out), '--duration', '0.2', '--quiet', '--no-plots',
                 '--laws', 'computed_torque_pd', '--law-options',
                 'computed_torque_pd={omega: 40}']) == 0
    law = json.loads((out / 'comparison.json').read_text(encoding='utf-8'))['laws'][
        'computed_torque_pd']
    assert law['law_options'] == {'omega': 40}
    scenario = load_scenario('paper_case1').with_duration(0.2)
    direct = run_headless(with_law(scenario, 'computed_torque_pd', {'omega': 40})).metrics
    default = run_headless(with_law(scenario, 'computed_torque_pd')).metrics
    assert law['peak_torque_Nm'] == direct['peak_torque_Nm'] != default['peak_torque_Nm']
    for bad, match in (('computed_torque_pd={bogus: 1}', "unknown option.*'bogus'"),
                       ('nfsms={adaptive: false}', 'LAW one of the laws compared'),
                       ('computed_torque_pd=[1]', 'one mapping per law')):
        capsys.readouterr()
        assert main(['compare', '--out', str(out), '--quiet', '--laws',
                     'computed_torque_pd', '--law-options', bad]) == 2
        err = capsys.readouterr().err
        assert re.search(match, err), err


def test_an_unknown_law_is_rejected_with_its_key_path(tmp_path: Path) -> None:
    from fftsm_tools.scenario import ScenarioError, load_scenario

    doc = dict(load_scenario('paper_case1').document)
    doc['controller'] = {**doc['controller'], 'law': 'pid'}
    path = tmp_path / 'bad_law.yaml'
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError, match=r"controller\.law: unknown control law 'pid'"):
        load_scenario(path)


@pytest.mark.parametrize('n', [7, 3])
def test_a_recorded_sample_lands_in_each_series_under_its_own_name(n: int) -> None:
    """record_sample's one compiled call against the store of each named value in turn."""
    from types import SimpleNamespace

    from fftsm_tools.headless.loop import SERIES, allocate_series, record_sample

    rng = np.random.default_rng(n)
    vectors = ('q_d', 'qdot_d', 'qddot_d', 'e1', 'e2', 'tau', 'u_eq', 'u_sw', 'u_ad', 's')
    values = {name: rng.normal(size=n) for name in ('q', 'qdot', *vectors)}
    values['c_hat'] = rng.normal(size=3)
    pose, twist = rng.normal(size=7 + n), rng.normal(size=6 + n)
    plant = SimpleNamespace(state_views=lambda: (pose, twist))
    ref = SimpleNamespace(**{name: values[name] for name in ('q_d', 'qdot_d', 'qddot_d')})
    out = SimpleNamespace(**{name: values[name] for name in vectors[3:] + ('c_hat',)})
    record = allocate_series(4, n)
    assert list(record.series) == list(SERIES)
    record_sample(record, 2, 0.25, values['q'], values['qdot'], ref, out, plant)
    want = {**values, 't': 0.25, 'disturbance': np.zeros(n), 'base_position': pose[:3],
            'base_quaternion': pose[3:7], 'base_twist': twist[:6],
            # (the loop's own: the applied torque and the measured state)
            'tau_applied': np.zeros(n), 'q_measured': np.zeros(n), 'qdot_measured': np.zeros(n)}
    for name, array in record.series.items():
        np.testing.assert_array_equal(array[2], want[name], err_msg=name)
        assert not array[[0, 1, 3]].any(), name  # the other samples untouched
    record.series['disturbance'][2] = 1.0  # the loop's own store: only its own columns
    np.testing.assert_array_equal(record.series['c_hat'][2], values['c_hat'])
    np.testing.assert_array_equal(record.series['base_position'][2], pose[:3])


def _numba_overloads() -> dict[str, int]:
    """Compiled (or cache-loaded) specializations of every kernel of the project's modules."""
    import sys

    from numba.core.dispatcher import Dispatcher

    counts = {}
    for name, module in list(sys.modules.items()):
        if name.startswith('fftsm') and module is not None:
            for attr, value in vars(module).items():
                if isinstance(value, Dispatcher):
                    counts[f'{name}.{attr}'] = len(value.overloads)
    return counts


def test_no_kernel_compiles_once_the_cores_and_codecs_are_built() -> None:
    """The first steps of a real-time run must not wait for numba: building the cores and the
    codecs compiles (or loads) every kernel the per-step paths of both nodes call."""
    from fftsm_msgs_py.cdr import (
        Float64ArrayWriter,
        JointStateReader,
        JointStateWriter,
        OdometryWriter,
        float64_array_from_bytes,
    )

    scenario = load_scenario('paper_case1')
    controller, sim = build_cores(scenario)
    joints = sim.plant.joint_names
    state_writer, state_reader = JointStateWriter(joints), JointStateReader(joints)
    command_writer, odom_writer = Float64ArrayWriter(len(joints)), OdometryWriter()
    before = _numba_overloads()
    assert before, 'no kernels found: the count would prove nothing'
    for _ in range(3):  # the two nodes' step paths, through the wire formats
        plant = sim.plant
        t_ns, state = state_reader.decode(state_writer.encode(sim.time_ns, plant.q, plant.qdot,
                                                              np.zeros(len(joints))))
        x, v = plant.configuration, plant.base_twist
        odom_writer.encode(t_ns, x[:3], x[3:7], v[:3], v[3:6])
        _, out = controller.update(state.stamp_s, state.q, state.qdot)
        sim.step(float64_array_from_bytes(command_writer.encode(out.tau), len(joints)))
    after = _numba_overloads()
    grown = {name: (before.get(name, 0), count) for name, count in after.items()
             if count != before.get(name, 0)}
    assert not grown, f'kernels compiled while stepping (name: before, after): {grown}'


def test_a_recorded_value_of_the_wrong_size_is_refused() -> None:
    from types import SimpleNamespace

    from fftsm_tools.headless.loop import allocate_series, record_sample

    z = np.zeros(7)
    plant = SimpleNamespace(state_views=lambda: (np.zeros(14), np.zeros(13)))
    ref = SimpleNamespace(q_d=z, qdot_d=z, qddot_d=z)
    out = SimpleNamespace(e1=z, e2=z, tau=np.ones(6), u_eq=z, u_sw=z, u_ad=z, s=z,
                          c_hat=np.zeros(3))
    record = allocate_series(2, 7)
    with pytest.raises(ValueError, match='does not have the size of its series'):
        record_sample(record, 0, 0.0, z, z, ref, out, plant)


def test_each_plant_step_is_reported_once_and_the_progress_bar_reaches_the_steps(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """``on_step(k)`` after each of the run's ``steps`` plant steps, none after the last
    sample; with ``progress`` the bar is told of every step (tqdm, replaced here by a recorder
    of what it is told)."""
    import tqdm

    told: dict[str, Any] = {'updates': []}
    steps: list[int] = []

    class Bar:
        def __init__(self, total: int, **kwargs: Any) -> None:
            told['total'] = total
            self.n = 0

        def update(self, n: int) -> None:
            self.n += n
            # (the step k is reported to on_step after the bar: k + 1 steps are done)
            told['updates'].append((self.n, len(steps) + 1))

        def close(self) -> None:
            told['closed'] = True

    monkeypatch.setattr(tqdm, 'tqdm', Bar)
    # 350 steps: not a multiple of the bar's 100 (it said 100 after the first step, 400 at
    # the end)
    scenario = load_scenario('paper_case1').with_duration(0.35)
    run_headless(scenario, progress=True, on_step=steps.append)
    assert steps == list(range(scenario.steps)) and scenario.steps == 350
    assert told['total'] == 350 and told['closed']
    # The bar shows the steps done, never more, and ends at the total.
    assert told['updates'] == [(100, 100), (200, 200), (300, 300), (350, 350)]


def test_a_run_of_more_than_256_steps_makes_each_plant_step_once() -> None:
    """No step after the last sample of a longer run either (past 256 the step count and the
    last k are two int objects in CPython, as in the runs users make)."""
    scenario = load_scenario('paper_case1').with_duration(0.3)
    steps: list[int] = []
    result = run_headless(scenario, on_step=steps.append)
    assert steps == list(range(scenario.steps)) and scenario.steps == 300
    assert result.series['t'].size == 301


def test_a_sample_too_wide_for_its_record_is_refused() -> None:
    """Values of 7 joints into a record of 3: each value has the size it says, but the row
    ends before they do."""
    from types import SimpleNamespace

    from fftsm_tools.headless.loop import allocate_series, record_sample

    z = np.zeros(7)
    plant = SimpleNamespace(state_views=lambda: (np.zeros(14), np.zeros(13)))
    ref = SimpleNamespace(q_d=z, qdot_d=z, qddot_d=z)
    out = SimpleNamespace(e1=z, e2=z, tau=z, u_eq=z, u_sw=z, u_ad=z, s=z, c_hat=np.zeros(3))
    record = allocate_series(2, 3)
    record.block[1] = 5.0
    with pytest.raises(ValueError, match='does not have the size of its series'):
        record_sample(record, 0, 0.0, z, z, ref, out, plant)
    # Refused before any value went past the row: the compiled kernel does not check its
    # indexing, and the next sample's row follows in the block.
    assert (record.block[1] == 5.0).all()


def test_a_gain_schedule_changes_the_gains_from_its_step_on() -> None:
    """Scheduled at step 0 the change is the scenario with those gains; at step 100 the run is
    the unchanged one up to step 100 and differs from its command there on."""
    from fftsm_tools.scenario import parse_scenario

    base = load_scenario('paper_case1').with_duration(0.2)
    doc = copy.deepcopy(dict(base.document))
    doc['controller'].setdefault('gains', {})['k_a'] = 1.5
    changed = parse_scenario(doc, base.source)
    plain, tuned = run_headless(base).series, run_headless(changed).series
    from_start = run_headless(base, gain_schedule={0: {'k_a': 1.5}}).series
    for name in ('q', 'tau', 's', 'c_hat'):
        np.testing.assert_array_equal(from_start[name], tuned[name], err_msg=name)
    later = run_headless(base, gain_schedule={100: {'k_a': 1.5}}).series
    np.testing.assert_array_equal(later['tau'][:100], plain['tau'][:100])
    np.testing.assert_array_equal(later['q'][:101], plain['q'][:101])
    assert not np.array_equal(later['tau'][100], plain['tau'][100])


def test_the_metrics_of_a_diverged_run_are_those_of_its_samples_before_the_divergence(
        ) -> None:
    """Computed here from the series with compute_metrics itself: mid-run, over every sample
    but the last (the one that tripped the check); at the first sample, nothing to measure."""
    from fftsm_tools.scenario import parse_scenario

    base = load_scenario('paper_case1').with_duration(0.3)
    doc = copy.deepcopy(dict(base.document))
    doc['plant']['disturbance'] = {'type': 'sinusoid', 'amplitude': 3e3, 'omega': 1.0,
                                   'phase_step': 0.0}
    result = run_headless(parse_scenario(doc, base.source))
    assert result.divergence is not None and result.series['t'].size > 10
    s = {name: values[:-1] for name, values in result.series.items()}
    _, sim = build_cores(result.scenario)
    want = compute_metrics(s['t'], s['e1'], s['e2'], s['tau'],
                           base_quat_xyzw=s['base_quaternion'],
                           effort_limit=np.asarray(sim.plant.model.effortLimit)[6:])
    got = dict(result.metrics)
    assert got.pop('settling_time_s') == {'position': 'diverged', 'velocity': 'diverged'}
    assert got.pop('rms_after_settling') == {'position': None, 'velocity': None}
    assert got.pop('divergence') == result.divergence.as_dict()
    assert got == {k: v for k, v in want.items()
                   if k not in ('settling_time_s', 'rms_after_settling')}
    doc['plant']['initial_state']['q'] = [float(x) + 8.0 for x in
                                          doc['plant']['initial_state']['q']]
    first = run_headless(parse_scenario(doc, base.source))
    assert first.series['t'].size == 1 and first.metrics['samples'] == 0
    assert first.metrics['tolerances'] == result.metrics['tolerances'] == want['tolerances']
    for key, value in first.metrics.items():
        if key in ('tolerances', 'divergence', 'samples', 'settling_time_s'):
            continue
        assert value is None or (isinstance(value, dict) and
                                 all(v is None for v in value.values())), key


def test_write_run_keeps_the_series_the_metrics_and_the_scenario_as_given(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``write_run`` into a directory that does not exist yet (nor its parent), then again into
    the same one, with the plots it asks for by default (``plot_run`` of the run's series,
    recorded here: the report's tests check what it draws): the series as run, the metrics with
    the scenario's name, the scenario document in its own key order."""
    import fftsm_tools.figures.runs
    from fftsm_tools.headless.loop import write_run

    plotted: list[tuple[Any, Path]] = []
    monkeypatch.setattr(fftsm_tools.figures.runs, 'plot_run',
                        lambda runs, out: plotted.append((runs, out)))

    scenario = load_scenario('paper_case2').with_duration(0.02)
    result = run_headless(scenario)
    out = tmp_path / 'runs' / 'case2'
    write_run(result, out, plots=False)
    assert not plotted
    with np.load(out / 'timeseries.npz') as npz:
        assert sorted(npz.files) == sorted(result.series)
        for name, values in result.series.items():
            np.testing.assert_array_equal(npz[name], values, err_msg=name)
    metrics = json.loads((out / 'metrics.json').read_text(encoding='utf-8'))
    assert metrics == json.loads(json.dumps({'scenario': scenario.name, **result.metrics}))
    assert list(metrics) == ['scenario', *result.metrics]
    saved = yaml.safe_load((out / 'scenario.yaml').read_text(encoding='utf-8'))
    assert saved == dict(scenario.document)
    assert list(saved) == list(scenario.document)  # (not sorted: the file's own order)
    assert list(saved) != sorted(saved)
    write_run(result, out)
    assert plotted == [({scenario.name: result.series}, out)]
