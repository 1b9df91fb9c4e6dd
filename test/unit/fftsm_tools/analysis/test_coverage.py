"""fftsm_tools.analysis.coverage against an oracle that counts the missing steps one by one.

A bag here is a set of step indices; its stamps are ``step * dt``. The oracle takes the
run's steps ``0..N``, removes those the bag holds, and groups what is left into runs:
before the first held state (a late start), between two held states (gaps), after the last
(a cut end). It never looks at the stamps' differences, as :func:`assess` does.
config/mutation/metrics.toml runs these.
"""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_tools.analysis.coverage import NEEDS, Completeness, Gap, RunFacts, assess, blank_metrics

DT = 0.004  # s: 4 ms steps, 4_000_000 ns


def runs(missing: list[int]) -> list[tuple[int, int]]:
    """Consecutive runs of ``missing`` as (first, count)."""
    out: list[tuple[int, int]] = []
    for s in missing:
        if out and out[-1][0] + out[-1][1] == s:
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((s, 1))
    return out


def oracle(held: list[int], n_steps: int) -> tuple[Gap | None, list[Gap], Gap | None]:
    missing = sorted(set(range(n_steps + 1)) - set(held))
    late, gaps, cut = None, [], None
    for first, count in runs(missing):
        if first == 0:
            late = Gap(None, (count * 4_000_000) / 1e9, count)
        elif first + count - 1 == n_steps:
            cut = Gap(((first - 1) * 4_000_000) / 1e9, None, count)
        else:
            gaps.append(Gap(((first - 1) * 4_000_000) / 1e9,
                            ((first + count) * 4_000_000) / 1e9, count))
    return late, gaps, cut


def stamps(held: list[int]) -> list[int]:
    return [s * 4_000_000 for s in sorted(held)]


@pytest.mark.parametrize('seed', range(12))
def test_late_starts_gaps_and_cut_ends_are_the_missing_steps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_steps = int(rng.integers(3, 60))
    held = sorted(int(s) for s in rng.choice(n_steps + 1, int(rng.integers(2, n_steps + 1)),
                                             replace=False))
    facts = RunFacts(steps=n_steps, dt_s=DT, end_step=n_steps, finished=True,
                     sim_time_s=n_steps * DT)
    c = assess(stamps(held), facts)
    late, gaps, cut = oracle(held, n_steps)
    assert (c.late_start, list(c.gaps), c.cut_end) == (late, gaps, cut)
    assert c.states == len(held) and c.expected == n_steps + 1 and c.dt_s == DT
    assert c.interrupted is None
    assert c.complete == (late is None and not gaps and cut is None)
    # The dt from the stamps alone (no facts) is the smallest step held; with two
    # neighbouring states held, the same gaps (no end known, so no cut end).
    if any(b - a == 1 for a, b in zip(held, held[1:], strict=False)):
        bare = assess(stamps(held), RunFacts())
        assert bare.dt_s == DT and bare.expected is None and bare.cut_end is None
        assert (bare.late_start, list(bare.gaps)) == (late, gaps)


def test_a_complete_run_is_complete_and_loses_no_metric() -> None:
    c = assess(stamps(list(range(11))), RunFacts(10, DT, 10, True, 10 * DT))
    assert c.complete and c.not_computable == {}
    assert c.sentences() == ["the bag holds 11 of the run's 11 states"]
    assert c.as_dict() == {'states': 11, 'expected_states': 11, 'dt_s': DT, 'complete': True,
                           'late_start': None, 'gaps': [], 'cut_end': None,
                           'interrupted': None, 'not_computable': {}}


@pytest.mark.parametrize('lacking', [set(), {'start'}, {'middle'}, {'end'}, {'finished'},
                                     {'start', 'end'}, {'middle', 'finished'},
                                     {'start', 'middle', 'end', 'finished'}])
def test_each_metric_is_blanked_exactly_when_the_run_lacks_what_it_needs(lacking: set[str]
                                                                         ) -> None:
    n = 20
    held = list(range(n + 1))
    if 'start' in lacking:
        held = [s for s in held if s >= 3]
    if 'middle' in lacking:
        held = [s for s in held if not 8 <= s <= 9]
    if 'end' in lacking:
        held = [s for s in held if s <= n - 2]
    finished = 'finished' not in lacking
    c = assess(stamps(held), RunFacts(n, DT, n, finished, held[-1] * DT))
    reason = {'start': 'the bag starts after t = 0',
              'middle': 'states are missing in the middle of the run',
              'end': 'the bag ends before the run did', 'finished': 'the run was interrupted'}
    want = {}
    for metric, needs in NEEDS.items():
        parts = [reason[k] for k in ('start', 'middle', 'end', 'finished')
                 if k in needs and k in lacking]
        if parts:
            want[metric] = '; '.join(parts)
    assert c.not_computable == want
    assert c.complete == (not lacking)


