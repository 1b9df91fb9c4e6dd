"""The gains schema and its validation (one schema: GAIN_SPECS)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from repo_paths import ROOT

from fftsm_controller.law.gains import (
    GAIN_NAMES,
    GAIN_SPECS,
    Gains,
    GainsError,
    SearchRange,
    load_gains_yaml,
    make_gains,
)

REPO = ROOT


def test_paper_gains_are_the_section_4_values() -> None:
    g = Gains.paper()
    assert (g.k_a, g.k_b, g.s_m, g.s_n, g.s_r, g.delta) == (0.8, 0.6, 0.5, 0.5, 1.0, 0.001)
    assert (g.alpha1, g.beta1, g.alpha2, g.beta2) == (9 / 7, 15 / 17, 9 / 7, 15 / 17)
    assert (g.gamma1, g.gamma2, g.gamma3) == (0.8, 0.6, 0.4)
    assert (g.ss_m, g.ss_n, g.ss_r) == (0.5, 1.2, 2.0)
    assert g.eta == (0.8, 0.3, 2.0) and g.upsilon == (0.01, 0.01, 0.01) and g.eps_n == 0.1


@pytest.mark.parametrize('name,value,match', [
    ('alpha1', 1.0, r'alpha1=1\.0 violates 1 < alpha1'),
    ('alpha2', 0.5, r'alpha2=0\.5 violates 1 < alpha2'),
    ('beta1', 0.7, r'beta1=0\.7 violates 0\.75 < beta1 < 1'),
    ('beta1', 1.0, r'beta1=1\.0 violates 0\.75 < beta1 < 1'),
    ('beta2', 0.7, r'beta2=0\.7 violates 0\.75 < beta2 < 1: the reaching-law exponent '
                   r'4\*beta2 - 3 must be positive.*misprint 5'),
    ('delta', 0.0, r'delta=0\.0 violates 0 < delta < 1'),
    ('delta', 1.0, r'delta=1\.0 violates 0 < delta < 1'),
    ('k_a', -0.8, r'k_a=-0\.8 violates 0 < k_a'),
    ('gamma3', 0.0, r'gamma3=0\.0 violates 0 < gamma3'),
    ('eps_n', float('nan'), r'eps_n=nan: must be a finite number \(0 < eps_n\)'),
    ('k_a', float('inf'), r'k_a=inf: must be a finite number \(0 < k_a\)'),
    ('eta', [0.8, 0.3], r'eta=\[0\.8, 0\.3\]: expected a list of 3 real numbers'),
    ('eta', 0.8, r'eta=0\.8: expected a list of 3 real numbers'),  # (a number, no list)
    ('eta', [0.8, 0.3, 0.1, 0.2], r'eta=\[0\.8, 0\.3, 0\.1, 0\.2\]: expected a list of 3 real'),
    ('eta', 'abc', r"eta='abc': expected a list of 3 real numbers"),
    ('upsilon', [0.01, -0.01, 0.01], r'upsilon=\(0\.01, -0\.01, 0\.01\) violates 0 < each '
                                     r'element of upsilon'),
    ('k_b', 'fast', r"k_b='fast': expected a real number"),
    ('k_b', True, r'k_b=True: expected a real number'),
])
def test_each_rule_names_the_parameter_the_value_and_the_rule(name: str, value: object,
                                                              match: str) -> None:
    with pytest.raises(GainsError, match=match):
        make_gains({name: value})


def test_integers_are_accepted_for_reals() -> None:
    g = make_gains({'k_a': 2, 'eta': [1, 2, 3], 's_r': 1})
    assert g.k_a == 2.0 and isinstance(g.k_a, float)
    assert g.eta == (1.0, 2.0, 3.0)


def test_every_violation_is_reported_at_once_and_unknown_names_are_rejected() -> None:
    with pytest.raises(GainsError) as info:
        make_gains({'beta1': 0.5, 'k_a': 0, 'kp': 1.0})
    assert len(info.value.problems) == 3
    assert "unknown gain(s) ['kp']" in str(info.value)


def test_cross_field_rule_names_both_values() -> None:
    with pytest.raises(GainsError, match=r'delta=1e-150 with beta1=0\.76 .*overflow'):
        make_gains({'delta': 1e-150, 'beta1': 0.76})
    make_gains({'delta': 1e-150, 'beta1': 0.99})  # delta^-2.04 = 1e306 is finite


def test_replace_validates_the_whole_set_and_keeps_the_original() -> None:
    g = Gains.paper()
    assert g.replace({'k_a': 1.5}).k_a == 1.5
    with pytest.raises(GainsError):
        g.replace({'k_a': 1.5, 'beta2': 0.6})
    assert g.k_a == 0.8


def test_schema_is_the_single_source_of_gain_names() -> None:
    assert GAIN_NAMES == tuple(spec.name for spec in GAIN_SPECS)
    assert set(Gains.paper().as_dict()) == set(GAIN_NAMES)
    assert all(spec.description.endswith(')') or spec.description.endswith(').')
               for spec in GAIN_SPECS), 'every description states its units in parentheses'


def test_config_controller_yaml_holds_the_paper_gains() -> None:
    assert load_gains_yaml(REPO / 'config' / 'controller.yaml') == Gains.paper()


def test_gains_yaml_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / 'g.yaml'
    bad.write_text(yaml.safe_dump({'controller_node': {'ros__parameters': {'beta1': 0.6}}}))
    with pytest.raises(GainsError, match=r'beta1=0\.6 violates') as invalid:
        load_gains_yaml(bad)
    with pytest.raises(GainsError, match='has no other_node.ros__parameters') as no_node:
        load_gains_yaml(bad, node_name='other_node')
    missing = tmp_path / 'missing.yaml'
    with pytest.raises(GainsError, match='cannot read gains file') as unreadable:
        load_gains_yaml(missing)
    for err, path in ((invalid, bad), (no_node, bad), (unreadable, missing)):
        assert str(path) in str(err.value), str(err.value)


#: The admissible ranges of docs/control_law.md (lowest, highest excluded; None: unbounded),
#: written here independently of the schema.
DOCUMENTED_RANGES: dict[str, tuple[float, float | None]] = {
    'k_a': (0.0, None), 'k_b': (0.0, None), 's_m': (0.0, None), 's_n': (0.0, None),
    's_r': (0.0, None), 'delta': (0.0, 1.0), 'alpha1': (1.0, None), 'beta1': (0.75, 1.0),
    'alpha2': (1.0, None), 'beta2': (0.75, 1.0), 'gamma1': (0.0, None), 'gamma2': (0.0, None),
    'gamma3': (0.0, None), 'ss_m': (0.0, None), 'ss_n': (0.0, None), 'ss_r': (0.0, None),
    'eta': (0.0, None), 'eps_n': (0.0, None), 'upsilon': (0.0, None),
    'k_joint': (0.0, None), 'gamma_joint': (0.0, None)}


def test_the_ranges_cover_every_gain() -> None:
    assert set(DOCUMENTED_RANGES) == set(GAIN_NAMES)


@pytest.mark.parametrize('name', sorted(DOCUMENTED_RANGES))
def test_each_gain_is_refused_at_and_beyond_its_bounds_and_taken_inside(name: str) -> None:
    lo, hi = DOCUMENTED_RANGES[name]
    spec = next(s for s in GAIN_SPECS if s.name == name)

    def value(x: float) -> float | tuple[float, ...]:
        if spec.per_joint:  # (a per-joint gain: here, one of three joints)
            return (1.0, 1.0, x)
        return x if spec.length is None else (1.0,) * (spec.length - 1) + (x,)

    outside = [lo, lo - 0.25, lo - 5.0] + ([] if hi is None else [hi, hi + 0.25, hi + 5.0])
    for x in outside:
        with pytest.raises(GainsError, match=f'{name}='):
            make_gains({name: value(x)})
    inside = [lo + 0.01, lo + 4.0] if hi is None else [lo + 0.01, 0.5 * (lo + hi), hi - 0.01]
    for x in inside:
        make_gains({name: value(x)})


def test_a_closed_bound_admits_its_end_point() -> None:
    from fftsm_controller.law.gains import GainSpec

    closed = GainSpec('x', 0.5, 'test', lower=0.0, upper=1.0, lower_closed=True,
                      upper_closed=True)
    assert closed.check(0.0) and closed.check(1.0) and closed.check(0.5)
    assert not closed.check(-1e-9) and not closed.check(1.0 + 1e-9)
    assert closed.rule == '0 <= x <= 1'
    open_ = GainSpec('x', 0.5, 'test', lower=0.0, upper=1.0)
    assert not open_.check(0.0) and not open_.check(1.0) and open_.rule == '0 < x < 1'


def test_the_switch_coefficients_rule_checks_the_g3_exponent_too() -> None:
    """delta^(2 beta1 - 4) (l3) is finite here and delta^(4 beta1 - 6) (g3) is not."""
    with pytest.raises(GainsError, match=r'delta=1e-110 with beta1=0\.775'):
        make_gains({'delta': 1e-110, 'beta1': 0.775})


def test_a_gains_record_is_immutable() -> None:
    """Validated once: a change goes through make_gains/replace, never around them."""
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        Gains.paper().k_a = -1.0  # type: ignore[misc]
    from fftsm_controller.law.gains import GAIN_SPECS

    with pytest.raises(dataclasses.FrozenInstanceError):  # nor the schema's rules
        GAIN_SPECS[0].lower = -1.0  # type: ignore[misc]


@pytest.mark.parametrize('k_a', ['fast', float('nan'), -1.0])
def test_a_refused_gain_does_not_hide_the_problems_after_it(k_a: object) -> None:
    """k_a comes first in the schema: its refusal (not a number, not finite, out of range)
    still lets delta's (out of range) and eta's (too short) be reported."""
    with pytest.raises(GainsError) as info:
        make_gains({'k_a': k_a, 'delta': 2.0, 'eta': [1.0]})
    assert [p.split('=')[0] for p in info.value.problems] == ['k_a', 'delta', 'eta']


@pytest.mark.parametrize('name', ['k_joint', 'gamma_joint'])
def test_a_per_joint_gain_takes_one_entry_or_any_number_and_refuses_none(name: str) -> None:
    assert getattr(make_gains({name: [2.0]}), name) == (2.0,)
    assert getattr(make_gains({name: [1, 2, 3, 4, 5, 6]}), name) == (1.0, 2.0, 3.0, 4.0, 5.0,
                                                                      6.0)
    with pytest.raises(GainsError, match=f'{name}=\\[\\]: expected a list of one or n'):
        make_gains({name: []})
    with pytest.raises(GainsError, match=f'{name}=2.0: expected a list of one or n'):
        make_gains({name: 2.0})


# --- the search space of fftsm tune (docs/tuning.md, "The search space") ---------------------

#: docs/tuning.md's table: the gains a study searches by default (the proposed law's, and the
#: two model-based baselines' own records).
DOCUMENTED_DEFAULT_SEARCH = {
    'nfsms': {'k_a', 'k_b', 's_n', 'gamma1', 'gamma2', 'gamma3', 'eps_n', 'k_joint',
              'gamma_joint'},
    'linear_boundary_layer': {'lam', 'K', 'phi'},
    'computed_torque_pd': {'kp', 'kd'},
}


def _baseline_ranges() -> dict[str, dict[str, object]]:
    from dataclasses import fields

    from fftsm_controller.law.baselines import ComputedTorquePdGains, LinearBoundaryLayerGains

    return {law: {f.name: f.metadata['search'] for f in fields(record)}
            for law, record in (('linear_boundary_layer', LinearBoundaryLayerGains),
                                ('computed_torque_pd', ComputedTorquePdGains))}


def test_every_search_range_is_admissible_end_to_end_and_not_empty() -> None:
    for spec in GAIN_SPECS:
        r = spec.search
        assert r is not None, spec.name
        assert r.low < r.high, spec
        assert spec.check(r.low) and spec.check(r.high), (spec.name, r, spec.rule)
        assert not r.log or r.low > 0.0, spec
    from fftsm_controller.law.baselines import ComputedTorquePdGains, LinearBoundaryLayerGains

    records = {'linear_boundary_layer': LinearBoundaryLayerGains(),
               'computed_torque_pd': ComputedTorquePdGains()}
    for law, ranges in _baseline_ranges().items():
        record = records[law]
        for name, r in ranges.items():
            assert isinstance(r, SearchRange) and 0.0 < r.low < r.high, (name, r)
            for value in (r.low, r.high):  # (each baseline gain is > 0: its record checks)
                assert getattr(record.replace({name: value}), name) == value


def test_exponents_are_searched_on_a_linear_scale_and_the_other_gains_on_a_log_one() -> None:
    # An exponent changes the law's shape over a few units; a gain or a scale spans decades.
    for spec in GAIN_SPECS:
        assert spec.search is not None
        exponent = 'exponent' in spec.description.lower()
        assert spec.search.log is not exponent, (spec.name, spec.search)
    for ranges in _baseline_ranges().values():
        assert all(isinstance(r, SearchRange) and r.log for r in ranges.values())


def test_the_gains_searched_by_default_are_those_the_tuning_docs_list() -> None:
    tuned = {s.name for s in GAIN_SPECS if s.search is not None and s.search.tuned}
    assert tuned == DOCUMENTED_DEFAULT_SEARCH['nfsms']
    for law, ranges in _baseline_ranges().items():
        assert {n for n, r in ranges.items() if isinstance(r, SearchRange) and r.tuned} == \
            DOCUMENTED_DEFAULT_SEARCH[law]
    text = (ROOT / 'docs' / 'tuning.md').read_text(encoding='utf-8')
    row = next(line for line in text.splitlines() if line.startswith('| `nfsms` '))
    assert all(f'{name}' in row for name in DOCUMENTED_DEFAULT_SEARCH['nfsms'])


def test_no_value_that_is_not_finite_is_admissible_for_any_gain() -> None:
    for spec in GAIN_SPECS:  # (not even for a gain without bounds on that side)
        assert not any(spec.check(x) for x in (float('nan'), float('inf'), -float('inf'))), \
            spec.name
