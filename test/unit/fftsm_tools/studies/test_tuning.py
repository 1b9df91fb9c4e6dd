"""``fftsm tune`` (docs/tuning.md): the search space from the schema, a trial's outcome and
constraints, the study (repeatable, resumable, the same on workers), its outputs and plots,
and a tuned scenario through the nodes."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from repo_paths import DATA

from fftsm_controller.law.comparison import LinearBoundaryLayerGains
from fftsm_controller.law.gains import GAIN_SPECS, SPECS_BY_NAME, Gains
from fftsm_tools.errors import ToolsError
from fftsm_tools.headless.loop import run_headless
from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.scenario import load_scenario, parse_scenario
from fftsm_tools.studies.tuning.evaluators import DaskEvaluator, InProcessEvaluator, PoolEvaluator
from fftsm_tools.studies.tuning.space import LAWS, search_space
from fftsm_tools.studies.tuning.study import (
    OBJECTIVES,
    TuneSettings,
    best_trial,
    document_digest,
    run_tune,
    trial_document,
)
from fftsm_tools.studies.tuning.trials import (
    DIVERGED_VIOLATION,
    TrialOutcome,
    TrialTask,
    evaluate_trials,
)

ROBOTS = DATA / 'robots'


# --- the space -------------------------------------------------------------------------------

def test_the_default_space_of_the_proposed_law_is_the_schemas_tuned_gains_with_their_ranges(
        ) -> None:
    space = search_space('nfsms', n=6)
    tuned = [spec for spec in GAIN_SPECS if spec.search is not None and spec.search.tuned]
    expected = [spec.name if not spec.per_joint else f'{spec.name}[{i}]'
                for spec in tuned for i in range(6 if spec.per_joint else 1)]
    assert [d.name for d in space.dimensions] == expected
    for dim in space.dimensions:
        spec = SPECS_BY_NAME[dim.gain]
        assert spec.search is not None
        assert (dim.low, dim.high, dim.log) == (spec.search.low, spec.search.high,
                                                spec.search.log)
        assert dim.default == (1.0 if spec.per_joint else spec.default)
        # every point of the range is admissible by the schema's own rule
        assert spec.check(dim.low) and spec.check(dim.high)
    assert [d.name for d in search_space('nfsms').dimensions][-2:] == ['k_joint[*]',
                                                                       'gamma_joint[*]']


def test_every_search_range_of_the_schema_lies_inside_its_admissible_range() -> None:
    for spec in GAIN_SPECS:
        assert spec.search is not None, spec.name
        assert spec.check(spec.search.low) and spec.check(spec.search.high), spec.name
        assert spec.search.low < spec.search.high


def test_a_vector_gain_is_searched_element_by_element_and_assembled_back() -> None:
    space = search_space('nfsms', {'search': {'eta': [0.01, 10.0]}, 'fixed': {'eps_n': 0.05}})
    assert [d.name for d in space.dimensions] == ['eta[0]', 'eta[1]', 'eta[2]']
    values = space.controller_values({'eta[0]': 0.1, 'eta[1]': 0.2, 'eta[2]': 0.3})
    assert values == {'eps_n': 0.05, 'eta': [0.1, 0.2, 0.3]}
    assert Gains.paper().replace(values).eta == (0.1, 0.2, 0.3)


def test_the_baselines_search_their_own_gains_records_and_the_per_joint_scales() -> None:
    space = search_space('linear_boundary_layer')
    assert space.target == 'law_options'
    assert [d.name for d in space.dimensions] == ['lam', 'K', 'phi', 'k_joint[*]',
                                                  'gamma_joint[*]']
    assert [d.default for d in space.dimensions] == [LinearBoundaryLayerGains().lam,
                                                     LinearBoundaryLayerGains().K,
                                                     LinearBoundaryLayerGains().phi, 1.0, 1.0]
    assert [d.name for d in search_space('computed_torque_pd').dimensions] == [
        'kp', 'kd', 'k_joint[*]']
    assert {law for law in LAWS} >= {'nfsms', 'computed_torque_pd', 'cao'}


def test_a_baselines_inertia_scaled_gains_reach_its_diagonal_gains(tmp_path: Path) -> None:
    """--per-joint inertia for the boundary-layer law: lam_i = lam (m_i/m_max)^-p, K_i = K
    (m_i/m_max)^-p' in the law a trial's scenario builds, its options under law_options and
    the scales under controller.gains (also in the node's parameters file)."""
    import numpy as np

    from fftsm_tools.studies.tuning.outputs import node_parameters
    from fftsm_tools.studies.tuning.space import joint_inertias
    from fftsm_tools.studies.tuning.study import TrialRecord

    base = load_scenario('paper_case1')
    m = np.array(joint_inertias(base))
    space = search_space('linear_boundary_layer', n=7, per_joint='inertia', inertia=tuple(m))
    assert [d.name for d in space.dimensions] == ['lam', 'K', 'phi', 'k_joint^p',
                                                  'gamma_joint^p']
    point = {'lam': 3.0, 'K': 2.0, 'phi': 0.1, 'k_joint^p': 0.5, 'gamma_joint^p': 0.25}
    doc = trial_document(base.document, space, point)
    assert doc['controller']['law_options'] == {'lam': 3.0, 'K': 2.0, 'phi': 0.1}
    law = parse_scenario(doc).controller.make_law(7)
    np.testing.assert_allclose(law.kappa, (m / m.max()) ** -0.5, rtol=1e-12)
    np.testing.assert_allclose(law.rho, (m / m.max()) ** -0.25, rtol=1e-12)
    record = TrialRecord(0, point, space.controller_values(point), None)  # type: ignore[arg-type]
    params = node_parameters(tmp_path / 's.yaml', space, record)['controller_node'][
        'ros__parameters']
    assert params['law'] == 'linear_boundary_layer'
    np.testing.assert_allclose(params['k_joint'], law.kappa, rtol=1e-12)
    assert 'lam' not in params  # (the options are the scenario file's)


@pytest.mark.parametrize('user, match', [
    ({'search': {'lam': [1, 2]}}, "does not read a gain 'lam'"),
    ({'search': {'beta1': [0.5, 0.9]}}, 'leaves the admissible range.*0.75 < beta1 < 1'),
    ({'search': {'gamma3': [10.0, 1.0]}}, 'must be below'),
    ({'search': {'gamma3': [0.0, 1.0]}}, 'log scale needs low > 0'),
    ({'search': {'k_a': [1, 2]}, 'fixed': {'k_a': 1.0}}, 'both searched and fixed'),
    ({'fixed': {'alpha1': 0.5}}, 'alpha1=0.5 violates'),
    ({'other': 1}, 'unknown key'),
])
def test_a_space_file_that_leaves_the_schema_is_refused_with_the_reason(user: dict,
                                                                         match: str) -> None:
    with pytest.raises(ToolsError, match=match):
        search_space('nfsms', user)


def test_a_trial_document_puts_the_gains_where_the_law_reads_them() -> None:
    base = load_scenario('paper_case1').document
    space = search_space('linear_boundary_layer', {'search': ['lam', 'K', 'phi']})
    doc = trial_document(base, space, {'lam': 3.0, 'K': 2.0, 'phi': 0.1})
    assert doc['controller']['law'] == 'linear_boundary_layer'
    scenario = parse_scenario(doc)
    assert scenario.controller.make_law(7).gains == LinearBoundaryLayerGains(3.0, 2.0, 0.1)
    space7 = search_space('nfsms', n=7)
    point = {d.name: d.default * 2 for d in space7.dimensions}
    point['gamma_joint[3]'] = 5.0
    gains = parse_scenario(trial_document(base, space7, point)).controller.gains
    assert gains.gamma3 == 2 * SPECS_BY_NAME['gamma3'].default
    assert gains.gamma_joint == (2.0, 2.0, 2.0, 5.0, 2.0, 2.0, 2.0)
    assert gains.k_joint == (2.0,) * 7


# --- a trial ----------------------------------------------------------------------------------

def _short(name: str = 'paper_case1', duration: float = 0.3) -> dict:
    doc = dict(load_scenario(name).document)
    doc['duration'] = duration
    return doc


def test_a_trials_outcome_is_the_metrics_of_its_headless_run() -> None:
    base = _short()
    space = search_space('nfsms', n=7)
    params = space.defaults()
    doc = trial_document(base, space, params)
    limit = (1e4,) * 7
    [outcome] = evaluate_trials([TrialTask(0, doc, None, limit)])
    result = run_headless(parse_scenario(doc))
    m = result.metrics
    assert outcome['status'] == 'ok'
    assert outcome['settling_time_s'] == m['settling_time_s']['position']
    assert outcome['final_error_rad'] == m['final_abs_error']['position']
    assert outcome['peak_torque_Nm'] == m['peak_torque_Nm']
    peak = np.abs(result.series['tau']).max(axis=0)
    assert outcome['peak_torque_ratio'] == pytest.approx((peak / 1e4).max(), rel=1e-15)
    assert outcome['torque_total_variation_Nm'] == m['torque_total_variation_Nm']


def test_trials_stepped_together_give_their_single_outcomes() -> None:
    base = _short(duration=0.2)
    space = search_space('nfsms', n=7)
    rng = np.random.default_rng(0)
    tasks = []
    for i in range(3):
        params = {d.name: float(np.exp(rng.uniform(np.log(d.low), np.log(d.high))))
                  for d in space.dimensions}
        tasks.append(TrialTask(i, trial_document(base, space, params), None, (1e4,) * 7))
    together = evaluate_trials(tasks)
    alone = [evaluate_trials([task])[0] for task in tasks]
    assert together == alone


def test_a_trial_that_blows_up_is_a_diverged_outcome_and_infeasible() -> None:
    base = _short(duration=0.5)
    space = search_space('nfsms', {'search': {'gamma1': [4000.0, 5000.0]},
                                   'fixed': {'alpha2': 3.0, 'gamma3': 5000.0}})
    doc = trial_document(base, space, {'gamma1': 5000.0})
    [outcome] = evaluate_trials([TrialTask(0, doc, None, (1e4,) * 7)])
    assert outcome['status'] == 'diverged'
    judged = TrialOutcome(outcome)
    assert not judged.feasible
    late = outcome['stopped_at_s'] / outcome['duration_s']
    assert 0.0 <= late < 1.0
    assert judged.constraints()[0] == DIVERGED_VIOLATION * (2.0 - late)
    later = TrialOutcome({**outcome, 'stopped_at_s': outcome['duration_s'] * (late + 1) / 2})
    assert DIVERGED_VIOLATION < later.violation < judged.violation  # later is closer


def test_the_constraints_say_what_makes_a_trial_infeasible() -> None:
    ok = {'status': 'ok', 'settling_time_s': 0.5, 'final_error_rad': 1e-4,
          'peak_torque_ratio': 0.8, 'peak_torque_Nm': 80.0, 'duration_s': 3.0,
          'torque_total_variation_Nm': 10.0}
    assert TrialOutcome(ok).feasible and TrialOutcome(ok).violation == 0.0
    over = {**ok, 'peak_torque_ratio': 1.25}
    assert TrialOutcome(over).constraints() == (0.0, 0.0, pytest.approx(np.log10(1.25)))
    unsettled = {**ok, 'settling_time_s': None, 'final_error_rad': 1e-1}
    assert TrialOutcome(unsettled).constraints()[1] == pytest.approx(2.0)
    assert TrialOutcome(unsettled).objectives(OBJECTIVES) == [3.0, 80.0, 10.0]


# --- the study ---------------------------------------------------------------------------------

def _settings(scenario_doc: dict, sampler: str = 'tpe', seed: int = 3) -> TuneSettings:
    space = search_space('nfsms', n=7)
    return TuneSettings('short', document_digest(scenario_doc), space, (1e4,) * 7,
                        OBJECTIVES[:1], sampler, seed, 4)


def _summary(result: object) -> list[tuple]:
    return [(t.number, t.params, t.outcome.values) for t in result.trials]  # type: ignore


def test_a_seeded_study_is_repeatable_and_the_same_on_workers(tmp_path: Path) -> None:
    base = _short(duration=0.2)
    settings = _settings(base)
    first = run_tune(settings, base, None, tmp_path / 'a', 10, InProcessEvaluator(), 4)
    again = run_tune(settings, base, None, tmp_path / 'b', 10, InProcessEvaluator(), 4)
    pool = PoolEvaluator(2)
    try:
        pooled = run_tune(settings, base, None, tmp_path / 'c', 10, pool, 4)
    finally:
        pool.close()
    from distributed import LocalCluster

    cluster = LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
        dashboard_address=None)
    with cluster:
        dask = DaskEvaluator(cluster.scheduler_address)
        try:
            on_dask = run_tune(settings, base, None, tmp_path / 'e', 10, dask, 4)
        finally:
            dask.close()
    assert _summary(on_dask) == _summary(first)
    assert len(first.trials) == 10
    assert first.trials[0].params == settings.space.defaults()  # trial 0: the law's gains
    assert _summary(first) == _summary(again) == _summary(pooled)
    other = run_tune(_settings(base, seed=4), base, None, tmp_path / 'd', 10,
                     InProcessEvaluator(), 4)
    assert _summary(other) != _summary(first)


