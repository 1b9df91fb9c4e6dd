"""Runs stepped together (fftsm_tools.headless.batch and the cores' batch paths) against the
same runs stepped alone: every series and metric equal, bit for bit; a failing run leaves the
batch with its own error at its own step; the batch plan of the sweeps. (The law's batch:
test_law_batch.py.)"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from fftsm_controller.nominal import NominalModel
from fftsm_sim.plant import FreeFloatingPlant, PlantBatch
from fftsm_sim.uncertainty import Uncertainty
from fftsm_tools.headless.batch import BATCH_SERIES, batch_key, run_batch
from fftsm_tools.headless.loop import run_headless
from fftsm_tools.scenario import Scenario, load_scenario, parse_scenario
from fftsm_tools.studies.sweep.runs import RunTask, batch_plan

BASE = load_scenario('paper_case1').with_duration(0.4)


def _variant(q_offset: float = 0.0, law: str = 'nfsms', duration: float = 0.4,
             **changes: Any) -> Scenario:
    """paper_case1 with its initial state moved by ``q_offset`` rad on every joint and the
    given ``controller.<key>`` / ``plant.<key>`` / ``gains.<name>`` changes."""
    doc = copy.deepcopy(dict(BASE.document))
    doc['duration'] = duration
    state = doc['plant']['initial_state']
    state['q'] = [float(x) + q_offset for x in state['q']]
    doc['controller']['law'] = law
    for key, value in changes.items():
        section, _, name = key.partition('__')
        if section == 'gains':
            doc['controller'].setdefault('gains', {})[name] = value
        else:
            doc[section][name] = value
    return parse_scenario(doc, BASE.source)


VARIANTS = [
    _variant(),
    _variant(0.05, gains__gamma1=2.5, gains__eps_n=0.5),
    _variant(-0.2, law='nfsms_no_adaptive'),
    _variant(0.3, plant__disturbance={'type': 'constant', 'values': [1.5] * 7}),
    _variant(0.1, controller__trajectory={'type': 'sinusoid', 'center': [0.2] * 7,
                                          'amplitude': 0.1, 'omega': 2.0}),
    _variant(0.0, controller__c_hat0=[0.5, 0.01, 0.001]),
]


def _each_as_its_single_run(scenarios: list[Scenario]) -> list[tuple[Any, Any]]:
    """``run_batch(scenarios)`` with every run's :data:`BATCH_SERIES` checked equal, bit for
    bit, to its single run's; the (batch run, single run) pairs."""
    pairs = [(run, run_headless(scenario))
             for scenario, run in zip(scenarios, run_batch(scenarios), strict=True)]
    for run, single in pairs:
        for name in BATCH_SERIES:
            np.testing.assert_array_equal(run.series[name], single.series[name], err_msg=name)
    return pairs


def test_a_batch_of_runs_gives_each_run_its_single_series_and_metrics_bit_for_bit() -> None:
    runs = run_batch(VARIANTS)
    assert len(runs) == len(VARIANTS)
    for scenario, run in zip(VARIANTS, runs, strict=True):
        single = run_headless(scenario)
        assert run.error is None and run.steps_done == scenario.steps
        for name in BATCH_SERIES:
            np.testing.assert_array_equal(run.series[name], single.series[name], err_msg=name)
        assert run.metrics == single.metrics
    # The runs differ (the test would pass trivially on copies of one run).
    assert len({float(r.series['tau'][-1, 0]) for r in runs}) == len(runs)


def _raised(scenario: Scenario) -> tuple[BaseException, int]:
    """The error the single run raises and the plant steps it made first."""
    reached = [0]

    def on_step(k: int) -> None:
        reached[0] = k + 1

    with pytest.raises(Exception) as caught:
        run_headless(scenario, on_step=on_step)
    return caught.value, reached[0]


