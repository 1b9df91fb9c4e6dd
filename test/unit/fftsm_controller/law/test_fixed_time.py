"""Fixed-time stable systems of Theorem 1 and Remark 2: settling times, bounds, the CLI study."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from fftsm_controller.law.errors import LawError
from fftsm_controller.law.fixed_time import (
    PAPER_PARAMETERS,
    CaoSystem,
    ClassicFixedTimeSystem,
    DecayingSystem,
    FixedTimeParameters,
    FixedTimeSystem,
    NiSystem,
    ProposedSystem,
    comparison_systems,
)
from fftsm_controller.law.settling import settling_time

FloatArray = NDArray[np.float64]

PROPOSED, NI, CAO, CLASSIC = comparison_systems(PAPER_PARAMETERS)
SYSTEMS: tuple[FixedTimeSystem, ...] = (PROPOSED, NI, CAO, CLASSIC)
Y0_VALUES = (1e-2, 1.0, 1e2, 1e4, 1e8)
K1, K2, ALPHA, BETA, S1, S2, S3 = PAPER_PARAMETERS


@dataclass(frozen=True)
class PowerSystem:
    """ydot = -k sig^p(y): a system whose settling time has a closed form."""

    k: float
    p: float

    def rate(self, r: FloatArray) -> FloatArray:
        return self.k * np.asarray(r, dtype=np.float64) ** self.p

    def time(self, y0: float, tol: float) -> float:
        """Closed form of the time from |y0| to tol, s."""
        if self.p == 1.0:
            return math.log(abs(y0) / tol) / self.k
        q = 1.0 - self.p
        return float(abs(y0) ** q - tol**q) / (self.k * q)


@dataclass(frozen=True)
class RateWithAZero:
    """An invalid 'system' whose rate vanishes at |y| = 1/2 (it never settles)."""

    def rate(self, r: FloatArray) -> FloatArray:
        return np.abs(np.asarray(r, dtype=np.float64) - 0.5)


def rk4_settling_time(system: FixedTimeSystem, y0: float, tol: float, dt: float) -> float:
    """Independent check: classic RK4 in t on system.rhs, step limited to 1 % of |y| per step."""
    t, y = 0.0, y0
    f = system.rhs
    while True:
        h = min(dt, 0.01 * abs(y) / abs(f(y)))
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y_next = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if abs(y_next) <= tol:
            return t + h * (abs(y) - tol) / (abs(y) - abs(y_next))
        t, y = t + h, y_next


# --- bounds and Remark 2 -------------------------------------------------------------------


def test_bound_6_for_the_paper_parameters_is_4_43_s() -> None:
    expected = (1.0 - K2 / K1 * math.log(1.0 + K1 / K2)) / ((1.0 - BETA) * K1) + 1.0 / (
        ALPHA * (K1 + K2)
    )
    assert PROPOSED.bound() == pytest.approx(expected, rel=1e-15)
    assert round(PROPOSED.bound(), 2) == 4.43


@pytest.mark.parametrize('parameters', [
    PAPER_PARAMETERS,
    # A second set: with the paper's, k1 % (1 - beta) happens to equal k1 (1 - beta)
    # (0.8 = 6 * 2/17 + 1.6/17), so a bound computed with % instead of * went unnoticed.
    FixedTimeParameters(k1=2.5, k2=0.3, alpha=1.7, beta=0.65, s1=0.5, s2=0.5, s3=1.0),
], ids=['paper', 'other'])
def test_comparison_bounds_are_the_remark_2_and_classic_formulas(
        parameters: FixedTimeParameters) -> None:
    k1, k2, alpha, beta = parameters.k1, parameters.k2, parameters.alpha, parameters.beta
    _, ni, cao, classic = comparison_systems(parameters)
    inner = math.log(1.0 + k1 / k2) / (k1 * (1.0 - beta))
    assert ni.bound() == pytest.approx(inner + 1.0 / (k1 * (alpha - 1.0)), rel=1e-15)
    assert cao.bound() == pytest.approx(inner + 1.0 / (k1 * alpha), rel=1e-15)
    expected = 1.0 / (k1 * (alpha - 1.0)) + 1.0 / (k2 * (1.0 - beta))
    assert classic.bound() == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize('y0', Y0_VALUES)
@pytest.mark.parametrize('system', SYSTEMS, ids=lambda s: s.name)
def test_every_system_settles_below_its_own_bound(system: FixedTimeSystem, y0: float) -> None:
    t = settling_time(system, y0)
    assert 0.0 < t < system.bound()


def test_settling_times_approach_but_stay_below_the_bound_from_far_out() -> None:
    for system in SYSTEMS:
        times = [settling_time(system, y0) for y0 in (1e4, 1e8, 1e12)]
        assert times == sorted(times)
        assert times[-1] < system.bound()


def test_control_law_sanity_figures_are_reproduced() -> None:
    # docs/control_law.md section 1: about 3.99 s from y0 = 1e6 and 3.55 s from y0 = 1 (tol 1e-6).
    assert settling_time(PROPOSED, 1e6, 1e-6) == pytest.approx(3.99, abs=0.01)
    assert settling_time(PROPOSED, 1.0, 1e-6) == pytest.approx(3.55, abs=0.005)


@pytest.mark.parametrize('y0', Y0_VALUES)
def test_remark_2_proposed_settles_faster_than_ni_and_cao(y0: float) -> None:
    t_proposed = settling_time(PROPOSED, y0)
    assert t_proposed < settling_time(NI, y0)
    assert t_proposed < settling_time(CAO, y0)


def test_remark_2_holds_because_the_proposed_rate_dominates_pointwise() -> None:
    # The reason the claim holds for every y0 (docs/fixed_time.md): with the same k1, k2, alpha,
    # beta the proposed decay rate exceeds Ni's, Cao's and the classic one at every |y| != 0.
    r = np.logspace(-12, 12, 2001)
    f = PROPOSED.rate(r)
    for other in (NI, CAO, CLASSIC):
        assert np.all(f > other.rate(r))
    # Cao's is in turn at least Ni's (equal for |y| <= 1, faster above), so Cao <= Ni.
    assert np.all(CAO.rate(r) >= NI.rate(r))
    assert np.all(CAO.rate(r[r <= 1.0]) == NI.rate(r[r <= 1.0]))


# --- the integrator ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ('system', 'y0', 'tol'),
    [
        (PowerSystem(0.6, BETA), 1e8, 1e-6),  # finite-time, non-Lipschitz at 0
        (PowerSystem(0.6, BETA), 1e-3, 1e-9),
        (PowerSystem(2.0, 2.0 * BETA - 1.0), 1e4, 1e-12),
        (PowerSystem(0.8, 1.0 + ALPHA), 1e8, 1.0),  # explosive far out: (1 - y0^-alpha)/(k alpha)
        (PowerSystem(0.8, 1.0 + ALPHA), 1e12, 1e-3),
        (PowerSystem(1.5, 1.0), 1e6, 1e-12),  # exponential decay
    ],
)
def test_settling_time_matches_closed_forms(system: PowerSystem, y0: float, tol: float) -> None:
    assert settling_time(system, y0, tol) == pytest.approx(system.time(y0, tol), rel=1e-10)


def test_pure_high_power_time_to_one_is_the_closed_form() -> None:
    k, y0 = 0.8, 1e8
    expected = (1.0 - y0**-ALPHA) / (k * ALPHA)
    assert settling_time(PowerSystem(k, 1.0 + ALPHA), y0, 1.0) == pytest.approx(
        expected, rel=1e-12
    )


@pytest.mark.parametrize('system', [NI, CAO], ids=lambda s: s.name)
@pytest.mark.parametrize('y0', [1e-3, 0.5, 1.0])
def test_ni_and_cao_inside_the_unit_ball_match_their_closed_form(
    system: NiSystem | CaoSystem, y0: float
) -> None:
    # For |y| <= 1 both are ydot = -k1 y - k2 sig^beta(y); with w = |y|^(1-beta),
    # T = [ln(k1 w + k2)] / (k1 (1 - beta)) between w(tol) and w(y0).
    tol = 1e-6

    def w(r: float) -> float:
        return float(r ** (1.0 - BETA))

    expected = math.log((K1 * w(y0) + K2) / (K1 * w(tol) + K2)) / (K1 * (1.0 - BETA))
    assert settling_time(system, y0, tol) == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize('y0', [3.0, 0.2])
def test_settling_time_agrees_with_independent_rk4_time_stepping(y0: float) -> None:
    expected = rk4_settling_time(PROPOSED, y0, 1e-6, dt=1e-3)
    assert settling_time(PROPOSED, y0, 1e-6) == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize('y0', [1e-2, 1.0, 1e8])
@pytest.mark.parametrize('system', SYSTEMS, ids=lambda s: s.name)
def test_negative_initial_states_settle_in_the_same_time(
    system: FixedTimeSystem, y0: float
) -> None:
    assert settling_time(system, -y0) == settling_time(system, y0)
    assert system.rhs(-y0) == -system.rhs(y0)
    assert system.rhs(y0) < 0.0


@pytest.mark.parametrize('system', SYSTEMS, ids=lambda s: s.name)
def test_zero_and_inside_tolerance_initial_states_take_no_time(system: FixedTimeSystem) -> None:
    assert settling_time(system, 0.0) == 0.0
    assert settling_time(system, -1e-6, tol=1e-6) == 0.0
    assert system.rhs(0.0) == 0.0


@pytest.mark.parametrize('system', SYSTEMS, ids=lambda s: s.name)
def test_rhs_is_continuous_across_the_switching_radius(system: FixedTimeSystem) -> None:
    at_one = system.rhs(1.0)
    assert system.rhs(1.0 - 1e-12) == pytest.approx(at_one, rel=1e-9)
    assert system.rhs(1.0 + 1e-12) == pytest.approx(at_one, rel=1e-9)


def test_proposed_rhs_is_eq_3_on_both_sides_of_one() -> None:
    def N(r: float) -> float:  # noqa: N802 - the paper's symbol
        return 1.0 + 2.0 / math.pi * S1 * math.atan(S2 * r**S3)

    assert PROPOSED.rhs(0.3) == pytest.approx(
        -N(0.3) * (K1 * 0.3**BETA + K2 * 0.3 ** (2.0 * BETA - 1.0)), rel=1e-14
    )
    assert PROPOSED.rhs(-7.0) == pytest.approx(
        N(7.0) * (K1 + K2) * 7.0 ** (1.0 + ALPHA), rel=1e-14
    )
    assert PROPOSED.rhs(1.0) == pytest.approx(-N(1.0) * (K1 + K2), rel=1e-14)


# --- errors --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ('make', 'match'),
    [
        (lambda: ProposedSystem(0.0, K2, ALPHA, BETA, S1, S2, S3), r'k1 = 0\.0 violates k1 > 0'),
        (lambda: ProposedSystem(K1, -1.0, ALPHA, BETA, S1, S2, S3), r'k2 = -1\.0 violates k2 > 0'),
        (
            lambda: ProposedSystem(K1, K2, 1.0, BETA, S1, S2, S3),
            r'alpha = 1\.0 violates alpha > 1',
        ),
        (
            lambda: ProposedSystem(K1, K2, ALPHA, 0.4, S1, S2, S3),
            r'beta = 0\.4 violates 1/2 < beta < 1 \(Theorem 1\)',
        ),
        (lambda: ProposedSystem(K1, K2, ALPHA, BETA, 0.0, S2, S3), r's1 = 0\.0 violates s1 > 0'),
        (lambda: ProposedSystem(K1, K2, ALPHA, BETA, S1, S2, -2.0), r's3 = -2\.0 violates s3 > 0'),
        (lambda: ProposedSystem(math.nan, K2, ALPHA, BETA, S1, S2, S3), r'k1 = nan violates'),
        (lambda: NiSystem(K1, K2, ALPHA, 1.0), r'beta = 1\.0 violates 0 < beta < 1 \(Ni'),
        (lambda: NiSystem(K1, K2, 0.5, BETA), r'alpha = 0\.5 violates alpha > 1'),
        (lambda: CaoSystem(K1, K2, 0.0, BETA), r'alpha = 0\.0 violates alpha > 0 \(Cao'),
        (lambda: ClassicFixedTimeSystem(K1, math.inf, ALPHA, BETA), r'k2 = inf violates k2 > 0'),
        (lambda: NiSystem(K1, K2, ALPHA, '0.5'), r"beta = '0\.5' must be a real number"),  # type: ignore[arg-type]
    ],
)
def test_invalid_parameters_raise_law_error_naming_value_and_rule(
    make: object, match: str
) -> None:
    with pytest.raises(LawError, match=match):
        make()  # type: ignore[operator]


def test_lower_beta_is_valid_for_ni_but_not_for_the_proposed_system() -> None:
    assert NiSystem(K1, K2, ALPHA, 0.4).bound() > 0.0
    with pytest.raises(LawError, match='1/2 < beta < 1'):
        ProposedSystem(K1, K2, ALPHA, 0.4, S1, S2, S3)


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'y0': math.nan}, r'y0 = nan violates y0 finite'),
        ({'y0': 1.0, 'tol': 0.0}, r'tol = 0\.0 violates tol > 0'),
        ({'y0': 1.0, 't_max': -1.0}, r't_max = -1\.0 violates t_max > 0'),
        ({'y0': 1.0, 'rtol': 0.1}, r'rtol = 0\.1 violates'),
        ({'y0': 1e200}, r'rate overflows float64'),
        ({'y0': 1e8, 't_max': 1.0}, r'does not reach tol = 1e-06 from y0 = 100000000\.0 within'),
    ],
)
def test_bad_settling_time_inputs_raise_law_error(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(LawError, match=match):
        settling_time(PROPOSED, **kwargs)


def test_a_rate_with_a_zero_is_reported_not_integrated() -> None:
    with pytest.raises(LawError, match='finite and > 0'):
        settling_time(RateWithAZero(), 0.5 + 1e-3, tol=0.5 - 1e-3, rtol=1e-3)


def test_rhs_rejects_non_finite_states_and_overflow() -> None:
    with pytest.raises(LawError, match=r'y = inf must be finite'):
        PROPOSED.rhs(math.inf)
    with pytest.raises(LawError, match=r'overflows float64'):
        PROPOSED.rhs(1e200)


def test_importing_the_module_loads_neither_rclpy_nor_pinocchio() -> None:
    code = (
        'import sys, fftsm_controller.law.fixed_time; '
        'assert "rclpy" not in sys.modules and "pinocchio" not in sys.modules'
    )
    subprocess.run([sys.executable, '-c', code], check=True)


# --- the CLI study -------------------------------------------------------------------------


def test_cli_defaults_are_the_paper_parameters() -> None:
    from fftsm_tools.cli import build_parser

    args = build_parser().parse_args(['fixed-time', '--out', 'x'])
    assert tuple(getattr(args, name) for name in PAPER_PARAMETERS._fields) == PAPER_PARAMETERS
    assert args.tol == 1e-6


def test_fixed_time_command_writes_json_and_png_matching_direct_calls(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from fftsm_tools.cli import main

    assert main(['fixed-time', '--out', str(tmp_path), '--points', '4']) == 0
    report = json.loads((tmp_path / 'fixed_time.json').read_text())
    assert (tmp_path / 'fixed_time.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert report['parameters'] == PAPER_PARAMETERS._asdict()
    assert [entry['name'] for entry in report['systems']] == [s.name for s in SYSTEMS]
    for entry, system in zip(report['systems'], SYSTEMS, strict=True):
        assert entry['y0'] == pytest.approx(np.logspace(-3.0, 8.0, 4).tolist(), rel=1e-15)
        assert entry['settling_time_s'] == [settling_time(system, y0, 1e-6) for y0 in entry['y0']]
        assert entry['bound_s'] == system.bound()
        assert entry['max_settling_time_s'] == max(entry['settling_time_s'])
        assert entry['below_bound'] == [t <= system.bound() for t in entry['settling_time_s']]
    assert report['remark2']['holds'] is True
    out = capsys.readouterr().out
    assert 'Remark 2' in out and 'holds' in out


def test_fixed_time_command_rejects_invalid_parameters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from fftsm_tools.cli import main

    assert main(['fixed-time', '--out', str(tmp_path), '--beta', '1/3', '--points', '2']) == 2
    assert 'beta = 0.3333333333333333 violates 1/2 < beta < 1' in capsys.readouterr().err
    assert not (tmp_path / 'fixed_time.json').exists()


# --- every parameter rule at its boundary (the rules of docs/control_law.md and Remark 2) ------

#: name -> (lowest excluded, highest excluded or None) of each system's parameters, in order.
RULES: dict[type, dict[str, tuple[float, float | None]]] = {
    ProposedSystem: {'k1': (0.0, None), 'k2': (0.0, None), 'alpha': (1.0, None),
                     'beta': (0.5, 1.0), 's1': (0.0, None), 's2': (0.0, None),
                     's3': (0.0, None)},
    NiSystem: {'k1': (0.0, None), 'k2': (0.0, None), 'alpha': (1.0, None),
               'beta': (0.0, 1.0)},
    CaoSystem: {'k1': (0.0, None), 'k2': (0.0, None), 'alpha': (0.0, None),
                'beta': (0.0, 1.0)},
    ClassicFixedTimeSystem: {'k1': (0.0, None), 'k2': (0.0, None), 'alpha': (1.0, None),
                             'beta': (0.0, 1.0)},
}
_CASES = [(cls, name, lo, hi) for cls, rules in RULES.items()
          for name, (lo, hi) in rules.items()]


def _valid(cls: type) -> dict[str, float]:
    values = {'k1': K1, 'k2': K2, 'alpha': ALPHA, 'beta': BETA, 's1': S1, 's2': S2, 's3': S3}
    return {name: values[name] for name in RULES[cls]}


@pytest.mark.parametrize(('cls', 'name', 'lo', 'hi'), _CASES,
                         ids=[f'{c.__name__}.{n}' for c, n, _, _ in _CASES])
def test_each_parameter_is_refused_at_and_beyond_its_bounds_and_taken_inside(
        cls: type, name: str, lo: float, hi: float | None) -> None:
    outside = [lo, lo - 0.25, lo - 2.0] + ([] if hi is None else [hi, hi + 0.25, hi + 2.0])
    for value in outside:
        with pytest.raises(LawError, match=f'{name} = '):
            cls(**{**_valid(cls), name: value})
    inside = [lo + 0.01, lo + 3.0] if hi is None else [lo + 0.01, 0.5 * (lo + hi), hi - 0.01]
    for value in inside:
        assert cls(**{**_valid(cls), name: value}).bound() > 0.0


def test_the_cao_bound_is_its_formula_for_a_beta_below_one_half() -> None:
    k1, k2, alpha, beta = 0.7, 0.9, 1.6, 0.3
    expected = math.log(1 + k1 / k2) / (k1 * (1 - beta)) + 1 / (k1 * alpha)
    assert CaoSystem(k1, k2, alpha, beta).bound() == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize(('kwargs', 'ok'), [
    ({'t_max': 0.0}, False), ({'t_max': -0.5}, False), ({'tol': -0.5}, False),
    ({'rtol': 1e-14}, True), ({'rtol': 1e-3}, True), ({'rtol': 0.9e-14}, False),
    ({'rtol': 1.1e-3}, False)])
def test_settling_time_arguments_at_their_bounds(kwargs: dict[str, float], ok: bool) -> None:
    if ok:
        assert settling_time(CLASSIC, 2.0, **kwargs) > 0.0
    else:
        name = next(iter(kwargs))
        with pytest.raises(LawError, match=f'{name} = .* violates .*{name}'):
            settling_time(CLASSIC, 2.0, **kwargs)


def test_a_settling_time_equal_to_t_max_is_returned() -> None:
    t = settling_time(PROPOSED, 3.0)
    assert settling_time(PROPOSED, 3.0, t_max=t) == t
    with pytest.raises(LawError, match='within t_max'):
        settling_time(PROPOSED, 3.0, t_max=0.999 * t)


class _Recording:
    """A system that records every magnitude its rate is asked for, call by call."""

    def __init__(self, system: FixedTimeSystem, scale: float = 1.0) -> None:
        self.system, self.scale = system, scale
        self.calls: list[NDArray[np.float64]] = []

    def rate(self, r: FloatArray) -> FloatArray:
        self.calls.append(np.array(r, dtype=np.float64))
        return np.asarray(self.system.rate(r)) / self.scale


@pytest.mark.parametrize(('y0', 'tol'), [(3.0, 1e-6), (1e4, 1e-6), (3.0, 0.5), (2.0, 1e-6)])
def test_no_quadrature_panel_straddles_the_switching_radius(y0: float, tol: float) -> None:
    recording = _Recording(NI)
    settling_time(recording, y0, tol)
    assert recording.calls
    for r in recording.calls:  # one call a panel
        assert (r <= 1.0).all() or (r >= 1.0).all(), (r.min(), r.max())


def test_the_quadrature_tolerance_is_relative_to_the_settling_time() -> None:
    """A system c times slower settles in c times the time, with the same panels."""
    fast, slow = _Recording(PROPOSED), _Recording(PROPOSED, scale=1e5)
    t_fast = settling_time(fast, 50.0, rtol=1e-6)
    t_slow = settling_time(slow, 50.0, rtol=1e-6, t_max=1e9)
    assert t_slow == pytest.approx(1e5 * t_fast, rel=1e-12)
    assert len(slow.calls) == len(fast.calls)


def test_the_panel_budget_is_the_number_of_panels_integrated(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import fftsm_controller.law.settling as settling

    monkeypatch.setattr(settling, '_MAX_PANELS', 2)
    recording = _Recording(PROPOSED)
    with pytest.raises(LawError, match='within 2 panels'):
        settling_time(recording, 3.0, rtol=1e-14)  # two panels, |y| < 1 and > 1: not enough
    assert len(recording.calls) == 2


class _NegativeSomewhere:
    """An invalid rate: negative for 0.2 < |y| < 0.3, positive elsewhere."""

    def rate(self, r: FloatArray) -> FloatArray:
        r = np.asarray(r, dtype=np.float64)
        return np.where((r > 0.2) & (r < 0.3), -1.0, 1.0)


@pytest.mark.parametrize('system', [RateWithAZero(), _NegativeSomewhere()])
def test_an_invalid_rate_is_reported_where_it_is_not_positive(system: DecayingSystem) -> None:
    with pytest.raises(LawError, match='finite and > 0') as err:
        settling_time(system, 0.6, tol=0.1, rtol=1e-3)
    where = float(str(err.value).rsplit('= ', 1)[1])
    assert float(np.asarray(system.rate(np.array([where])))[0]) <= 0.0


@pytest.mark.parametrize('system', [PROPOSED, NI, CAO, CLASSIC])
def test_systems_are_immutable_so_their_checked_parameters_stay_checked(
        system: FixedTimeSystem) -> None:
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        system.k1 = -1.0  # type: ignore[misc]


def test_the_cao_rate_is_its_formula_on_both_sides_of_one() -> None:
    k1, k2, alpha, beta = 0.7, 0.9, 1.6, 0.3
    cao = CaoSystem(k1, k2, alpha, beta)
    for r in (0.4, 3.0):
        a = 1 + alpha if r > 1 else 1.0
        assert float(cao.rate(np.array([r]))[0]) == pytest.approx(
            k1 * r ** a + k2 * r ** beta, rel=1e-14)


def test_settling_times_add_up_along_the_way_above_one() -> None:
    """T(5 -> 2) = T(5 -> 1.5) - T(2 -> 1.5): levels above 1 need no split at |y| = 1."""
    whole = settling_time(NI, 5.0, tol=1.5)
    assert settling_time(NI, 5.0, tol=2.0) == pytest.approx(
        whole - settling_time(NI, 2.0, tol=1.5), rel=1e-10)


class _ScalarRate:
    """An invalid rate: one number whatever the magnitudes asked for."""

    def rate(self, r: FloatArray) -> FloatArray:
        return np.asarray(1.0)


class _LongRate:
    """An invalid rate: one value more than the magnitudes asked for."""

    def rate(self, r: FloatArray) -> FloatArray:
        return np.ones(np.asarray(r).size + 1)


def test_a_rate_of_the_wrong_shape_is_refused() -> None:
    with pytest.raises(LawError, match='finite and > 0'):
        settling_time(_ScalarRate(), 2.0)
    with pytest.raises(LawError, match='finite and > 0'):  # (a longer array, not only a shorter)
        settling_time(_LongRate(), 2.0)


def test_the_default_give_up_time_is_1e4_s() -> None:
    """settling_time's default t_max: a system that takes 9999.5 s settles, one that takes
    10000.5 s is refused (ydot = -k y: T = ln(y0 / tol) / k)."""
    for time, settles in ((9999.5, True), (10000.5, False)):
        system = PowerSystem(math.log(1e6) / time, 1.0)
        if settles:
            assert settling_time(system, 1.0, 1e-6) == pytest.approx(time, rel=1e-9)
        else:
            with pytest.raises(LawError, match='within t_max = 10000.0 s'):
                settling_time(system, 1.0, 1e-6)


def test_the_proposed_n_is_its_closed_form_at_every_exponent() -> None:
    """N(r) = 1 + (2/pi) s1 arctan(s2 r^s3), eq. (7)'s factor, at an s3 other than the paper's
    1 (where r^s3 and r / s3 agree)."""
    system = ProposedSystem(K1, K2, ALPHA, BETA, 0.7, 1.3, 2.5)
    for r in (0.0, 0.3, 1.0, 2.0, 7.5):
        expected = 1.0 + (2.0 / math.pi) * 0.7 * math.atan(1.3 * r ** 2.5)
        assert float(system.N(np.array([r]))[0]) == pytest.approx(expected, rel=1e-15)


class _Rough:
    """A valid rate whose panels never agree: f oscillates faster than any panel resolves."""

    def rate(self, r: FloatArray) -> FloatArray:
        r = np.asarray(r, dtype=np.float64)
        return 1.0 + 0.5 * np.sin(1e7 * r)


def test_the_panel_budget_ends_an_integral_that_never_converges() -> None:
    """At the real budget (4000 panels, beyond the integers CPython keeps one object of, so
    an identity test of the count would never end it): a LawError, not an endless loop."""
    with pytest.raises(LawError, match='within 4000 panels'):
        settling_time(_Rough(), 2.0, tol=1e-3, rtol=1e-12)


def test_theorem1_bounds_map_the_gains_onto_eq_3() -> None:
    """The surface (k_a, k_b, 2 alpha1, 2 beta1 - 1, s_m, s_n, s_r) and the nominal reaching
    law (gamma1, gamma2, 2 alpha2, 2 beta2 - 1, ss_m, ss_n, ss_r) as eq. (3) systems; None for
    a phase whose gains break Theorem 1's conditions."""
    from fftsm_controller.law.fixed_time import theorem1_bounds
    from fftsm_controller.law.gains import Gains

    g = Gains.paper().replace({'k_a': 1.1, 'k_b': 0.4, 'alpha1': 1.2, 'beta1': 0.9,
                               's_m': 0.3, 's_n': 0.7, 's_r': 1.5, 'gamma1': 2.0,
                               'gamma2': 0.9, 'alpha2': 1.4, 'beta2': 0.8, 'ss_m': 0.2,
                               'ss_n': 0.6, 'ss_r': 2.0})
    sliding, reaching = theorem1_bounds(g)
    assert sliding == ProposedSystem(1.1, 0.4, 2 * 1.2, 2 * 0.9 - 1, 0.3, 0.7, 1.5).bound()
    assert reaching == ProposedSystem(2.0, 0.9, 2 * 1.4, 2 * 0.8 - 1, 0.2, 0.6, 2.0).bound()
    assert sliding != reaching
    # a set built past the schema's check (the schema's ranges lie inside Theorem 1's
    # conditions): beta2 = 0.7 gives the reaching law's beta = 0.4, outside 1/2 < beta < 1
    sliding_unchecked, none = theorem1_bounds(replace(g, beta2=0.7))
    assert none is None and sliding_unchecked == sliding
