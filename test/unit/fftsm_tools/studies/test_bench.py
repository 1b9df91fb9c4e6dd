"""``fftsm bench`` (docs/benchmark.md): tiny benches (2 laws, 2 levels, 2 seeds, 0.3 s runs)
whose outputs are checked against their stored run records and a headless run."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from fftsm_msgs_py.scenario_files import read_scenario
from fftsm_tools.cli import main
from fftsm_tools.studies.bench.perturbations import PERTURBATIONS, fractions, parse_names, run_seed
from fftsm_tools.studies.bench.plots import plot_robustness
from fftsm_tools.studies.bench.report import BENCH_JSON, load, write_outputs
from fftsm_tools.studies.bench.runner import BenchResult, BenchSettings, run_bench

LAWS = ('nfsms', 'linear_boundary_layer')


def _scenario(directory: Path) -> Path:
    """paper_case1 for 0.3 s, started on the reference (so unperturbed runs settle)."""
    _, doc = read_scenario('paper_case1')
    doc['duration'] = 0.3
    doc['plant']['initial_state']['q'] = list(doc['controller']['trajectory']['center'])
    path = directory / 'short.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    return path


def _settings(scenario: Path, seed: int = 0) -> BenchSettings:
    return BenchSettings(LAWS, str(scenario), tuple(PERTURBATIONS), 3, 2, 2, seed, None, 1,
                         None)


def _bench(out: Path, settings: BenchSettings) -> tuple[BenchResult, dict[str, Any]]:
    result = run_bench(settings, out, quiet=True)
    return result, write_outputs(result, out, plots=True)


@pytest.fixture(scope='module')
def bench(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, BenchResult, dict]]:
    root = tmp_path_factory.mktemp('bench')
    scenario = _scenario(root)
    out = root / 'out'
    result, doc = _bench(out, _settings(scenario))
    yield out, result, doc


def _succeeded(record: dict) -> bool:
    """Success written out again from docs/benchmark.md (not the module's function)."""
    m = record['metrics']
    return (record['status'] == 'ok' and m['settling_time_s.position'] is not None
            and m['settling_time_s.position'] <= m['duration_s']
            and m['saturation_count'] <= 0.1 * m['samples'])


def test_the_success_fractions_are_those_of_the_stored_run_records(bench: Any) -> None:
    out, _, doc = bench
    for law in LAWS:
        runs = out / 'runs' / law / 'sensor_noise' / 'runs'
        by_noise: dict[float, list[bool]] = {}
        for path in runs.glob('*.json'):
            record = json.loads(path.read_text(encoding='utf-8'))
            noise = record['scenario']['plant']['sensor']['position_noise']
            by_noise.setdefault(noise, []).append(_succeeded(record))
        entry = doc['laws'][law]['robustness']['sensor_noise']
        assert sorted(by_noise) == pytest.approx(entry['levels'])
        expected = [float(np.mean(by_noise[level])) for level in sorted(by_noise)]
        assert entry['success_fraction'] == pytest.approx(expected)
        assert entry['score'] == pytest.approx(np.mean(expected))
    # the noise reaches the loop: the severe runs' torque varies more than the unperturbed one
    runs = out / 'runs' / 'nfsms' / 'sensor_noise' / 'runs'
    variation = {r['scenario']['plant']['sensor']['position_noise'] > 0:
                 r['metrics']['torque_total_variation_Nm']
                 for r in (json.loads(p.read_text(encoding='utf-8')) for p in runs.glob('*.json'))}
    assert variation[True] > 2 * variation[False]


def test_every_law_is_tuned_under_the_same_budget_and_torque_limit(bench: Any) -> None:
    out, result, doc = bench
    for law in LAWS:
        summary = json.loads((out / 'tune' / law / 'summary.json').read_text(encoding='utf-8'))
        assert summary['trials'] == 3 and summary['law'] == law
        assert summary['torque_limit_Nm'] == list(result.torque_limit)
        base = yaml.safe_load((out / 'bases' / f'{law}.yaml').read_text(encoding='utf-8'))
        assert base['plant']['actuator']['torque_limit'] == list(result.torque_limit)
        assert base['controller']['law'] == law
        assert doc['laws'][law]['tuned'] == summary['best']['feasible']


def test_the_nominal_effort_is_the_sum_of_squared_torques_of_a_headless_run(bench: Any
                                                                           ) -> None:
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    out, _, doc = bench
    series = run_headless(load_scenario(str(out / 'bases' / 'nfsms.yaml'))).series
    t, tau = series['t'], series['tau']
    expected = sum(float(tau[k] @ tau[k]) * (t[k + 1] - t[k]) for k in range(len(t) - 1))
    assert doc['laws']['nfsms']['nominal']['effort'] == pytest.approx(expected, rel=1e-9)
    perf = {law: doc['laws'][law]['performance'] for law in LAWS}
    settled = [law for law in LAWS if doc['laws'][law]['nominal']['settling_time_s'] is not None]
    for name in ('settling_time_s', 'effort', 'torque_variation') if settled else ():
        assert max(perf[law][name] for law in settled) == pytest.approx(1.0)
    for law, p in perf.items():
        parts = [p['settling_time_s'], p['effort'], p['torque_variation']]
        assert p['score'] == pytest.approx(np.mean(parts) if law in settled else 0.0)


def test_the_robustness_curves_draw_the_fractions_of_bench_json(bench: Any,
                                                                tmp_path: Path) -> None:
    out, _, doc = bench
    curves = plot_robustness(load(out / BENCH_JSON), tmp_path / 'curves.png')
    assert (out / 'robustness_curves.png').stat().st_size > 0
    assert (out / 'robustness_heatmap.png').stat().st_size > 0
    assert (out / 'settling_vs_error.png').stat().st_size > 0
    for kind in PERTURBATIONS:
        for law in LAWS:
            x, y = curves[kind][law]
            entry = doc['laws'][law]['robustness'][kind]
            assert x == pytest.approx(entry['levels'])
            assert y == pytest.approx(entry['success_fraction'])


def test_the_same_bench_again_computes_nothing_and_gives_the_same_bench_json(bench: Any
                                                                            ) -> None:
    out, result, doc = bench
    again, doc_again = _bench(out, result.settings)
    assert again.computed == 0
    assert {**doc_again, 'revision': None} == {**doc, 'revision': None}


def _noise_seeds(out: Path, law: str) -> set[int]:
    """The sensor seeds of a law's stored noise runs (0: the run without noise)."""
    runs = (out / 'runs' / law / 'sensor_noise' / 'runs').glob('*.json')
    return {int(json.loads(p.read_text(encoding='utf-8'))['scenario']['plant']['sensor']['seed'])
            for p in runs}


def test_another_seed_draws_other_noise_and_the_deterministic_types_one_run_a_level(
        bench: Any, tmp_path: Path) -> None:
    out, result, doc = bench
    other_out = tmp_path / 'seed1'
    _, other = _bench(other_out, _settings(Path(result.settings.scenario), seed=1))
    for law in LAWS:
        mine, theirs = doc['laws'][law]['robustness'], other['laws'][law]['robustness']
        for kind in ('delay', 'lag', 'disturbance'):  # one column: the seed does not matter
            assert len(mine[kind]['seeds']) == 1 and len(theirs[kind]['seeds']) == 1
            assert mine[kind]['runs'] == 2
        assert mine['sensor_noise']['runs'] == 3  # level 0 once, level 1 a seed
        first = _noise_seeds(out, law) - {0}
        second = _noise_seeds(other_out, law) - {0}
        assert first == {run_seed(0, 'sensor_noise', j) for j in range(2)}
        assert len(second) == 2 and first.isdisjoint(second)
        assert set(mine['sensor_noise']['run_ids'][1]).isdisjoint(
            theirs['sensor_noise']['run_ids'][1])


def test_level_zero_and_the_deterministic_types_do_not_depend_on_the_seed() -> None:
    _, doc = read_scenario('paper_case1')
    for p in PERTURBATIONS.values():
        assert p.value(0.0, 1, doc) == p.value(0.0, 2, doc)
        if not p.seeded:
            assert p.value(0.7, 1, doc) == p.value(0.7, 2, doc)
        else:
            assert p.value(0.7, 1, doc) != p.value(0.7, 2, doc)
    assert PERTURBATIONS['delay'].value(1.0, 0, doc) == round(0.010 / doc['dt'])
    pushes = PERTURBATIONS['pushes'].value(0.5, 3, doc)
    assert np.linalg.norm(pushes[0]['impulse'][:3]) == pytest.approx(0.5 * 50.0)
    assert fractions(3) == [0.0, 0.5, 1.0]


@pytest.mark.parametrize(('words', 'message'), [
    (['--laws', 'nfsms,no_such_law'], 'unknown law'),
    (['--levels', '1'], '--levels'),
    (['--seeds', '0'], '--seeds'),
    (['--perturbations', 'noise'], 'unknown'),
    (['--torque-limit', '-3'], '--torque-limit'),
    (['--scenario', 'no_such_scenario'], 'no_such_scenario'),
])
def test_bad_input_exits_2_with_the_reason(words: list[str], message: str, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    code = main(['bench', '--out', str(tmp_path / 'o'), '--quiet', '--trials', '1', *words])
    assert code == 2
    assert message in capsys.readouterr().err
    with pytest.raises(Exception, match='unknown'):
        parse_names('sensor_noise,bogus')


def test_a_directory_of_another_bench_is_refused(bench: Any, capsys: Any) -> None:
    out, result, _ = bench
    code = main(['bench', '--out', str(out), '--quiet', '--scenario', result.settings.scenario,
                 '--laws', ','.join(LAWS), '--levels', '3', '--seeds', '2', '--trials', '3'])
    assert code == 2
    assert 'other settings' in capsys.readouterr().err


def test_a_dask_cluster_gives_the_same_bench_json_as_this_process(bench: Any,
                                                                   tmp_path: Path) -> None:
    """Tuning rounds and sweeps sent to a Dask scheduler: the same bench, bit for bit."""
    from dataclasses import replace

    from distributed import LocalCluster

    out, result, doc = bench
    cluster = LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
        dashboard_address=None)
    with cluster:
        settings = replace(result.settings, dask=cluster.scheduler_address, workers=1)
        on_dask, doc_dask = _bench(tmp_path / 'dask', settings)
    assert on_dask.computed > 0
    assert {**doc_dask, 'revision': None} == {**doc, 'revision': None}


def test_the_initial_error_study_is_that_of_its_run_records_with_the_theorem1_bound(
        bench: Any, tmp_path: Path) -> None:
    """Each point of settling_vs_error: the settling time and status of the run whose
    ||q0 - q_d(0)|| is that level, recomputed from the stored records; the bound is
    Theorem 1's with the law's tuned gains; the plotted line is those points."""
    from fftsm_controller.law.fixed_time import theorem1_bounds
    from fftsm_tools.scenario import load_scenario
    from fftsm_tools.studies.bench.plots import plot_settling

    out, _, doc = bench
    for law in LAWS:
        ie = doc['laws'][law]['initial_error']
        assert ie['e1_0_norm_rad'] == pytest.approx(np.logspace(-3, 1, 9))
        by_error: dict[float, tuple[Any, str]] = {}
        for path in (out / 'runs' / law / 'initial_error' / 'runs').glob('*.json'):
            record = json.loads(path.read_text(encoding='utf-8'))
            scenario = record['scenario']
            center = np.array(scenario['controller']['trajectory']['center'])
            error = float(np.linalg.norm(np.array(scenario['plant']['initial_state']['q'])
                                         - center))  # (the sinusoid's q_d(0) is its center)
            settled = record['metrics']['settling_time_s.position']
            by_error[round(error, 9)] = (settled if isinstance(settled, float) else None,
                                         record['status'])
        want = [by_error[round(x, 9)] for x in ie['e1_0_norm_rad']]
        assert ie['settling_time_s'] == [w[0] for w in want]
        assert ie['status'] == [w[1] for w in want]
    base = load_scenario(out / 'bases' / 'nfsms.yaml')
    sliding, reaching = theorem1_bounds(base.controller.gains)
    nfsms = doc['laws']['nfsms']['initial_error']
    assert nfsms['theorem1_sliding_bound_s'] == pytest.approx(sliding)
    assert nfsms['theorem1_reaching_bound_s'] == pytest.approx(reaching)
    curves = plot_settling(doc, tmp_path / 'settling.png')
    for law in LAWS:
        ie = doc['laws'][law]['initial_error']
        points = [(x, t) for x, t in zip(ie['e1_0_norm_rad'], ie['settling_time_s'],
                                         strict=True) if t is not None]
        assert curves[law] == ([p[0] for p in points], [p[1] for p in points])