def test_a_run_that_diverges_leaves_the_batch_with_the_series_and_divergence_of_its_single_run(
        ) -> None:
    # At the first sample (a position error beyond the bound), the second (a torque beyond
    # it) and mid-run (a disturbance growing from 0 that the gains cannot hold).
    blowing = [_variant(8.0), _variant(1.2, gains__gamma1=3.0),
               _variant(0.0, plant__disturbance={'type': 'sinusoid', 'amplitude': 3e3,
                                                 'omega': 1.0, 'phase_step': 0.0})]
    batch = [VARIANTS[0], blowing[0], VARIANTS[1], blowing[1], blowing[2]]
    runs = run_batch(batch)
    for scenario, run in zip(blowing, (runs[1], runs[3], runs[4]), strict=True):
        single = run_headless(scenario)
        assert single.divergence is not None and run.error is None
        assert run.divergence == single.divergence
        assert run.steps_done == single.series['t'].size - 1
        for name in BATCH_SERIES:  # (NaN where the law gave nothing, in both)
            np.testing.assert_array_equal(run.series[name], single.series[name])
        assert run.metrics == single.metrics
    assert {run.divergence.t for run in (runs[1], runs[3], runs[4])
            if run.divergence is not None} == {0.0, 0.001, 0.149}
    for scenario, run in zip(VARIANTS[:2], (runs[0], runs[2]), strict=True):
        single = run_headless(scenario)
        np.testing.assert_array_equal(run.series['q'], single.series['q'])
        assert run.metrics == single.metrics and run.divergence is None


def test_a_run_whose_gains_break_the_law_leaves_the_batch_with_its_own_error() -> None:
    broken = _variant(0.1, gains__eps_n=1e-200)  # (admissible; 2 eps_n^2 underflows to 0)
    runs = run_batch([VARIANTS[0], broken])
    error, steps = _raised(broken)
    run = runs[1]
    assert run.error is not None and run.metrics is None and run.divergence is None
    assert (type(run.error), str(run.error)) == (type(error), str(error))
    assert run.steps_done == steps
    assert runs[0].metrics == run_headless(VARIANTS[0]).metrics
    # Its series hold the samples before the failing one: none (the law fails at its first,
    # whose row the batch had begun to record).
    assert steps == 0
    assert {name: values.shape[0] for name, values in run.series.items()} == {
        name: 0 for name in BATCH_SERIES}


def test_what_can_share_a_batch() -> None:
    key = batch_key(VARIANTS[0])
    assert key is not None and all(batch_key(s) == key for s in VARIANTS)
    assert batch_key(_variant(law='cao')) is None
    assert batch_key(_variant(duration=0.5)) != key
    assert batch_key(_variant(plant__uncertainty={'mass_scale': 1.3})) != key
    assert batch_key(_variant(plant__integrator='semi_implicit_euler')) != key
    for pair in ([VARIANTS[0], _variant(duration=0.5)], [_variant(duration=0.5), VARIANTS[0]]):
        with pytest.raises(ValueError, match='do not share a batch key'):  # (either order)
            run_batch(pair)
    assert run_batch([]) == []


def test_the_batch_plan_groups_runs_by_key_and_cuts_each_group_into_even_batches() -> None:
    def task(i: int, scenario: Scenario) -> RunTask:
        return RunTask(f'run{i}', scenario.document, str(BASE.source), BASE.controller.gains)

    same = [task(i, VARIANTS[i % len(VARIANTS)]) for i in range(10)]
    other = [task(10 + i, _variant(plant__uncertainty={'mass_scale': 1.3})) for i in range(3)]
    alone = task(20, _variant(law='cao'))
    tasks = [same[0], other[0], *same[1:5], alone, *other[1:], *same[5:]]
    plan = batch_plan(tasks, batch=4, workers=1)
    assert [[t.run_id for t in b] for b in plan] == [
        ['run0', 'run1', 'run2', 'run3'], ['run4', 'run5', 'run6'], ['run7', 'run8', 'run9'],
        ['run10', 'run11', 'run12'], ['run20']]
    two = batch_plan(same, batch=64, workers=2)
    assert [len(b) for b in two] == [5, 5]
    assert [len(b) for b in batch_plan(same, batch=1, workers=2)] == [1] * 10


