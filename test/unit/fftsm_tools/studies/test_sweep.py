"""``fftsm sweep``: spec validation, the same table in process / local workers / Dask, resume,
failed runs recorded, the Theorem 1 bounds of the surface.

The study of 24 short runs (0.3 s) is computed once per mode; its largest initial error
(10 rad) makes the sampled loop blow up, so every mode also records diverged runs.
"""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from repo_paths import ROOT

from fftsm_controller.law.fixed_time import PAPER_PARAMETERS, ProposedSystem
from fftsm_tools.cli import main
from fftsm_tools.studies.sweep import (
    RESULTS_CSV,
    RUNS_DIR,
    SPEC_YAML,
    SUMMARY_JSON,
    DaskCluster,
    InProcess,
    LocalPool,
    StudyOutcome,
    SweepError,
    executor_for,
    load_study,
    parse_study,
    read_results,
    run_study,
)

STUDY: dict[str, Any] = {
    'study': 'test_study',
    'base': 'paper_case1',
    'duration': 0.3,
    'seed': 0,
    'vary': {
        'initial_error': {'magnitude': {'logspace': [-3, 1, 4]}, 'direction': 'random',
                          'samples': 3, 'about': 'reference'},
        'plant.uncertainty.mass_scale': [1.0, 1.3],
    },
    'metrics': ['settling_time_s.position', 'settling_time_s.velocity', 'peak_torque_Nm',
                'final_abs_error.position'],
}
N_RUNS = 4 * 3 * 2
PAPER_CASE1_Q_D0 = [0.1, 1.1471975511965977, 0.1, 0.8853981633974483, 0.8853981633974483,
                    0.1, 0.6235987755982988]  # q_d(0) of paper_case1 (rad)


def _spec(**changes: Any) -> dict[str, Any]:
    spec = copy.deepcopy(STUDY)
    for key, value in changes.items():
        if value is None:
            spec.pop(key, None)
        else:
            spec[key] = value
    return spec


def _vary(**factors: Any) -> dict[str, Any]:
    return _spec(vary=factors)


@pytest.fixture(scope='module')
def in_process(tmp_path_factory: pytest.TempPathFactory) -> StudyOutcome:
    out = tmp_path_factory.mktemp('in_process')
    return run_study(parse_study(STUDY), out, progress=False, plots=False)


# -- spec validation ---------------------------------------------------------------------------

