"""Laws as plug-ins (fftsm_controller.law.plugins, docs/benchmark.md "Adding your own law"): the
example super-twisting law of examples/plugin_law against its equations, named by module:Class
and by an entry point, in a headless run, in the tuner's space and in fftsm compare; every
error of a broken plug-in or a bad option."""

from __future__ import annotations

import importlib.metadata
import json
import math
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import ROOT

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains
from fftsm_controller.law.plugins import (
    ENTRY_POINT_GROUP,
    check_law_name,
    known_laws,
    make_comparison_law,
    make_law,
    resolve_law,
)
from fftsm_controller.params import check_node_value
from fftsm_tools.errors import ToolsError
from fftsm_tools.scenario import ScenarioError, load_scenario, parse_scenario

EXAMPLE = ROOT / 'examples' / 'plugin_law'
sys.path.insert(0, str(EXAMPLE))  # (the example as a user without installing it has it)

from fftsm_super_twisting.law import (  # noqa: E402
    SuperTwistingController,
    SuperTwistingGains,
)

TARGET = 'fftsm_super_twisting.law:SuperTwistingController'
N = 7
BROKEN = 'fftsm_test_broken_laws'


def _inputs(rng: np.random.Generator, n: int = N) -> dict[str, Any]:
    A = rng.normal(size=(n, n))
    return {'q': rng.normal(0, 0.5, n), 'qdot': rng.normal(0, 0.5, n),
            'q_d': rng.normal(0, 0.5, n), 'qdot_d': rng.normal(0, 0.5, n),
            'qddot_d': rng.normal(0, 0.5, n), 'H0': A @ A.T + n * np.eye(n),
            'C0qdot': rng.normal(0, 2.0, n)}