@pytest.mark.parametrize('workers', [1, 2, 3])
def test_every_worker_gets_as_many_runs_in_the_fewest_batches_within_the_cap(
        workers: int) -> None:
    """Over group sizes and caps: every run once, in study order; no batch above the cap;
    sizes within one of each other; as many batches as the smallest count (searched) that
    keeps to the cap and is a multiple of the workers (or one run a batch)."""
    gains = BASE.controller.gains
    for runs in (1, 2, 5, 64, 130, 512):
        tasks = [RunTask(f'run{i}', {}, None, gains, 'one group') for i in range(runs)]
        for batch in (1, 2, 7, 64, 1000):
            plan = batch_plan(tasks, batch, workers)
            sizes = [len(b) for b in plan]
            assert [t for b in plan for t in b] == tasks
            assert max(sizes) <= batch and max(sizes) - min(sizes) <= 1
            fewest = min(k for k in range(1, runs + 1) if k >= math.ceil(runs / batch)
                         and (k % workers == 0 or k == runs))
            assert len(plan) == fewest, (runs, batch, sizes)


def test_nominal_batch_terms_are_its_terms_row_by_row() -> None:
    model = NominalModel.from_urdf_string(BASE.robot.urdf)
    rng = np.random.default_rng(9)
    q = rng.normal(size=(5, 7))
    qdot = rng.normal(size=(5, 7))
    H0, C0qdot = (np.array(x) for x in model.batch_terms(q, qdot))
    for r in range(5):
        H, C = model.terms(q[r], qdot[r])
        np.testing.assert_array_equal(H0[r], H)
        np.testing.assert_array_equal(C0qdot[r], C)
        one = [np.array(x) for x in model.batch_terms(q[r:r + 1], qdot[r:r + 1])]  # a batch
        np.testing.assert_array_equal(one[0][0], H)  # shrunk to one
        np.testing.assert_array_equal(one[1][0], C)


def test_plant_batch_rows_step_as_their_own_plants() -> None:
    urdf = BASE.robot.urdf
    uncertainty = Uncertainty(mass_scale=1.2)
    template = FreeFloatingPlant(urdf, uncertainty)
    rng = np.random.default_rng(4)
    plants = [FreeFloatingPlant(urdf, uncertainty) for _ in range(3)]
    batch = PlantBatch(template, 3)
    for r, plant in enumerate(plants):
        q, qdot = rng.normal(size=7), rng.normal(size=7)
        plant.reset(q, qdot, rng.normal(size=6) if r == 1 else None)
        batch.reset(r, q, qdot, plant.base_twist if r == 1 else None)
    for k in range(20):
        if k == 10:
            batch.keep([2, 0])
            plants = [plants[2], plants[0]]
        tau = rng.normal(size=(len(plants), 7)) * 20
        d = rng.normal(size=(len(plants), 7))
        batch.step(tau, d, 1e-3)
        for r, plant in enumerate(plants):
            plant.step(tau[r], d[r], 1e-3)
            np.testing.assert_array_equal(batch.X[r], plant.configuration)
            np.testing.assert_array_equal(batch.V[r], plant.velocity)
    np.testing.assert_array_equal(batch.q, [p.q for p in plants])
    np.testing.assert_array_equal(batch.qdot, [p.qdot for p in plants])


def test_the_accelerations_on_two_threads_change_nothing() -> None:
    one = run_batch(VARIANTS[:4])
    two = run_batch(VARIANTS[:4], threads=2)
    for a, b in zip(one, two, strict=True):
        for name in BATCH_SERIES:
            np.testing.assert_array_equal(a.series[name], b.series[name], err_msg=name)


def test_a_study_keeps_only_the_metrics_inputs_and_gets_the_same_metrics() -> None:
    """Also with an actuated run among them (whose applied torque is not kept)."""
    runs = [*VARIANTS[:3], _variant(0.05, plant__actuator={'delay_steps': 1})]
    full = run_batch(runs)
    lean = run_batch(runs, series=False)
    for a, b in zip(full, lean, strict=True):
        assert sorted(b.series) == sorted(['t', 'e1', 'e2', 'tau', 'base_quaternion'])
        for name in b.series:
            np.testing.assert_array_equal(a.series[name], b.series[name])
        assert a.metrics == b.metrics