@pytest.mark.parametrize(('spec', 'match'), [
    (_spec(bogus=1), r"unknown key\(s\) \['bogus'\]"),
    (_spec(base=None), r'base: required key missing'),
    (_spec(base='no_such_scenario'), r"base: unknown scenario 'no_such_scenario'"),
    (_spec(duration=-1.0), r'duration: expected a number > 0 s, got -1.0'),
    (_spec(seed=1.5), r'seed: expected an integer >= 0, got 1.5'),
    (_spec(combine='outer'), r"combine: expected one of \['product', 'zip'\], got 'outer'"),
    (_spec(metrics=['peak_torque']), r"metrics\[0\]: unknown metric 'peak_torque'"),
    (_spec(vary={}), r'vary: expected a non-empty mapping'),
    (_vary(**{'plant.uncertainty.bogus': [1.0, 2.0]}),
     r"vary.plant.uncertainty.bogus: plant.uncertainty.bogus=1.0: not a valid scenario: "
     r".*paper_case1.yaml: plant.uncertainty.bogus: unknown key 'bogus'"),
    (_vary(**{'controller.gains.k_a': [0.8, -1.0]}),
     r'vary.controller.gains.k_a: controller.gains.k_a=-1.0: not a valid scenario: .*'
     r'k_a=-1.0 violates 0 < k_a'),
    (_vary(**{'plant.uncertainty.mass_scale': []}),
     r'vary.plant.uncertainty.mass_scale: expected a non-empty list of values, got \[\]'),
    (_vary(**{'plant.uncertainty.mass_scale': {'grid': []}}),
     r'vary.plant.uncertainty.mass_scale.grid: expected a non-empty list'),
    (_vary(**{'plant.uncertainty.mass_scale': {'logspace': [0, 1]}}),
     r'vary.plant.uncertainty.mass_scale.logspace: expected \[start, stop, num\], got \[0, 1\]'),
    (_vary(**{'plant.uncertainty.mass_scale': {'linspace': [1.0, 2.0, 0]}}),
     r'vary.plant.uncertainty.mass_scale.linspace\[2\]: expected an integer >= 1, got 0'),
    (_vary(**{'plant.uncertainty.mass_scale': {'uniform': [1.0, 2.0]}}),
     r'vary.plant.uncertainty.mass_scale.samples: required for random draws'),
    (_vary(**{'plant.uncertainty.mass_scale': {'uniform': [2.0, 1.0], 'samples': 3}}),
     r'vary.plant.uncertainty.mass_scale.uniform: expected \[low, high\] with low < high'),
    (_vary(**{'plant.uncertainty.mass_scale': {'grid': [1.0], 'samples': 3}}),
     r'vary.plant.uncertainty.mass_scale.samples: only random forms'),
    (_vary(**{'plant.uncertainty.mass_scale': 1.2}),
     r'vary.plant.uncertainty.mass_scale: expected a list of values .* got 1.2'),
    (_vary(**{'plant..mass': [1.0]}), r"vary.plant..mass: 'plant..mass' is not a key path"),
    (_vary(**{'dt.x': [1.0]}), r'vary.dt.x: cannot set dt.x: dt is 0.001, not a mapping'),
    (_vary(**{'plant.initial_state.q[9]': [0.0]}),
     r'vary.plant.initial_state.q\[9\]: plant.initial_state.q\[9\] does not exist'),
    (_vary(**{'plant.uncertainty.mass_scale': [1.1, 1.1]}),
     r'vary: runs 0 and 1 have identical inputs'),
    (_vary(**{'duration': [0.3, 0.4]}),
     r'duration and vary.duration both set duration'),
    (_vary(initial_error={'magnitude': [0.1]}, **{'plant.initial_state.q': [[0.0] * 7]}),
     r'vary.initial_error and vary.plant.initial_state.q both set plant.initial_state.q'),
    (_vary(initial_error={'magnitude': [0.1], 'about': 'zero'}),
     r"vary.initial_error.about: expected 'q0' .* got 'zero'"),
    (_vary(initial_error={'magnitude': [0.1], 'direction': [0.0] * 7}),
     r'vary.initial_error.direction: a direction must not be all zeros'),
    (_vary(initial_error={'magnitude': [0.1], 'direction': [1.0, 2.0]}),
     r'vary.initial_error.direction: expected a list of 7 numbers, got \[1.0, 2.0\]'),
    (_vary(initial_error={'magnitude': [-0.1]}),
     r'vary.initial_error.magnitude\[0\]: expected a magnitude >= 0 rad, got -0.1'),
    (_vary(initial_error={'direction': 'random'}), r'vary.initial_error.magnitude: required'),
    (_vary(initial_error={'magnitude': [0.1], 'direction': 'each_joint', 'samples': 2}),
     r'vary.initial_error.samples: only direction: random takes samples'),
    (_spec(combine='zip'),
     r"combine: zip needs factors with equal numbers of values, got \{'initial_error': 12, "
     r"'plant.uncertainty.mass_scale': 2\}"),
    (_vary(**{'controller.gains.delta': [1e-120], 'controller.gains.beta1': [0.76]}),
     r'vary: run 0 .* is not a valid scenario: .*delta'),
])
def test_a_bad_spec_is_refused_with_the_key_path_and_the_reason(spec: dict[str, Any],
                                                                 match: str) -> None:
    with pytest.raises(SweepError, match=match):
        parse_study(spec)


def test_a_spec_file_error_names_the_file_and_yaml_reads_1e_minus_3_as_a_number(
        tmp_path: Path) -> None:
    path = tmp_path / 'study.yaml'
    path.write_text('study: s\nbase: paper_case1\nvary:\n  plant.uncertainty.mass_scale: '
                    '[1e-3, 2e+0]\n  controller.gains.bogus: [1]\n', encoding='utf-8')
    with pytest.raises(SweepError, match=rf'^{path}: vary.controller.gains.bogus: .*unknown '
                                         r"gain\(s\) \['bogus'\]"):
        load_study(path)
    path.write_text('study: s\nbase: paper_case1\nvary:\n  plant.uncertainty.mass_scale: '
                    '[1e-3, 2e+0]\n', encoding='utf-8')
    study = load_study(path)
    assert [run.inputs['plant.uncertainty.mass_scale'] for run in study.runs] == [1e-3, 2.0]