def test_an_interrupted_study_resumes_and_repeats_no_finished_trial(tmp_path: Path) -> None:
    base = _short(duration=0.2)
    # (random search: a resumed sampler starts its draws anew, so only the queue can bring the
    # unfinished points back; TPE may propose them again from the same history by itself)
    settings = _settings(base, sampler='random')

    left: list[dict] = []  # the gains of the round the interruption left unfinished

    class Interrupting(InProcessEvaluator):
        rounds = 0

        def evaluate(self, tasks):  # type: ignore[no-untyped-def]
            self.rounds += 1
            if self.rounds == 2:
                left.extend(task.document['controller']['gains'] for task in tasks)
                raise KeyboardInterrupt
            return super().evaluate(tasks)

    out = tmp_path / 'study'
    cut = run_tune(settings, base, None, out, 10, Interrupting(), 4)
    assert cut.interrupted and len(cut.trials) == 4
    counted = []
    gains = []

    class Counting(InProcessEvaluator):
        def evaluate(self, tasks):  # type: ignore[no-untyped-def]
            counted.extend(task.number for task in tasks)
            gains.extend(task.document['controller']['gains'] for task in tasks)
            return super().evaluate(tasks)

    resumed = run_tune(settings, base, None, out, 10, Counting(), 4)
    assert not resumed.interrupted and len(resumed.trials) == 10
    assert resumed.run_now == 6
    first_four = {t.number for t in cut.trials}
    assert first_four.isdisjoint(counted)  # no finished trial ran again
    # the points the interruption left unfinished are the first ones run on resuming
    assert len(left) == 4 and gains[:4] == left
    with pytest.raises(ToolsError, match='differ in seed'):
        run_tune(_settings(base, sampler='random', seed=9), base, None, out, 10,
                 InProcessEvaluator(), 4)