def test_the_study_names_each_runs_batch_group_as_the_plan_would() -> None:
    from fftsm_tools.studies.sweep import parse_study
    from fftsm_tools.studies.sweep.runs import batch_group

    study = parse_study({'study': 's', 'base': 'paper_case1', 'duration': 0.1,
                         'vary': {'plant.uncertainty.mass_scale': [1.0, 1.3],
                                  'controller.law': ['nfsms', 'cao']}})
    groups = [run.batch_group for run in study.runs]
    assert groups[0] == batch_group(parse_scenario(study.runs[0].document, BASE.source))
    assert len({g for g in groups if g is not None}) == 2 and groups.count(None) == 2


def test_a_run_can_share_a_batch_exactly_when_its_law_has_batch_kernels() -> None:
    """batch_key decides by the law's name (BATCHABLE_LAWS: no law built at study parse
    time); batchable by the law built. They agree on every law there is."""
    from fftsm_controller.law.batch import BATCHABLE_LAWS, batchable
    from fftsm_controller.law.comparison import COMPARISON_LAWS

    built = []
    for law in ('nfsms', *COMPARISON_LAWS):
        scenario = _variant(law=law)
        assert (batch_key(scenario) is not None) == batchable(
            scenario.controller.make_law(scenario.robot.n)), law
        built += [law] if batch_key(scenario) is not None else []
    assert tuple(built) == BATCHABLE_LAWS


def test_each_plant_step_of_a_batch_is_reported_once() -> None:
    """``on_step(k)`` after each of the batch's plant steps, as the single run reports them:
    none after the last sample."""
    steps: list[int] = []
    run_batch(VARIANTS[:2], on_step=steps.append)
    assert steps == list(range(VARIANTS[0].steps)) and VARIANTS[0].steps == 400


def test_a_batch_records_what_an_actuator_gives_at_the_last_sample_as_the_single_run() -> None:
    """At the last sample no step follows: both loops record what the joints would get over the
    next one (a copy of the actuator applies the command), for runs that did not diverge."""
    # (300 steps: past 256, the step count and the last k are two int objects, as in a study)
    runs = [_variant(0.0, duration=0.3, plant__actuator={'delay_steps': 1, 'lag_s': 0.002}),
            _variant(0.05, duration=0.3, plant__actuator={'friction': {'viscous': 0.5}}),
            _variant(0.1, duration=0.3)]
    for k, (scenario, run) in enumerate(zip(runs, run_batch(runs), strict=True)):
        single = run_headless(scenario)
        assert single.divergence is None and run.divergence is None
        np.testing.assert_array_equal(run.series['tau_applied'], single.series['tau_applied'])
        last_applied, last_tau = run.series['tau_applied'][-1], run.series['tau'][-1]
        # (the actuators change the command; without one the joints get it as it is)
        assert np.array_equal(last_applied, last_tau) == (k == 2), k


def test_runs_refused_by_the_law_or_gone_non_finite_end_a_batch_as_their_single_runs() -> None:
    """A finite state the law refuses (4 rad off, with a k_a of 1e308 that overflows its
    torque) and a state gone non-finite (a 1e300 N*m disturbance) end their runs with their
    single runs' divergence and series, the errors of the refused sample included; a healthy
    run beside them goes on."""
    far = _variant(4.0, duration=0.05, gains__k_a=1e308)
    blown = _variant(0.0, duration=0.05,
                     plant__disturbance={'type': 'constant', 'values': [1e300] * 7})
    healthy = _variant(0.0, duration=0.05)
    pairs = _each_as_its_single_run([far, healthy, blown])
    for run, single in pairs:
        assert run.error is None
        assert (run.divergence is None) == (single.divergence is None)
        if run.divergence is not None and single.divergence is not None:  # (NaN values: as text)
            assert run.divergence.as_dict() == single.divergence.as_dict()
    runs = [run for run, _ in pairs]
    assert runs[0].divergence is not None and np.isnan(runs[0].series['tau']).all()
    np.testing.assert_array_equal(runs[0].series['e1'][0], far.plant.q0 - run_headless(
        healthy).series['q_d'][0])  # (q - q_d: 4 rad off, where q + q_d is not)
    assert runs[2].divergence is not None and runs[2].divergence.kind == 'not finite'
    assert runs[1].divergence is None and runs[1].steps_done == healthy.steps