def test_a_base_scenario_path_is_read_relative_to_the_spec_file(tmp_path: Path) -> None:
    base = yaml.safe_load((ROOT / 'config' / 'scenarios' /
                           'paper_case2.yaml').read_text(encoding='utf-8'))
    (tmp_path / 'scenarios').mkdir()
    (tmp_path / 'scenarios' / 'mine.yaml').write_text(yaml.safe_dump(base), encoding='utf-8')
    path = tmp_path / 'study.yaml'
    path.write_text('study: s\nbase: scenarios/mine.yaml\nvary:\n  duration: [0.1]\n',
                    encoding='utf-8')
    study = load_study(path)
    assert study.base_path == (tmp_path / 'scenarios' / 'mine.yaml').resolve()
    assert study.runs[0].document['plant']['initial_state']['q'] == \
        base['plant']['initial_state']['q']


# -- expansion ---------------------------------------------------------------------------------

def test_the_study_expands_to_the_product_of_its_factors_and_validates_every_run() -> None:
    study = parse_study(STUDY)
    assert len(study.runs) == N_RUNS
    assert study.columns[:5] == ('run', 'id', 'initial_error.magnitude',
                                 'initial_error.direction', 'plant.uncertainty.mass_scale')
    magnitudes = sorted({run.inputs['initial_error.magnitude'] for run in study.runs})
    np.testing.assert_allclose(magnitudes, [1e-3, 10 ** (-5 / 3), 10 ** (-1 / 3), 10.0],
                               rtol=1e-12)
    for run in study.runs:  # about: reference, so ||e1(0)|| is the magnitude itself
        assert run.e1_0_norm == pytest.approx(run.inputs['initial_error.magnitude'], rel=1e-9)
        assert run.document['duration'] == 0.3
        assert run.document['plant']['uncertainty']['mass_scale'] == \
            run.inputs['plant.uncertainty.mass_scale']


def test_the_same_random_directions_are_used_at_every_magnitude() -> None:
    study = parse_study(STUDY)
    offsets: dict[str, set[tuple[float, ...]]] = {}
    q_d0 = np.array(PAPER_CASE1_Q_D0)
    for run in study.runs:
        q0 = np.array(run.document['plant']['initial_state']['q'])
        u = (q0 - q_d0) / run.inputs['initial_error.magnitude']
        offsets.setdefault(run.inputs['initial_error.direction'], set()).add(
            tuple(np.round(u, 6)))
    assert len(offsets) == 3
    assert all(len(directions) == 1 for directions in offsets.values())


def test_random_draws_are_seeded_and_independent_of_the_other_factors() -> None:
    random_factor = {'uniform': [1.0, 1.5], 'samples': 4}
    first = parse_study(_vary(**{'plant.uncertainty.mass_scale': random_factor}))
    again = parse_study(_vary(**{'plant.uncertainty.mass_scale': random_factor}))
    other_seed = parse_study({**_vary(**{'plant.uncertainty.mass_scale': random_factor}),
                              'seed': 1})
    with_more = parse_study(_vary(**{'controller.gains.k_a': [0.8, 1.0],
                                     'plant.uncertainty.mass_scale': random_factor}))

    def draws(study: Any) -> list[float]:
        return list(dict.fromkeys(r.inputs['plant.uncertainty.mass_scale'] for r in study.runs))

    assert draws(first) == draws(again)
    assert draws(first) != draws(other_seed)
    assert draws(first) == draws(with_more)
    assert all(1.0 <= x < 1.5 for x in draws(first))