def test_what_each_metric_needs_is_as_docs_reports_says() -> None:
    every = {'start', 'middle', 'end', 'finished'}
    assert NEEDS == {
        'settling_time_s.position': every, 'settling_time_s.velocity': every,
        'rms_after_settling.position': every, 'rms_after_settling.velocity': every,
        'final_abs_error.position': {'end', 'finished'},
        'final_abs_error.velocity': {'end', 'finished'},
        'peak_torque_Nm': every - {'finished'},
        'torque_total_variation_Nm': every - {'finished'},
        'chattering_index': every - {'finished'}, 'saturation_count': every - {'finished'},
        'base_attitude_drift_rad': {'start', 'end', 'finished'}, 'missed_steps': {'finished'},
    }


def test_the_sentences_and_the_dict_of_an_incomplete_bag() -> None:
    held = [2, 3, 4, 7, 8]  # of steps 0..10: 0-1, 5-6 and 9-10 missing
    c = assess(stamps(held), RunFacts(10, DT, 10, False, 0.05))
    assert c.sentences() == [
        "the bag holds 5 of the run's 11 states",
        'the bag starts after t = 0: 2 state(s) missing between t = 0 and t = 0.008 s',
        'gap: 2 state(s) missing between t = 0.016 s and t = 0.028 s',
        'the bag ends before the run did: 2 state(s) missing between t = 0.032 s and the end',
        "the run was interrupted: the simulator's last status is at t = 0.050 s of the "
        'planned 0.040 s, not at its end',
    ]
    d = c.as_dict()
    assert d['late_start'] == {'after_s': None, 'before_s': 0.008, 'missing': 2}
    assert d['gaps'] == [{'after_s': 0.016, 'before_s': 0.028, 'missing': 2}]
    assert d['cut_end'] == {'after_s': 0.032, 'before_s': None, 'missing': 2}
    assert d['complete'] is False and d['states'] == 5 and d['expected_states'] == 11
    assert d['not_computable'] == c.not_computable and d['not_computable'] is not \
        c.not_computable
    assert not Completeness(1, None, DT, interrupted='x').complete
    assert Completeness(1, None, DT).sentences() == []


def test_an_interrupted_run_says_where_it_stopped() -> None:
    # The later of the status's time and the last state; no planned end: no 'of the planned'.
    c = assess(stamps([0, 1, 2]), RunFacts(2, DT, 0, False, 0.001))
    assert c.interrupted == ("the run was interrupted: the simulator's last status is at "
                             't = 0.008 s, not at its end')
    c = assess(stamps([0, 1, 2]), RunFacts(2, DT, 5, False, None))
    assert c.interrupted.endswith('t = 0.008 s of the planned 0.020 s, not at its end')
    c = assess([], RunFacts(2, DT, 5, False, None))
    assert c.interrupted.endswith('t = 0.000 s of the planned 0.020 s, not at its end')
    assert c.states == 0 and c.late_start is None and c.cut_end is None
    # finished unknown (None) is not an interruption.
    assert assess(stamps([0, 1, 2]), RunFacts(2, DT, 2, None, None)).interrupted is None


def test_without_a_usable_dt_nothing_is_called_missing() -> None:
    for facts in (RunFacts(), RunFacts(steps=5, dt_s=0.0), RunFacts(steps=5, dt_s=-1.0)):
        c = assess([8_000_000], facts)
        assert c.dt_s == 0.0 and c.late_start is None and c.gaps == () and c.cut_end is None
    # A dt of 0 from the facts falls back on the stamps.
    c = assess(stamps([1, 2, 4]), RunFacts(steps=4, dt_s=0.0))
    assert c.dt_s == DT and c.gaps == (Gap(0.008, 0.016, 1),) and c.late_start == Gap(
        None, 0.004, 1) and c.cut_end is None
    # A gap needs more than 1.5 dt between two states: a jitter of 1.4 dt is none.
    c = assess([0, 4_000_000, 9_600_000, 13_600_000], RunFacts(steps=3, dt_s=DT))
    assert c.gaps == ()
    c = assess([0, 4_000_000, 10_400_000], RunFacts(steps=3, dt_s=DT))
    assert len(c.gaps) == 1