def test_the_best_trial_is_the_feasible_one_that_settles_first_else_the_closest() -> None:
    from fftsm_tools.studies.tuning.study import TrialRecord

    def record(number: int, **values: object) -> TrialRecord:
        base = {'status': 'ok', 'settling_time_s': None, 'final_error_rad': 1e-2,
                'peak_torque_ratio': 0.5, 'peak_torque_Nm': 5.0, 'duration_s': 1.0,
                'torque_total_variation_Nm': 1.0}
        return TrialRecord(number, {}, {}, TrialOutcome({**base, **values}))

    trials = [record(0, final_error_rad=1e-1), record(1, final_error_rad=3e-3),
              record(2, status='diverged', reason='x')]
    assert best_trial(trials, OBJECTIVES[:1]).number == 1  # type: ignore[union-attr]
    trials += [record(3, settling_time_s=0.9, final_error_rad=1e-4),
               record(4, settling_time_s=0.4, final_error_rad=1e-4, peak_torque_ratio=1.5),
               record(5, settling_time_s=0.6, final_error_rad=1e-4)]
    assert best_trial(trials, OBJECTIVES[:1]).number == 5  # type: ignore[union-attr]


# --- the command -------------------------------------------------------------------------------

def _tune(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(fftsm_argv('tune', *args), env=ros_env(), capture_output=True,
                          text=True, stdin=subprocess.DEVNULL, timeout=300)


def _short_arm6(tmp_path: Path) -> Path:
    """arm6 under the disturbance for 0.3 s, as a scenario file of its own."""
    scenario = tmp_path / 'short.yaml'
    doc = yaml.safe_load((ROBOTS / 'arm6_disturbed.yaml').read_text())
    doc['duration'] = 0.3
    doc['robot']['urdf'] = str(ROBOTS / 'arm6.urdf')
    scenario.write_text(yaml.safe_dump(doc))
    return scenario


def test_tune_writes_a_scenario_and_node_parameters_that_reproduce_its_best_trial(
        tmp_path: Path) -> None:
    scenario = _short_arm6(tmp_path)
    out = tmp_path / 'tuned'
    proc = _tune(str(scenario), '--out', str(out), '--trials', '12', '--round', '6',
                 '--torque-limit', '1e5', '--seed', '1')
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['trials'] == 12
    assert proc.stdout.strip() == summary['summary']
    rows = list(csv.DictReader((out / 'trials.csv').open()))
    assert len(rows) == 12
    assert summary['feasible'] == sum(row['feasible'] == 'True' for row in rows)
    assert summary['diverged'] == sum(row['status'] != 'ok' for row in rows)
    best = summary['best']
    tuned = load_scenario(out / 'scenario.yaml')
    gains = tuned.controller.gains.as_dict()
    for name, value in best['gains'].items():
        assert gains[name] == (tuple(value) if isinstance(value, list) else value)
    metrics = run_headless(tuned).metrics
    assert metrics['settling_time_s']['position'] == best['outcome']['settling_time_s']
    assert metrics['final_abs_error']['position'] == best['outcome']['final_error_rad']
    node = yaml.safe_load((out / 'controller_node.yaml').read_text())
    params = node['controller_node']['ros__parameters']
    assert Path(params['scenario']) == (out / 'scenario.yaml').resolve()
    assert {k: params[k] for k in best['gains']} == best['gains']
    # the plots' data are the trials'
    pareto = np.load(out / 'pareto.npz')
    ok = [row for row in rows if row['status'] == 'ok']
    assert sorted(pareto['trial'].tolist()) == sorted(int(row['trial']) for row in ok)
    conv = np.load(out / 'convergence.npz')
    assert conv['trial'].tolist() == list(range(12))


def test_tune_refuses_bad_input_in_one_line(tmp_path: Path) -> None:
    (tmp_path / 'other').mkdir()
    (tmp_path / 'other' / 'x.txt').write_text('x')
    for args, match in [
        (('paper_case1', '--out', str(tmp_path / 'other')), 'holds no fftsm tune study'),
        (('paper_case1', '--out', str(tmp_path / 'o'), '--law', 'pid'), 'unknown law'),
        (('paper_case1', '--out', str(tmp_path / 'o'), '--torque-limit', '1,2'),
         'one number > 0 or 7'),
        (('nope', '--out', str(tmp_path / 'o')), 'nope'),
        (('paper_case1', '--out', str(tmp_path / 'o'), '--trials', '0'), '--trials'),
    ]:
        proc = _tune(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and match in lines[0], (args, proc.stderr)


def test_list_space_prints_the_space_of_the_law() -> None:
    proc = _tune('--list-space', '--law', 'computed_torque_pd')
    assert proc.returncode == 0, proc.stderr
    names = [line.split()[0] for line in proc.stdout.splitlines()[2:]]
    assert names == ['kp', 'kd', 'k_joint[*]']


@pytest.mark.ros
def test_a_lockstep_run_of_a_tuned_scenario_equals_its_headless_run(tmp_path: Path) -> None:
    from bag_helpers import joint_states_of, once_per_stamp

    scenario = _short_arm6(tmp_path)
    out = tmp_path / 'tuned'
    proc = _tune(str(scenario), '--out', str(out), '--trials', '6', '--round', '6',
                 '--torque-limit', '1e5', '--no-plots', '--quiet')
    assert proc.returncode == 0, proc.stderr
    tuned = load_scenario(out / 'scenario.yaml')
    assert tuned.controller.gains != load_scenario(scenario).controller.gains
    run = tmp_path / 'run'
    proc2 = subprocess.run(
        fftsm_argv('run', '--quiet', '--no-report', '--out', str(run), '--scenario',
                   str(out / 'scenario.yaml')),
        env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL, timeout=180)
    assert proc2.returncode == 0, proc2.stdout.decode(errors='replace')
    headless = run_headless(tuned)
    stamps, q, _ = once_per_stamp(joint_states_of(run / 'bag'))
    # One state a step, none lost (a lockstep re-send counted once).
    np.testing.assert_array_equal(stamps, np.round(headless.series['t'] * 1e9))
    assert q.shape == headless.series['q'].shape
    assert np.abs(q - headless.series['q']).max() <= 1e-9


def test_inertia_scaled_per_joint_gains_give_the_lighter_joints_the_larger_scales() -> None:
    from fftsm_tools.studies.tuning.space import inertia_scales, joint_inertias

    scenario = load_scenario(ROBOTS / 'arm6_disturbed.yaml')
    m = joint_inertias(scenario)
    assert len(m) == 6 and all(x > 0 for x in m)
    space = search_space('nfsms', n=6, per_joint='inertia', inertia=m)
    names = [d.name for d in space.dimensions]
    assert names[-2:] == ['k_joint^p', 'gamma_joint^p']
    point = {**space.defaults(), 'k_joint^p': 0.5, 'gamma_joint^p': 0.25}
    values = space.controller_values(point)
    top = max(m)
    assert values['k_joint'] == pytest.approx([(top / x) ** 0.5 for x in m], rel=1e-15)
    assert values['gamma_joint'] == pytest.approx([(top / x) ** 0.25 for x in m], rel=1e-15)
    assert inertia_scales(m, 0.0) == [1.0] * 6  # p = 0: the paper's scalar law
    order = np.argsort(m)
    assert list(np.argsort(values['k_joint'])) == list(order[::-1])
    none = search_space('nfsms', n=6, per_joint='none')
    assert not any(d.gain in ('k_joint', 'gamma_joint') for d in none.dimensions)
    with pytest.raises(ToolsError, match='needs 6 inertias'):
        search_space('nfsms', n=6, per_joint='inertia', inertia=m[:3])