def test_run_ids_hash_the_inputs_not_the_factor_order() -> None:
    forward = parse_study(_vary(**{'controller.gains.k_a': [0.8, 1.0],
                                   'plant.uncertainty.mass_scale': [1.0, 1.2]}))
    backward = parse_study(_vary(**{'plant.uncertainty.mass_scale': [1.0, 1.2],
                                    'controller.gains.k_a': [0.8, 1.0]}))
    assert {r.run_id for r in forward.runs} == {r.run_id for r in backward.runs}
    assert len({r.run_id for r in forward.runs}) == 4
    shifted = parse_study(_vary(**{'controller.gains.k_a': [0.8, 1.0 + 1e-12],
                                   'plant.uncertainty.mass_scale': [1.0, 1.2]}))
    assert len({r.run_id for r in shifted.runs} & {r.run_id for r in forward.runs}) == 2


def test_zip_pairs_the_values_of_the_factors() -> None:
    study = parse_study({**_vary(**{'controller.gains.k_a': [0.8, 1.0, 1.2],
                                    'controller.gains.k_b': {'linspace': [0.6, 1.0, 3]}}),
                         'combine': 'zip'})
    pairs = [(r.inputs['controller.gains.k_a'], r.inputs['controller.gains.k_b'])
             for r in study.runs]
    assert pairs == [(0.8, 0.6), (1.0, 0.8), (1.2, 1.0)]


def test_the_theorem1_bounds_of_the_surface_halve_the_bound_of_the_paper_reading() -> None:
    # On s = 0 each joint follows eq. (3) with alpha = 2 alpha1, beta = 2 beta1 - 1; eq. (6)
    # then gives exactly half of the bound with (alpha1, beta1) read as (alpha, beta).
    run = parse_study(_spec(duration=None, vary={'duration': [0.1]})).runs[0]
    assert run.sliding_bound is not None and run.reaching_bound is not None
    k1, k2, alpha, beta, s1, s2, s3 = PAPER_PARAMETERS
    surface = ProposedSystem(k1, k2, 2 * alpha, 2 * beta - 1, s1, s2, s3).bound()
    assert run.sliding_bound == pytest.approx(surface, rel=1e-15)
    assert run.sliding_bound == pytest.approx(ProposedSystem(*PAPER_PARAMETERS).bound() / 2,
                                              rel=1e-12)
    # The paper's gamma1, gamma2 equal k_a, k_b, so the reaching-law bound is the same.
    assert run.reaching_bound == pytest.approx(surface, rel=1e-15)
    assert run.sliding_bound + run.reaching_bound == pytest.approx(4.4287, abs=1e-4)


# -- execution ---------------------------------------------------------------------------------

def test_local_workers_and_a_dask_cluster_give_the_same_table(in_process: StudyOutcome,
                                                              tmp_path: Path) -> None:
    from distributed import LocalCluster

    reference = (in_process.out / RESULTS_CSV).read_text(encoding='utf-8')
    pooled = run_study(parse_study(STUDY), tmp_path / 'pool', workers=2, progress=False,
                       plots=False)
    assert pooled.executed == N_RUNS
    assert (tmp_path / 'pool' / RESULTS_CSV).read_text(encoding='utf-8') == reference
    cluster = LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
        dashboard_address=None)
    with cluster:
        on_dask = run_study(parse_study(STUDY), tmp_path / 'dask',
                            dask_address=cluster.scheduler_address, progress=False,
                            plots=False)
    assert on_dask.executed == N_RUNS
    assert (tmp_path / 'dask' / RESULTS_CSV).read_text(encoding='utf-8') == reference
    rows = read_results(tmp_path / 'dask' / RESULTS_CSV)
    assert [int(r['run']) for r in rows] == list(range(N_RUNS))
    assert rows[0]['settling_time_s.position'] != ''  # real numbers, not just empty cells