def test_the_counters_are_read_by_name_and_a_bad_one_is_unknown() -> None:
    f = RunFacts.from_counters({'steps': '10', 'dt_s': '0.004', 'end_step': '12',
                                'finished': '0', 'sim_time_s': '0.04', 'other': 'x'})
    assert f == RunFacts(10, 0.004, 12, False, 0.04)
    assert RunFacts.from_counters({'finished': '1'}).finished is True
    assert RunFacts.from_counters({'steps': 'ten', 'dt_s': ''}) == RunFacts()
    assert RunFacts.from_counters(None) == RunFacts()


def test_blank_metrics_blanks_the_named_keys_nested_or_not_and_copies() -> None:
    metrics = {'settling_time_s': {'position': 0.8, 'velocity': 0.9}, 'peak_torque_Nm': 5.0,
               'samples': 10}
    reasons = {'settling_time_s.velocity': 'r1', 'peak_torque_Nm': 'r2', 'absent.key': 'r3',
               'samples.x': 'r4'}
    out = blank_metrics(metrics, reasons)
    assert out == {'settling_time_s': {'position': 0.8, 'velocity': None},
                   'peak_torque_Nm': None, 'samples': None, 'not_computable': reasons}
    assert metrics['settling_time_s']['velocity'] == 0.9 and metrics['peak_torque_Nm'] == 5.0
    assert out['not_computable'] is not reasons
    assert blank_metrics({'a': 1}, {}) == {'a': 1, 'not_computable': {}}


def test_two_states_with_steps_missing_between_them_are_a_gap() -> None:
    c = assess(stamps([0, 3]), RunFacts(3, DT, 3, True, 3 * DT))
    assert c.gaps == (Gap(0.0, 0.012, 2),) and c.late_start is None and c.cut_end is None
    assert c.not_computable['chattering_index'] == 'states are missing in the middle of the run'


def test_the_gap_rule_and_the_dt_at_their_edges() -> None:
    # Exactly 1.5 dt between two states is not a gap (more than 1.5 dt is).
    assert assess([0, 6_000_000], RunFacts(dt_s=DT)).gaps == ()
    # Two stamps alone give the dt.
    assert assess([0, 4_000_000], RunFacts()).dt_s == DT
    # A dt of a whole second is read to the nanosecond.
    c = assess([0, 1_000_000_000, 3_000_000_000], RunFacts(3, 1.0, 3, True, 3.0))
    assert c.dt_s == 1.0 and c.gaps == (Gap(1.0, 3.0, 1),)


def test_the_interruption_time_is_the_last_state_rounded_to_the_millisecond() -> None:
    for last_ns, shown in ((1_000_499_999, '1.000'), (1_000_500_001, '1.001')):
        c = assess([0, 4_000_000, last_ns], RunFacts(None, DT, 0, False, None))
        assert c.interrupted == ("the run was interrupted: the simulator's last status is at "
                                 f't = {shown} s, not at its end')


def test_the_records_are_frozen() -> None:
    import dataclasses

    for record in (Gap(None, 0.1, 1), RunFacts(), Completeness(1, None, DT)):
        field = dataclasses.fields(record)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(record, field, None)


def test_an_empty_bag_without_a_dt_has_no_dt_and_nothing_missing() -> None:
    c = assess([], RunFacts())
    assert (c.states, c.dt_s, c.late_start, c.gaps, c.cut_end) == (0, 0.0, None, (), None)


def test_a_stamp_off_the_grid_counts_to_the_nearest_step() -> None:
    # 1.8 steps late: 2 states missing, not 1.
    assert assess([7_200_000, 11_200_000], RunFacts(dt_s=DT)).late_start == Gap(None, 0.0072,
                                                                                  2)


def test_a_status_older_than_the_last_state_cuts_nothing() -> None:
    # The simulator's latest status counted 8 steps; the bag holds states up to step 10.
    c = assess(stamps(list(range(11))), RunFacts(8, DT, 10, True, 8 * DT))
    assert c.cut_end is None and c.complete


def test_a_bag_cut_before_half_the_run_misses_the_rest() -> None:
    c = assess(stamps([0, 1, 2]), RunFacts(10, DT, 10, True, 10 * DT))
    assert c.cut_end == Gap(0.008, None, 8)