def test_the_example_law_steps_as_its_equations_with_w_integrated_over_each_dt() -> None:
    rng = np.random.default_rng(0)
    g = SuperTwistingGains(lam=3.0, k1=2.0, k2=5.0)
    law = SuperTwistingController(g, N)
    w = np.zeros(N)
    for k, dt in enumerate((0.0, 1e-3, 2e-3, 1e-3)):
        x = _inputs(rng)
        out = law.step(**x, dt=dt)
        e1, e2 = x['q'] - x['q_d'], x['qdot'] - x['qdot_d']
        s = e2 + 3.0 * e1
        w = w + dt * np.array([-5.0 if si > 0 else 5.0 for si in s])
        v = np.array([-2.0 * math.sqrt(abs(si)) * math.copysign(1.0, si) for si in s]) + w
        tau = x['C0qdot'] + x['H0'] @ (x['qddot_d'] - 3.0 * e2 + v)
        np.testing.assert_allclose(out.tau, tau, rtol=1e-12, atol=1e-12, err_msg=f'step {k}')
        np.testing.assert_allclose(out.u_eq + out.u_sw, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(out.s, s)
        np.testing.assert_allclose(law.w, w, rtol=0, atol=1e-15)
    law.reset()
    np.testing.assert_array_equal(law.w, np.zeros(N))
    with pytest.raises(LawError, match='dt'):
        law.step(**_inputs(rng), dt=-1e-3)


def test_a_law_named_module_colon_class_steps_as_the_class_built_directly() -> None:
    by_name = make_law(TARGET, Gains.paper(), N, {'lam': 5, 'k2': 20.0})
    direct = SuperTwistingController(SuperTwistingGains(lam=5.0, k2=20.0), N)
    assert isinstance(by_name, SuperTwistingController)
    assert by_name.gains == direct.gains and isinstance(by_name.gains.lam, float)
    rng = np.random.default_rng(1)
    for dt in (0.0, 1e-3, 1e-3):
        x = _inputs(rng)
        np.testing.assert_array_equal(by_name.step(**x, dt=dt).tau, direct.step(**x, dt=dt).tau)


def _plugin_scenario(options: dict[str, Any], law: str = TARGET) -> Any:
    base = load_scenario('paper_case1', duration=0.05)
    document = dict(base.document)
    document['controller'] = {**document['controller'], 'law': law, 'law_options': options}
    return parse_scenario(document, base.source)


def test_a_scenario_with_a_plugin_law_runs_headless_as_a_hand_loop_of_the_law() -> None:
    from fftsm_controller.nominal import NominalModel
    from fftsm_tools.headless.batch import batch_key
    from fftsm_tools.headless.loop import run_headless

    scenario = _plugin_scenario({'k1': 6.0})
    assert batch_key(scenario) is None  # (no batch kernel: run alone)
    series = run_headless(scenario).series
    model = NominalModel.from_urdf_string(scenario.robot.urdf, scenario.robot.joints)
    law = SuperTwistingController(SuperTwistingGains(k1=6.0), scenario.robot.n)
    t = series['t']
    assert len(t) == scenario.steps + 1
    for k in range(len(t)):
        q, qdot = series['q'][k], series['qdot'][k]
        H0, C0qdot = model.terms(q, qdot)
        out = law.step(q, qdot, series['q_d'][k], series['qdot_d'][k], series['qddot_d'][k],
                       H0, C0qdot, 0.0 if k == 0 else float(t[k] - t[k - 1]))
        np.testing.assert_allclose(series['tau'][k], out.tau, rtol=1e-12, atol=1e-9,
                                   err_msg=f'sample {k}')
        np.testing.assert_allclose(series['s'][k], out.s, rtol=1e-12, atol=1e-12)


def _entry_points(points: list[tuple[str, str]]) -> Any:
    real = importlib.metadata.entry_points

    def entry_points(**select: Any) -> Any:
        if select.get('group') == ENTRY_POINT_GROUP:
            return [importlib.metadata.EntryPoint(name, value, ENTRY_POINT_GROUP)
                    for name, value in points]
        return real(**select)
    return entry_points


def test_an_entry_point_names_the_law_everywhere_a_name_is_taken(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(importlib.metadata, 'entry_points',
                        _entry_points([('super_twisting', TARGET)]))
    plugin = resolve_law('super_twisting')
    assert plugin is not None and plugin.cls is SuperTwistingController
    assert plugin.target == TARGET and plugin.gains_type is SuperTwistingGains
    assert known_laws()[-1] == 'super_twisting'
    assert check_law_name('super_twisting') is None
    assert check_node_value('law', 'super_twisting') is None
    assert check_node_value('law', TARGET) is None
    assert _plugin_scenario({}, 'super_twisting').controller.make_law(N).gains == \
        SuperTwistingGains()
    with pytest.raises(LawError, match=r"unknown control law 'pid'; known: nfsms, .*"
                                       r'computed_torque_pd, super_twisting; or a plug-in'):
        make_comparison_law('pid', Gains.paper(), N)
    assert 'super_twisting' in str(check_node_value('law', 'pid'))
    with pytest.raises(LawError, match=r"'super_twisting' is a plug-in law, not a comparison"):
        make_comparison_law('super_twisting', Gains.paper(), N)


def test_an_entry_point_registered_twice_with_different_classes_is_refused(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(importlib.metadata, 'entry_points', _entry_points(
        [('st', TARGET), ('st', 'other.module:Law')]))
    with pytest.raises(LawError, match=r"entry point 'st' .* registered twice"):
        resolve_law('st')


def test_a_builtin_name_is_not_a_plugin_and_wins_over_an_entry_point(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(importlib.metadata, 'entry_points', _entry_points([('ni', TARGET)]))
    assert resolve_law('ni') is None
    assert type(make_law('ni', Gains.paper(), N)).__name__ == 'AdaptiveSlidingModeController'
    assert known_laws().count('ni') == 1


@pytest.fixture(scope='module')
def broken(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A module of broken plug-ins (and one that fails to import), on sys.path."""
    where = tmp_path_factory.mktemp('plugins')
    (where / f'{BROKEN}.py').write_text(textwrap.dedent('''
        from dataclasses import dataclass, field
        from fftsm_controller.law.gains import SearchRange
        from fftsm_super_twisting.law import SuperTwistingController

        @dataclass(frozen=True)
        class NoDefault:
            k: float

        class NoStep:
            gains_type = NoDefault
            gains = None
            def reset(self): ...

        class NotADataclass(SuperTwistingController):
            gains_type = dict

        class MissingDefault(SuperTwistingController):
            gains_type = NoDefault

        class NotInterface:
            pass

        @dataclass(frozen=True)
        class Mixed:
            a: float = field(default=1.0, metadata={'search': SearchRange(0.1, 10.0, tuned=True)})
            b: float = field(default=2.0, metadata={'search': SearchRange(-1.0, 5.0, False)})
            c: float = 3.0
            on: bool = True

        class MixedLaw(SuperTwistingController):
            """A law with one searched, one optional and two plain gains."""
            gains_type = Mixed
            def __init__(self, gains, n_joints):
                self.n = n_joints
                self._gains = gains

            @property
            def gains(self):
                return self._gains

            @gains.setter
            def gains(self, gains):
                self._gains = gains

        class Refusing(SuperTwistingController):
            def __init__(self, gains, n_joints):
                raise ValueError('needs 6 joints')
        '''), encoding='utf-8')
    (where / 'fftsm_test_failing_import.py').write_text('raise RuntimeError("boom")\n',
                                                        encoding='utf-8')
    sys.path.insert(0, str(where))
    yield BROKEN
    sys.path.remove(str(where))


@pytest.mark.parametrize('name, match', [
    ('no_such_module_xyz:Law', r"no module named 'no_such_module_xyz'"),
    ('no_such_module_xyz.sub:Law', r"no module named 'no_such_module_xyz.sub'"),
    ('fftsm_test_failing_import:Law', r"importing 'fftsm_test_failing_import' failed: "
                                      r'RuntimeError: boom'),
    ('fftsm_super_twisting.law:Nope', r"module 'fftsm_super_twisting.law' has no class 'Nope'"),
    ('math:pi', r"'pi' is a float, not a class"),
    (f'{BROKEN}:NoStep', r'class NoStep lacks step of the law interface'),
    (f'{BROKEN}:NotInterface', r'class NotInterface lacks gains, reset, step, gains_type'),
    (f'{BROKEN}:NotADataclass', r"gains_type must be a dataclass type, got <class 'dict'>"),
    (f'{BROKEN}:MissingDefault', r'every field of gains_type NoDefault needs a default; k has'),
    ('a:b:c', r'expected module:Class'),
    ('pid', r"unknown control law 'pid'; known: nfsms, nfsms_no_adaptive"),
])
def test_a_broken_plugin_is_refused_with_what_is_wrong(broken: str, name: str,
                                                       match: str) -> None:
    with pytest.raises(LawError, match=match):
        make_law(name, Gains.paper(), N)
    reason = check_node_value('law', name)
    assert reason is not None and reason.startswith(f'law={name!r}: ')
    with pytest.raises(ScenarioError, match=r'controller\.law: .*' + match):
        _plugin_scenario({}, name)


def test_a_plugin_constructor_that_refuses_is_reported_with_the_law(broken: str) -> None:
    with pytest.raises(LawError, match=rf'^{BROKEN}:Refusing: {BROKEN}:Refusing\(gains, '
                                       r'n_joints=7\) failed: needs 6 joints'):
        make_law(f'{BROKEN}:Refusing', Gains.paper(), N)


@pytest.mark.parametrize('options, match', [
    ({'kk': 1.0}, r"unknown option\(s\) \['kk'\]; accepted: lam, k1, k2"),
    ({'k1': math.inf}, r'option k1=inf must be a finite number'),
    ({'k1': 'big'}, r"option k1='big' must be a finite number"),
    ({'lam': True}, r'option lam=True must be a finite number'),
    ({'k2': 0}, r'k2=0.0 must be a finite number > 0'),  # (the record's __post_init__)
    ([('k1', 1.0)], r'options must be a mapping'),
])
def test_a_bad_option_is_refused_naming_the_law_and_the_option(options: Any,
                                                               match: str) -> None:
    with pytest.raises(LawError, match=f'^{TARGET}: {match}'):
        make_law(TARGET, Gains.paper(), N, options)


def test_a_bool_field_takes_a_bool_and_a_plain_field_a_number(broken: str) -> None:
    law = make_law(f'{BROKEN}:MixedLaw', Gains.paper(), N, {'on': False, 'c': 4})
    assert (law.gains.on, law.gains.c) == (False, 4.0)
    with pytest.raises(LawError, match=r'option on=1 must be true or false'):
        make_law(f'{BROKEN}:MixedLaw', Gains.paper(), N, {'on': 1})


def test_the_tuners_space_of_a_plugin_is_its_searched_fields_with_their_ranges() -> None:
    from fftsm_tools.studies.tuning.space import search_space

    space = search_space(TARGET)
    assert space.target == 'law_options'
    assert [(d.name, d.low, d.high, d.log, d.default) for d in space.dimensions] == [
        ('lam', 0.1, 1000.0, True, 8.0), ('k1', 0.01, 1e3, True, 4.7),
        ('k2', 0.01, 1e4, True, 11.0)]
    with pytest.raises(ToolsError, match=r'space.search.k1: \[0.0, 1.0\] leaves the '
                                         r'admissible range: .*k1=0.0 must be'):
        search_space(TARGET, {'search': {'k1': {'low': 0.0, 'high': 1.0, 'log': False}}})
    with pytest.raises(ToolsError, match=r'space.fixed: .*k2=-1.0 must be a finite number > 0'):
        search_space(TARGET, {'search': ['k1'], 'fixed': {'k2': -1}})


def test_only_the_tuned_fields_are_searched_by_default_the_others_on_request(
        broken: str) -> None:
    from fftsm_tools.studies.tuning.space import search_space

    law = f'{BROKEN}:MixedLaw'
    assert [d.name for d in search_space(law).dimensions] == ['a']
    opened = search_space(law, {'search': ['a', 'b']})
    assert [(d.name, d.low, d.high, d.log) for d in opened.dimensions] == [
        ('a', 0.1, 10.0, True), ('b', -1.0, 5.0, False)]
    with pytest.raises(ToolsError, match=r"does not read a gain 'c' that can be searched; it "
                                         r'reads a, b'):
        search_space(law, {'search': ['c']})


def test_a_plugin_trial_runs_as_its_scenario_and_list_space_shows_its_dimensions(
        capsys: pytest.CaptureFixture[str]) -> None:
    from fftsm_tools.cli import main
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.studies.tuning.space import search_space
    from fftsm_tools.studies.tuning.study import trial_document
    from fftsm_tools.studies.tuning.trials import TrialTask, evaluate_trials

    space = search_space(TARGET, n=N)
    doc = trial_document(load_scenario('paper_case1', duration=0.05).document, space,
                         {'lam': 4.0, 'k1': 3.0, 'k2': 30.0})
    scenario = parse_scenario(doc)
    assert scenario.controller.make_law(N).gains == SuperTwistingGains(4.0, 3.0, 30.0)
    [outcome] = evaluate_trials([TrialTask(0, doc, None, (1e4,) * N)])
    assert outcome['status'] == 'ok'
    assert outcome['peak_torque_Nm'] == run_headless(scenario).metrics['peak_torque_Nm']
    capsys.readouterr()
    assert main(['tune', '--list-space', '--law', TARGET]) == 0
    rows = capsys.readouterr().out.splitlines()[2:]
    assert [row.split()[:3] for row in rows] == [['lam', '0.1', '1000'], ['k1', '0.01', '1000'],
                                                 ['k2', '0.01', '1e+04']]
    assert main(['tune', '--list-space', '--law', 'pid']) == 2
    assert 'unknown law' in capsys.readouterr().err


def test_compare_runs_a_plugin_named_in_laws_with_its_docstring_as_description(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from fftsm_tools.cli import main
    from fftsm_tools.studies.comparison import describe_laws

    out = tmp_path / 'compare'
    assert main(['compare', '--out', str(out), '--duration', '0.05', '--quiet', '--no-plots',
                 '--laws', TARGET, '--law-options', f'{TARGET}={{k1: 6.0}}']) == 0
    document = json.loads((out / 'comparison.json').read_text(encoding='utf-8'))
    assert document['descriptions'] == {
        TARGET: 'Super-twisting sliding-mode control on the linear surface s = e2 + lam e1.'}
    assert document['laws'][TARGET]['law_options'] == {'k1': 6.0}
    from fftsm_tools.headless.loop import run_headless

    direct = run_headless(_plugin_scenario({'k1': 6.0})).metrics
    assert document['laws'][TARGET]['peak_torque_Nm'] == direct['peak_torque_Nm']
    assert describe_laws(['nfsms'])['nfsms'].startswith('the proposed')
    capsys.readouterr()
    assert main(['compare', '--out', str(out), '--quiet', '--laws', 'nfsms,nosuch:Law']) == 2
    assert "no module named 'nosuch'" in capsys.readouterr().err


def test_the_bench_tunes_and_sweeps_a_plugin_like_a_builtin_law(tmp_path: Path) -> None:
    """``fftsm bench --laws nfsms,module:Class``: the plug-in gets the same trial budget and
    its sweep runs are scenarios whose controller.law is the plug-in."""
    import json

    import yaml

    from fftsm_msgs_py.scenario_files import read_scenario
    from fftsm_tools.studies.bench.report import write_outputs
    from fftsm_tools.studies.bench.runner import BenchSettings, run_bench

    _, doc = read_scenario('paper_case1')
    doc['duration'] = 0.2
    doc['plant']['initial_state']['q'] = list(doc['controller']['trajectory']['center'])
    path = tmp_path / 'short.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    settings = BenchSettings(('nfsms', TARGET), str(path), ('delay',), 2, 2, 1, 0, None, 1,
                             None)
    out = tmp_path / 'bench'
    bench = write_outputs(run_bench(settings, out, quiet=True), out, plots=False)
    assert set(bench['laws']) == {'nfsms', TARGET}
    assert {law: v['tune']['trials'] for law, v in bench['laws'].items()} == \
        {'nfsms': 2, TARGET: 2}
    records = list((out / 'runs').glob('*/delay/runs/*.json'))
    laws = {json.loads(p.read_text(encoding='utf-8'))['scenario']['controller']['law']
            for p in records}
    assert laws == {'nfsms', TARGET}
    assert len(bench['laws'][TARGET]['robustness']['delay']['success_fraction']) == 2