def test_the_table_is_the_same_whatever_the_workers_and_the_batch_sizes(
        in_process: StudyOutcome, tmp_path: Path) -> None:
    """results.csv byte for byte against the fixture's (in process, batches of 64): one warm
    pool of 2 workers kept for three studies, in batches of 64, 5 (uneven splits) and 1; 3
    workers started by the study, in batches of 4; in process, in batches of 7."""
    reference = (in_process.out / RESULTS_CSV).read_text(encoding='utf-8')
    tables = {}
    with LocalPool(2) as pool:
        for batch in (64, 5, 1):
            pool.batch = batch
            out = tmp_path / f'kept{batch}'
            done = run_study(parse_study(STUDY), out, executor=pool, progress=False,
                             plots=False)
            assert done.executed == N_RUNS
            tables[f'kept pool of 2, batch {batch}'] = (out / RESULTS_CSV).read_text(
                encoding='utf-8')
    for workers, batch in ((3, 4), (1, 7)):
        out = tmp_path / f'w{workers}b{batch}'
        done = run_study(parse_study(STUDY), out, workers=workers, batch=batch,
                         progress=False, plots=False)
        assert done.executed == N_RUNS
        tables[f'{workers} workers, batch {batch}'] = (out / RESULTS_CSV).read_text(
            encoding='utf-8')
    assert {name: table == reference for name, table in tables.items()} == \
        dict.fromkeys(tables, True)


def test_runs_stepped_together_give_the_table_of_runs_stepped_alone(in_process: StudyOutcome,
                                                                    tmp_path: Path) -> None:
    """The fixture steps its runs in batches (the default); one at a time gives the same
    table, diverged runs, their divergences and times included."""
    alone = run_study(parse_study(STUDY), tmp_path / 'alone', progress=False, plots=False,
                      batch=1)
    assert alone.executed == N_RUNS and alone.diverged == in_process.diverged > 0
    assert (tmp_path / 'alone' / RESULTS_CSV).read_text(encoding='utf-8') == \
        (in_process.out / RESULTS_CSV).read_text(encoding='utf-8')
    with pytest.raises(SweepError, match='--batch: expected an integer >= 1, got 0'):
        run_study(parse_study(STUDY), tmp_path / 'zero', batch=0)


def test_a_run_that_blows_up_is_recorded_as_diverged_and_the_study_completes(
        in_process: StudyOutcome) -> None:
    rows = read_results(in_process.out / RESULTS_CSV)
    diverged = [r for r in rows if r['status'] == 'diverged']
    assert in_process.diverged == len(diverged) == 6 and in_process.failed == 0
    assert {float(r['initial_error.magnitude']) for r in diverged} == {10.0}
    assert all(r['error'].startswith('diverged at t = ') for r in diverged)
    assert all(r['settling_time_s.position'] == 'diverged' for r in diverged)
    assert all(0.0 <= float(r['error_time_s']) < 0.3 for r in diverged)  # when (s)
    ok = [r for r in rows if r['status'] == 'ok']
    assert len(ok) == N_RUNS - 6 and all(r['error'] == '' for r in ok)
    stored = json.loads((in_process.out / RUNS_DIR / f'{diverged[0]["id"]}.json').read_text(
        encoding='utf-8'))
    assert stored['status'] == 'diverged'
    assert stored['error'] == stored['divergence']['reason']
    assert stored['divergence']['t_s'] == float(diverged[0]['error_time_s'])
    summary = json.loads((in_process.out / SUMMARY_JSON).read_text(encoding='utf-8'))
    assert summary['runs'] == N_RUNS and summary['failed'] == 0 and summary['diverged'] == 6
    assert summary['errors'] == {}


def test_a_second_invocation_recomputes_nothing(in_process: StudyOutcome) -> None:
    runs_dir = in_process.out / RUNS_DIR
    before = {p.name: p.stat().st_mtime_ns for p in runs_dir.glob('*.json')}
    table = (in_process.out / RESULTS_CSV).read_text(encoding='utf-8')
    again = run_study(parse_study(STUDY), in_process.out, progress=False, plots=False)
    assert (again.executed, again.reused) == (0, N_RUNS)
    assert {p.name: p.stat().st_mtime_ns for p in runs_dir.glob('*.json')} == before
    assert len(before) == N_RUNS
    assert (in_process.out / RESULTS_CSV).read_text(encoding='utf-8') == table