def test_a_batch_of_one_run_is_its_single_run() -> None:
    ((run, single),) = _each_as_its_single_run([VARIANTS[1]])
    assert run.metrics == single.metrics


def test_a_batch_whose_every_run_has_a_sensor_gives_each_its_single_run() -> None:
    """Every run measured (no run without a sensor beside them): each law sees its own
    measured state, as in its single run."""
    runs = [_variant(q, duration=0.1, plant__sensor={'position_noise': 1e-4,
                                                     'velocity_noise': 1e-3, 'seed': seed})
            for q, seed in ((0.0, 1), (0.05, 2))]
    for run, _ in _each_as_its_single_run(runs):
        assert not np.array_equal(run.series['q_measured'], run.series['q'])


def test_actuated_runs_keep_their_actuators_when_every_run_has_one_or_another_run_ends() -> None:
    """Every run with an actuator (none without beside them), and one with viscous friction
    (it reads qdot) going on after another ends mid-run: each as its single run."""
    friction = {'friction': {'viscous': 0.5}}
    every = [_variant(0.0, duration=0.1, plant__actuator={'delay_steps': 1}),
             _variant(0.05, duration=0.1, plant__actuator=friction)]
    ends = [_variant(0.0, duration=0.2, plant__disturbance={
                'type': 'sinusoid', 'amplitude': 3e3, 'omega': 1.0, 'phase_step': 0.0}),
            _variant(0.05, duration=0.2, plant__actuator=friction)]
    _each_as_its_single_run(every)
    (_, ended), _ = _each_as_its_single_run(ends)
    assert ended.divergence is not None  # (it does end mid-run)


def test_a_batch_whose_every_run_is_pushed_gives_each_its_single_run() -> None:
    """Every run with a push (none without beside them), at different times and links: each
    gets its own push, as in its single run."""
    def pushed(at: float, link: str) -> dict[str, Any]:
        return {**BASE.document['plant']['disturbance'],
                'pushes': [{'time': at, 'link': link, 'impulse': [2.0, 0.0, 1.0]}]}

    for times in ((0.03, 0.06), (0.03, 0.03)):  # (and every run at once)
        runs = [_variant(q, duration=0.1, plant__disturbance=pushed(at, link))
                for q, at, link in zip((0.0, 0.05), times, ('link_4', 'link_2'), strict=True)]
        pairs = _each_as_its_single_run(runs)
        unpushed = run_headless(_variant(0.0, duration=0.1)).series['q']
        assert not np.array_equal(pairs[0][0].series['q'], unpushed)  # (the push moves it)


def _tight(q_offset: float, bound: float) -> Scenario:
    """``_variant(q_offset, duration=0.05)`` with a position bound of ``bound`` rad."""
    doc = copy.deepcopy(dict(_variant(q_offset, duration=0.05).document))
    doc['divergence'] = {'max_position_error_rad': bound}
    return parse_scenario(doc, BASE.source)


def test_a_run_beyond_its_own_position_bound_keeps_the_torque_the_law_gave() -> None:
    """A state the law still answers, beyond the run's own (tight) position bound, alone and
    in the very step another run goes non-finite: the batch records the law's outputs at that
    sample and ends the run there, as its single run does (a NaN torque there is the record of
    a state the law refused)."""
    blown = _variant(0.0, duration=0.05,
                     plant__disturbance={'type': 'constant', 'values': [1e300] * 7})
    k = run_headless(blown).series['t'].size - 1  # (the sample it went non-finite at)
    peak = np.abs(run_headless(_variant(0.1, duration=0.05)).series['e1']).max(axis=1)
    assert 0 < k and peak[:k].max() < peak[k]  # (a bound between trips it at k exactly)
    for batch, tight in (([_tight(0.1, 1e-3), _variant(duration=0.05)], 0),
                         ([blown, _tight(0.1, (peak[:k].max() + peak[k]) / 2)], 1)):
        run, single = _each_as_its_single_run(batch)[tight]
        assert run.divergence is not None and run.divergence == single.divergence
        assert run.divergence.kind == 'position error' and run.steps_done > 0  # (mid-run)
        assert np.isfinite(run.series['tau'][-1]).all()
    assert run.steps_done == k
