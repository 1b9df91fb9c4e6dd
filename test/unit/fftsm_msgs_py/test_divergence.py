"""A run that diverges is a result (fftsm_msgs_py.divergence; docs/faults.md): the per-step
check against the check of the recorded series, every command's line and exit status, the
study records, and a lockstep ``fftsm run`` against its headless run."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from repo_paths import DATA

from fftsm_msgs_py.divergence import (
    EXIT_DIVERGED,
    Divergence,
    DivergenceBounds,
    DivergenceCheck,
    check_series,
    effort_limits,
    parse_bounds,
)
from fftsm_msgs_py.errors import InterfaceError
from fftsm_tools.headless.loop import RunResult, build_cores, run_headless
from fftsm_tools.scenario import Scenario, ScenarioError, load_scenario, parse_scenario

DATA = DATA / 'robots'
DIVERGES = DATA / 'arm6_diverges.yaml'


def _scenario(**changes: Any) -> Scenario:
    """arm6_diverges.yaml with top-level keys or ``plant.disturbance`` fields changed."""
    doc = yaml.safe_load(DIVERGES.read_text(encoding='utf-8'))
    doc['plant']['disturbance'].update(changes.pop('disturbance', {}))
    doc.update(changes)
    return parse_scenario(doc, DIVERGES)


def _series_check(result: RunResult) -> Divergence | None:
    s, scenario = result.series, result.scenario
    controller, _ = build_cores(scenario)
    joints = controller.nominal.joint_names
    return check_series(s['t'], s['q'], s['qdot'], s['e1'], s['tau'], joints,
                        effort_limits(controller.nominal.model, joints), scenario.divergence)


@pytest.mark.parametrize('changes', [
    {},  # the torque leaves 100 x 500 N*m
    {'disturbance': {'amplitude': 20.0}},  # a joint goes more than pi from its reference
    {'divergence': {'torque_factor': 1.0}},  # a scenario's own, tighter bound
])
def test_the_series_check_finds_the_sample_the_per_step_check_stopped_the_run_at(
        changes: dict[str, Any]) -> None:
    result = run_headless(_scenario(**changes))
    divergence = result.divergence
    assert divergence is not None
    assert result.series['t'][-1] == divergence.t  # the series end with the sample that tripped
    assert _series_check(result) == divergence
    # ... and the samples before it trip nothing.
    before = {name: values[:-1] for name, values in result.series.items()}
    assert _series_check(RunResult(result.scenario, before, {})) is None


def test_the_first_bound_crossed_stops_the_run_and_the_metrics_are_those_of_the_samples_before(
        ) -> None:
    default = run_headless(_scenario())
    tight = run_headless(_scenario(divergence={'torque_factor': 1.0}))
    assert default.divergence is not None and tight.divergence is not None
    assert tight.divergence.t < default.divergence.t
    assert (default.divergence.kind, tight.divergence.kind) == ('torque', 'torque')
    tau = default.series['tau'][:-1]
    assert default.metrics['peak_torque_Nm'] == float(np.abs(tau).max())
    assert default.metrics['samples'] == default.series['t'].size - 1
    assert default.metrics['settling_time_s'] == {'position': 'diverged',
                                                  'velocity': 'diverged'}
    assert default.metrics['divergence'] == default.divergence.as_dict()
    # Within the bound the same run goes on: the first samples are the same numbers.
    k = tight.series['t'].size
    np.testing.assert_array_equal(tight.series['q'], default.series['q'][:k])


def test_a_state_not_finite_or_far_out_trips_and_a_joint_without_limit_has_no_torque_bound(
        ) -> None:
    check = DivergenceCheck(('a', 'b'), np.array([10.0, 0.0]), DivergenceBounds(1.0, 2.0))
    zero = np.zeros(2)
    nan = check.state(0.5, np.array([0.0, np.nan]), zero, zero)
    assert nan is not None and (nan.kind, nan.quantity, nan.joint) == ('not finite',
                                                                       'position', 'b')
    assert nan.line() == 'diverged at t = 0.500 s: joint b position nan rad (not finite)'
    far = check.state(0.5, np.array([0.0, -1.5]), zero, zero)
    assert far is not None and (far.joint, far.value, far.unit) == ('b', -1.5, 'rad')
    assert far.line() == 'diverged at t = 0.500 s: joint b position error -1.5 rad (bound 1 rad)'
    assert check.sample(0.5, zero, np.array([20.0, 1e300])) is None  # 2 x 10 N*m; no limit
    over = check.sample(0.5, zero, np.array([20.5, 0.0]))
    assert over is not None and (over.kind, over.joint, over.bound) == ('torque', 'a', 20.0)
    assert Divergence.from_fields(over.fields()) == over


def test_bounds_are_validated_like_every_other_scenario_key() -> None:
    assert parse_bounds({'max_position_error_rad': 2}) == DivergenceBounds(2.0, 100.0)
    with pytest.raises(InterfaceError, match=r'divergence\.torque_factor: expected a finite '
                       r'number > 0, got -1'):
        parse_bounds({'torque_factor': -1})
    with pytest.raises(ScenarioError, match=r"divergence: unknown key\(s\) \['bogus'\]"):
        _scenario(divergence={'bogus': 1.0})


def test_the_paper_cases_are_far_from_the_bounds() -> None:
    for name in ('paper_case1', 'paper_case2'):
        result = run_headless(load_scenario(name, 1.0))
        assert result.divergence is None and 'divergence' not in result.metrics
        limit = DivergenceBounds().torque_factor * 1e4
        assert np.abs(result.series['tau']).max() < limit / 100
        assert np.abs(result.series['e1']).max() < DivergenceBounds().max_position_error / 10


# --- the commands -----------------------------------------------------------------------------


def _main(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    from fftsm_tools.cli import main

    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_simulate_stops_says_the_line_keeps_its_outputs_and_exits_3(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    headless = run_headless(load_scenario(DIVERGES))
    assert headless.divergence is not None
    code, out, err = _main(['simulate', '--scenario', str(DIVERGES), '--out',
                            str(tmp_path / 'sim'), '--quiet', '--no-plots'], capsys)
    assert code == EXIT_DIVERGED == 3
    assert err.strip().splitlines() == [f'fftsm simulate: {headless.divergence.line()}']
    assert 'Traceback' not in out + err
    metrics = json.loads((tmp_path / 'sim' / 'metrics.json').read_text(encoding='utf-8'))
    assert metrics['divergence']['t_s'] == headless.divergence.t
    assert metrics['settling_time_s']['position'] == 'diverged'
    with np.load(tmp_path / 'sim' / 'timeseries.npz') as series:
        np.testing.assert_array_equal(series['q'], headless.series['q'])
    marker = json.loads((tmp_path / 'sim' / '.fftsm-output.json').read_text(encoding='utf-8'))
    assert marker['complete'] is True


def test_compare_lists_a_diverged_law_and_exits_3(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _main(['compare', '--scenario', str(DIVERGES), '--laws', 'nfsms',
                            '--out', str(tmp_path / 'cmp'), '--quiet', '--no-plots'], capsys)
    headless = run_headless(load_scenario(DIVERGES))
    assert headless.divergence is not None
    assert code == 3 and f'fftsm compare: nfsms: {headless.divergence.line()}' in err
    assert '| nfsms | diverged | diverged |' in out
    doc = json.loads((tmp_path / 'cmp' / 'comparison.json').read_text(encoding='utf-8'))
    assert doc['laws']['nfsms']['peak_torque_Nm'] == headless.metrics['peak_torque_Nm']


def test_reproduce_says_which_case_diverged_and_exits_3(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    import fftsm_tools.scenario as scenario_module

    # Bounds that the paper's 3 kN*m start torque crosses: every case stops at t = 0.
    monkeypatch.setattr(scenario_module, 'parse_bounds',
                        lambda _doc: DivergenceBounds(torque_factor=0.01))
    code, out, err = _main(['reproduce', '--duration', '0.01', '--quiet',
                            '--out', str(tmp_path / 'rep')], capsys)
    assert code == 3
    lines = [line for line in err.splitlines() if 'diverged at t = 0.000 s' in line]
    assert [line.split(':')[1].strip() for line in lines] == [
        'paper_case1', 'paper_case2', 'paper_case3', 'paper_case4']
    assert '| paper_case1 | diverged | diverged | n/a | n/a | n/a |' in out


def test_a_study_records_a_diverged_run_with_its_divergence_batched_or_not(
        tmp_path: Path) -> None:
    from fftsm_tools.studies.sweep import load_study, run_study
    from fftsm_tools.studies.sweep.results import RESULTS_CSV, RUNS_DIR, read_results

    spec = tmp_path / 'study.yaml'
    spec.write_text(yaml.safe_dump({
        'study': 'diverges', 'base': str(DIVERGES),
        'vary': {'plant.disturbance.amplitude': [0.5, 10.0, 2.0]}}), encoding='utf-8')
    outcomes = [run_study(load_study(spec), tmp_path / name, progress=False, plots=False,
                          batch=batch) for name, batch in (('one', 1), ('batched', 8))]
    tables = [(o.out / RESULTS_CSV).read_text(encoding='utf-8') for o in outcomes]
    assert tables[0] == tables[1]
    rows = read_results(outcomes[0].out / RESULTS_CSV)
    assert [r['status'] for r in rows] == ['ok', 'diverged', 'ok']
    assert outcomes[0].diverged == 1 and outcomes[0].failed == 0
    headless = run_headless(_scenario(disturbance={'amplitude': 10.0}))
    assert headless.divergence is not None
    record = json.loads((outcomes[1].out / RUNS_DIR / f'{rows[1]["id"]}.json').read_text(
        encoding='utf-8'))
    assert record['divergence'] == headless.divergence.as_dict()
    assert record['metrics']['peak_torque_Nm'] == headless.metrics['peak_torque_Nm']
    assert rows[1]['settling_time_s.position'] == 'diverged'


# --- through the nodes ------------------------------------------------------------------------


@pytest.mark.ros  # (the stack through fftsm run: the ROS loops run it)
def test_a_lockstep_run_that_diverges_ends_with_the_headless_line_and_its_report_says_it(
        tmp_path: Path) -> None:
    from ros_helpers import finish, launch

    headless = run_headless(load_scenario(DIVERGES))
    divergence = headless.divergence
    assert divergence is not None
    code, out = finish(launch(tmp_path, '--scenario', str(DIVERGES), '--no-tf'), 180.0)
    assert code == 3, out
    assert out.strip().splitlines()[-1] == f'fftsm run: {divergence.line()}', out
    assert 'Traceback' not in out
    report = tmp_path / 'run' / 'report'
    metrics = json.loads((report / 'metrics.json').read_text(encoding='utf-8'))
    assert Divergence.from_dict(metrics['divergence']) == divergence
    assert metrics['settling_time_s'] == {'position': 'diverged', 'velocity': 'diverged'}
    assert metrics['peak_torque_Nm'] == pytest.approx(headless.metrics['peak_torque_Nm'],
                                                      rel=1e-9)
    assert metrics['samples'] == headless.metrics['samples']
    assert divergence.line() in (report / 'index.html').read_text(encoding='utf-8')
    log = (tmp_path / 'run' / 'logs' / 'controller.log').read_text(encoding='utf-8')
    assert f'{divergence.line()}: no command from now on' in log


def test_a_bag_report_takes_the_divergence_from_the_controller_status(tmp_path: Path) -> None:
    from fftsm_tools.report import BagReport
    from fftsm_tools.report.divergence import with_divergence

    result = run_headless(_scenario(disturbance={'amplitude': 20.0}))
    divergence = result.divergence
    assert divergence is not None and divergence.kind == 'position error'
    s = {k: np.array(v) for k, v in result.series.items()}
    joints = tuple(build_cores(result.scenario)[0].nominal.joint_names)
    report = BagReport(tmp_path, s, copy.deepcopy(result.metrics), (), {}, {}, (),
                       joint_names=joints)
    assert with_divergence(report, None, {'finished': '0'}) is report  # (no status: as it is)
    diverged = with_divergence(report, divergence.fields(), {'finished': '0'})
    assert diverged.metrics['divergence'] == divergence.as_dict()
    assert diverged.metrics['peak_torque_Nm'] == result.metrics['peak_torque_Nm']
    assert divergence.line() in diverged.notes