def test_a_missing_run_file_is_recomputed_alone_and_retry_errors_reruns_the_failed(
        in_process: StudyOutcome, tmp_path: Path) -> None:
    out = tmp_path / 'copy'
    (out / RUNS_DIR).mkdir(parents=True)
    for path in (in_process.out / RUNS_DIR).glob('*.json'):
        (out / RUNS_DIR / path.name).write_bytes(path.read_bytes())
    (out / SPEC_YAML).write_bytes((in_process.out / SPEC_YAML).read_bytes())
    study = parse_study(STUDY)
    os.remove(out / RUNS_DIR / f'{study.runs[0].run_id}.json')
    (out / RUNS_DIR / f'{study.runs[1].run_id}.json').write_text('{"truncated', encoding='utf-8')
    partial = run_study(study, out, progress=False, plots=False)
    assert (partial.executed, partial.reused) == (2, N_RUNS - 2)
    assert (out / RESULTS_CSV).read_text(encoding='utf-8') == \
        (in_process.out / RESULTS_CSV).read_text(encoding='utf-8')
    # A diverged run is a result: --retry-errors recomputes only the runs stored as errors.
    assert run_study(study, out, progress=False, plots=False, retry_errors=True).executed == 0
    path = out / RUNS_DIR / f'{study.runs[2].run_id}.json'
    record = json.loads(path.read_text(encoding='utf-8'))
    path.write_text(json.dumps({**record, 'status': 'error'}), encoding='utf-8')
    retried = run_study(study, out, progress=False, plots=False, retry_errors=True)
    assert retried.executed == 1


def test_a_directory_of_another_study_or_of_no_study_is_refused(
        in_process: StudyOutcome, tmp_path: Path) -> None:
    other = parse_study(_spec(study='another_study'))
    with pytest.raises(SweepError, match="holds the study 'test_study', not 'another_study'"):
        run_study(other, in_process.out, progress=False, plots=False)
    foreign = tmp_path / 'foreign'
    foreign.mkdir()
    (foreign / 'notes.txt').write_text('mine')
    with pytest.raises(SweepError, match='is not empty and holds no study'):
        run_study(parse_study(STUDY), foreign, progress=False, plots=False)
    assert [p.name for p in foreign.iterdir()] == ['notes.txt']


def test_the_resolved_spec_lists_every_value(in_process: StudyOutcome) -> None:
    resolved = yaml.safe_load((in_process.out / SPEC_YAML).read_text(encoding='utf-8'))
    assert resolved['study'] == 'test_study' and resolved['combine'] == 'product'
    assert resolved['resolved']['runs'] == N_RUNS
    factor = resolved['resolved']['factors']['initial_error']
    assert len(factor['magnitude']) == 4 and len(factor['direction']) == 3
    assert all(math.isclose(float(np.linalg.norm(u)), 1.0) for u in factor['direction'])


def test_the_cli_runs_a_study_and_writes_table_summary_and_plots(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from matplotlib.figure import Figure

    labels: dict[str, list[str]] = {}
    save = Figure.savefig

    def recording(fig: Figure, path: Any, *args: Any, **kwargs: Any) -> None:
        labels[Path(path).name] = [text for ax in fig.axes
                                   for text in (ax.get_xlabel(), ax.get_ylabel()) if text]
        save(fig, path, *args, **kwargs)

    monkeypatch.setattr(Figure, 'savefig', recording)
    spec = tmp_path / 'study.yaml'
    spec.write_text(yaml.safe_dump({
        'study': 'cli', 'base': 'paper_case1', 'duration': 0.1,
        'vary': {'initial_error': {'magnitude': [0.01, 0.1], 'direction': 'each_joint'},
                 'controller.gains.k_a': [0.8, 1.0]}}), encoding='utf-8')
    out = tmp_path / 'out'
    assert main(['sweep', str(spec), '--out', str(out), '--dry-run']) == 0
    assert json.loads(capsys.readouterr().out)['runs'] == 28
    assert not out.exists()
    assert main(['sweep', str(spec), '--out', str(out), '--quiet', '--workers', '1']) == 0
    printed = json.loads(capsys.readouterr().out)
    assert (printed['runs'], printed['executed']) == (28, 28)
    for name in (RESULTS_CSV, SPEC_YAML, SUMMARY_JSON, 'settling_vs_initial_error.png',
                 'settling_by_initial_error.magnitude.png',
                 'settling_by_initial_error.direction.png',
                 'settling_by_controller.gains.k_a.png'):
        assert (out / name).is_file(), name
    assert {r['initial_error.direction'] for r in read_results(out / RESULTS_CSV)} == \
        {f'joint_{i}' for i in range(1, 8)}
    # Every axis names its unit (the gain's as its schema gives it), or says it holds names.
    from fftsm_controller.law.gains import GAIN_SPECS

    (k_a,) = [g.description for g in GAIN_SPECS if g.name == 'k_a']
    assert labels['settling_by_controller.gains.k_a.png'][0] == \
        f'controller.gains.k_a ({k_a.rsplit("(", 1)[1].rstrip(".)")})' == \
        'controller.gains.k_a (1/s)'
    assert labels['settling_by_initial_error.magnitude.png'][0] == \
        'initial_error.magnitude (rad)'
    assert labels['settling_by_initial_error.direction.png'][0] == \
        'initial_error.direction (a name)'
    assert labels['settling_vs_initial_error.png'][0].endswith('(rad)')
    for name, texts in labels.items():
        assert texts and all(t.endswith(')') for t in texts), (name, texts)
        assert any(t == 'settling time (s)' for t in texts), (name, texts)
    alone = tmp_path / 'alone'
    assert main(['sweep', str(spec), '--out', str(alone), '--quiet', '--no-plots',
                 '--batch', '1']) == 0
    capsys.readouterr()
    assert (alone / RESULTS_CSV).read_text(encoding='utf-8') == \
        (out / RESULTS_CSV).read_text(encoding='utf-8')
    with pytest.raises(SystemExit):
        main(['sweep', str(spec), '--out', str(tmp_path / 'zero'), '--batch', '0'])
    assert '--batch' in capsys.readouterr().err


def test_the_cli_refuses_a_bad_spec_before_running(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / 'study.yaml'
    spec.write_text('study: bad\nbase: paper_case1\nvary:\n  plant.uncertainty.bogus: [1]\n',
                    encoding='utf-8')
    assert main(['sweep', str(spec), '--out', str(tmp_path / 'out')]) == 2
    assert 'vary.plant.uncertainty.bogus' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


class _KillsTheWorker:
    """A run's description that ends the worker process when the run reads it
    (``os._exit`` in the middle of computing its batch): a worker that dies mid-study. (Not
    while the worker unpickles its task: a process that dies holding the pool's queue lock
    hangs the pool, a CPython limit no study could meet in practice.)"""

    def __str__(self) -> str:
        os._exit(3)


def test_a_worker_that_dies_loses_its_batch_and_nothing_else_is_stored(tmp_path: Path) -> None:
    """Every run of the dead worker's batch comes back 'lost' (not stored: the next invocation
    computes it); with a pool broken by the death, so do the batches it had not finished. A
    pool kept for several calls starts new workers for the next one."""
    from fftsm_tools.studies.sweep.runs import RunTask, batch_plan

    study = parse_study(_spec(duration=0.05))
    tasks = [RunTask(r.run_id, r.document, str(study.base_path), study.base_gains,
                     r.batch_group) for r in study.runs]
    doomed = tasks[0]
    tasks[0] = RunTask(doomed.run_id, {**doomed.document, 'description': _KillsTheWorker()},
                       doomed.source, doomed.base_gains, doomed.batch_group)
    with LocalPool(2, batch=4) as pool:
        records = list(pool.run(tasks))
        again = list(pool.run(tasks[1:]))  # the broken pool is replaced
    assert sorted(r['id'] for r in again) == sorted(t.run_id for t in tasks[1:])
    assert not any(r.get('lost') for r in again)
    assert sorted(r['id'] for r in records) == sorted(t.run_id for t in tasks)
    lost = {r['id'] for r in records if r.get('lost')}
    assert all(r['error'].startswith('not computed: the worker failed') for r in records
               if r.get('lost'))
    dead_batch = next(b for b in batch_plan(tasks, 4, 2) if b[0].run_id == doomed.run_id)
    assert {task.run_id for task in dead_batch} <= lost  # at least the dead worker's batch
    assert all(r['metrics'] for r in records if not r.get('lost') and r['status'] == 'ok')


def test_the_options_choose_the_executor() -> None:
    """--workers and --dask pick the executor; never more workers than pending runs, and no
    cluster connection (nor pool) for nothing to compute."""
    assert isinstance(executor_for(1, None, 5), InProcess)
    assert executor_for(1, None, 5).batch == 64 and executor_for(1, None, 5, 8).batch == 8
    pool = executor_for(4, None, 3)
    assert isinstance(pool, LocalPool) and pool.workers == 3
    assert isinstance(executor_for(4, None, 1), InProcess)
    cluster = executor_for(1, 'tcp://127.0.0.1:1', 2)
    assert isinstance(cluster, DaskCluster) and cluster.address == 'tcp://127.0.0.1:1'
    assert isinstance(executor_for(4, 'tcp://127.0.0.1:1', 0), InProcess)


def test_a_batch_in_this_process_reports_how_far_it_has_got() -> None:
    study = parse_study(_spec(duration=0.3, vary={'controller.gains.k_a': [0.8, 1.0, 1.2]}))
    from fftsm_tools.studies.sweep.runs import RunTask

    tasks = [RunTask(r.run_id, r.document, str(study.base_path), study.base_gains,
                     r.batch_group) for r in study.runs]
    seen: list[float] = []
    executor = InProcess()
    executor.progress = seen.append
    records = list(executor.run(tasks))
    assert len(records) == 3 and all(r['status'] == 'ok' for r in records)
    assert seen == pytest.approx([1 / 3, 2 / 3, 1.0])  # every 100 of its 300 steps


def test_every_factor_the_docs_and_the_studies_name_has_a_unit_on_its_axis() -> None:
    """The key paths docs/sweeps.md gives as factors and those of config/studies/ are each
    plotted with a unit; a key of no known unit says so instead of guessing."""
    import re

    from fftsm_tools.studies.sweep.plots import axis_label

    root = ROOT
    docs = (root / 'docs' / 'sweeps.md').read_text(encoding='utf-8')
    section = docs[docs.index('### Factors: key paths'):docs.index('| form | values |')]
    named = set(re.findall(r'`((?:controller|plant|robot)\.[\w.\[\]]+|duration|dt)`',
                           section))
    for spec in (root / 'config' / 'studies').glob('*.yaml'):
        named |= {k for k in yaml.safe_load(spec.read_text(encoding='utf-8'))['vary']
                  if k != 'initial_error'}
    named -= {'plant.uncertainty.bogus'}  # (the docs' example of a key that is refused)
    assert {'controller.gains.k_a', 'plant.initial_state.q[2]', 'dt'} <= named
    for column in sorted(named):
        assert not axis_label(column).endswith('(unit not known)'), column
    assert axis_label('plant.initial_state.q[2]') == 'plant.initial_state.q[2] (rad)'
    assert axis_label('plant.disturbance') == 'plant.disturbance (unit not known)'


@pytest.mark.parametrize('given', [None, 'ACTIVE'])
def test_the_command_lets_openmp_threads_sleep_unless_told_otherwise(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        given: str | None) -> None:
    """Spinning OpenMP threads made batched studies 10-15 times slower on a shared machine
    (docs/sweeps.md): the fftsm command sets OMP_WAIT_POLICY=PASSIVE, and a value the user
    set stays."""
    if given is None:
        monkeypatch.delenv('OMP_WAIT_POLICY', raising=False)
    else:
        monkeypatch.setenv('OMP_WAIT_POLICY', given)
    spec = tmp_path / 'study.yaml'
    spec.write_text(yaml.safe_dump({'study': 'omp', 'base': 'paper_case1', 'duration': 0.1,
                                    'vary': {'controller.gains.k_a': [0.8, 1.0]}}),
                    encoding='utf-8')
    assert main(['sweep', str(spec), '--out', str(tmp_path / 'out'), '--dry-run']) == 0
    capsys.readouterr()
    assert os.environ['OMP_WAIT_POLICY'] == (given or 'PASSIVE')
