"""``report.series.assemble`` and its helpers on :class:`Collected` arrays written here by hand.

The report's other tests reach ``assemble`` only through bags they record or write (seconds
each); these give it a few rows of two joints whose every series, pairing, NaN row, note and
parameter change is worked out by hand below (docs/reports.md "How the series are rebuilt"),
so a slip in the assembly fails in milliseconds (config/mutation/report_series.toml).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fftsm_msgs_py.contract import COMMANDS
from fftsm_tools.errors import ToolsError
from fftsm_tools.report.reading import Collected, States
from fftsm_tools.report.series import (
    _answers,
    _c_hat_stamps,
    _rows,
    _unique_states,
    assemble,
    effort_limits,
)

D = 10_000_000  # one step, ns (dt = 0.01 s)
NAN = math.nan
PATH = Path('hand.mcap')
JOINTS = ('a', 'b')
URDF = ('<robot name="r"><joint name="a" type="revolute"><limit effort="3.0"/></joint>'
        '<joint name="b" type="revolute"><limit effort="100"/></joint>'
        '<joint name="c" type="fixed"/></robot>')


def i64(values: list[int]) -> np.ndarray:
    return np.asarray(values, dtype=np.int64)


def f64(rows: Any) -> np.ndarray:
    return np.asarray(rows, dtype=np.float64)


def states(stamps: list[int], q: Any, qdot: Any, effort: Any = None,
           log_ns: list[int] | None = None) -> States:
    k = len(stamps)
    has = effort is not None
    return States(stamp_ns=i64(stamps), log_ns=i64(log_ns or [100 * (i + 1) for i in range(k)]),
                  q=f64(q), qdot=f64(qdot),
                  effort=f64(effort) if has else np.full((k, 2), NAN),
                  has_effort=np.full(k, has))


def same(got: np.ndarray, want: Any) -> None:
    """Equal element for element, NaN where ``want`` has NaN."""
    np.testing.assert_array_equal(got, f64(want))


# --- a lockstep bag: one re-send, efforts, the reference, c_hat, odometry, events -------------
# Distinct states k = 0..4 at k * D; the state at D is in the bag twice (a re-send, answered
# twice). Efforts differ from the commands so that each series shows which it was built from.

Q = [[1.0, 2.0], [1.1, 2.1], [1.1, 2.1], [1.2, 2.2], [1.3, 2.3], [1.4, 2.4]]
QDOT = [[0.0, -0.1], [0.1, -0.2], [0.1, -0.2], [0.2, -0.3], [0.3, -0.4], [0.4, -0.5]]
EFFORT = [[1, 2], [11, 12], [11, 12], [21, 22], [31, 32], [41, 42]]
CMDS = [[-1, 0.5], [-2, 1.0], [-2, 1.0], [-3, 1.5], [-4, 2.0], [-5, 2.5]]
REF = [0, D, D, 2 * D, 3 * D, 4 * D]  # (stamped with the state each command answered)
Q_D = [[0.5, 1.0], [0.6, 1.2], [0.7, 1.4], [0.8, 1.6], [0.9, 1.8]]
QDOT_D = [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0], [1.5, 1.5], [2.0, 2.0]]
U_AT = [D, 2 * D, 3 * D, 4 * D, 5 * D]
THETA = 0.3  # the base's rotation about z from the first pose to the last


def odom_row(p: float, yaw: float) -> list[float]:
    return [p, 2 * p, 3 * p, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2),
            p, 0, 0, 0, 0, yaw]


def lockstep(**changes: Any) -> Collected:
    stamped = {
        'q_d': (i64([0, D, 2 * D, 3 * D, 4 * D]), f64(Q_D)),
        'qdot_d': (i64([0, D, 2 * D, 3 * D, 4 * D]), f64(QDOT_D)),
        # e1 of three rows; the second at 2D is a duplicate (the first counts), 9D no row.
        'e1': (i64([0, 2 * D, 2 * D, 3 * D, 9 * D]),
               f64([[7, 7], [8, 8], [99, 99], [9, 9], [98, 98]])),
        's': (i64([D, 3 * D]), f64([[0.5, -0.5], [0.25, -0.25]])),
        # u_* from D on (5D is no row).
        'u_eq': (i64(U_AT), f64([[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]])),
        'u_sw': (i64(U_AT), f64([[0.5, 0.5]] * 5)),
        'u_ad': (i64(U_AT), f64([[0.25, 0.125]] * 5)),
    }
    c = Collected(
        joints=JOINTS,
        states=states([0, D, D, 2 * D, 3 * D, 4 * D], Q, QDOT, EFFORT,
                      log_ns=[100, 200, 210, 300, 290, 500]),
        counts={'/joint_states': 6}, stamped=stamped, reference_stamps=i64(REF),
        c_hat=f64([[k, 10 * k, 100 * k] for k in range(6)]),
        c_hat_log_ns=i64([150, 250, 260, 350, 450, 550]),
        command_log_ns=i64([150, 250, 260, 350, 450, 550]), commands=f64(CMDS),
        command_valid=np.ones(6, bool),
        odom_stamps=i64([0, 2 * D, 4 * D, 6 * D]),
        odom=f64([odom_row(0.0, 0.0), odom_row(1.0, 0.1), odom_row(2.0, THETA),
                  odom_row(3.0, 1.0)]),
        events=[(350, int(2.5 * D), '/controller', 'k1', 2.0),   # on the axis: row 2
                (360, 3 * D, '/controller', 'k2', 3),             # exactly a state: its row
                (450, 0, '/controller', 'k3', True),              # the first state: row 0
                (150, 4 * D, '/controller', 'k4', 'y'),           # the last state: row 4
                (320, 99 * D, '/sim', 'p', 'x'),                  # off the axis: by log time
                (50, -1, '/sim', 'early', 1.5),                   # before every log time: 0
                (350, -1, '/sim', 'before', 0.5),                 # before the axis: by log
                (10_000, 99 * D, '/sim', 'late', [1, 2])],        # after every log time
        scenario='hand', missed=0, urdf=URDF,
        sim_counters={'steps': '4', 'dt_s': '0.01', 'end_step': '4', 'finished': '1'},
    )
    for key, value in changes.items():
        setattr(c, key, value)
    return c


def test_a_lockstep_bag_gives_every_series_by_hand() -> None:
    r = assemble(PATH, lockstep(), 'controller')
    s = r.series
    same(s['t'], [0.0, 0.01, 0.02, 0.03, 0.04])
    same(s['q'], [Q[i] for i in (0, 1, 3, 4, 5)])  # the re-send counted once
    same(s['qdot'], [QDOT[i] for i in (0, 1, 3, 4, 5)])
    same(s['q_measured'], s['q'])
    same(s['qdot_measured'], s['qdot'])
    assert s['q_measured'] is not s['q']
    same(s['q_d'], Q_D)
    same(s['qdot_d'], QDOT_D)
    # e1 from its topic where it has the row, q - q_d where it has not (rows 1 and 4).
    same(s['e1'], [[7, 7], [1.1 - 0.6, 2.1 - 1.2], [8, 8], [9, 9], [1.4 - 0.9, 2.4 - 1.8]])
    # No e2 topic: qdot - qdot_d on every row.
    same(s['e2'], [[0.0, -0.1], [0.1 - 0.5, -0.2 - 0.5], [0.2 - 1.0, -0.3 - 1.0],
                   [0.3 - 1.5, -0.4 - 1.5], [0.4 - 2.0, -0.5 - 2.0]])
    same(s['s'], [[NAN, NAN], [0.5, -0.5], [NAN, NAN], [0.25, -0.25], [NAN, NAN]])
    same(s['u_eq'], [[NAN, NAN], [1, 1], [2, 2], [3, 3], [4, 4]])
    # The applied torque: the next state's effort; the last row the last command (logged at
    # 550, after the last state's 500).
    same(s['tau_applied'], [[11, 12], [21, 22], [31, 32], [41, 42], [-5, 2.5]])
    # The law's command: each state's own answer by the reference (the re-send's second
    # answer, command 2, goes with no row).
    same(s['tau'], [CMDS[i] for i in (0, 1, 3, 4, 5)])
    # c_hat by count with the reference: message i at REF[i], the first of a stamp.
    same(s['c_hat'], [[0, 0, 0], [1, 10, 100], [3, 30, 300], [4, 40, 400], [5, 50, 500]])
    # /base/odom at 0, 2D, 4D (6D is no row).
    same(s['base_position'], [[0, 0, 0], [NAN] * 3, [1, 2, 3], [NAN] * 3, [2, 4, 6]])
    same(s['base_quaternion'], [odom_row(0.0, 0.0)[3:7], [NAN] * 4, odom_row(1.0, 0.1)[3:7],
                                [NAN] * 4, odom_row(2.0, THETA)[3:7]])
    same(s['base_twist'], [odom_row(0.0, 0.0)[7:], [NAN] * 6, odom_row(1.0, 0.1)[7:],
                           [NAN] * 6, odom_row(2.0, THETA)[7:]])
    assert set(s) == {'t', 'q', 'qdot', 'q_d', 'qdot_d', 'e1', 'e2', 's', 'u_eq', 'u_sw',
                      'u_ad', 'tau', 'tau_applied', 'q_measured', 'qdot_measured', 'c_hat',
                      'base_position', 'base_quaternion', 'base_twist'}
    assert r.coverage == {'t': 5, 'q': 5, 'qdot': 5, 'q_d': 5, 'qdot_d': 5, 'e1': 5, 'e2': 5,
                          's': 2, 'u_eq': 4, 'u_sw': 4, 'u_ad': 4, 'tau': 5, 'tau_applied': 5,
                          'q_measured': 5, 'qdot_measured': 5, 'c_hat': 5, 'base_position': 3,
                          'base_quaternion': 3, 'base_twist': 3}
    assert r.notes == (
        '1 repeated state(s) (lockstep re-sends) counted once',
        's: 2 of 5 rows (the rest NaN)',
        'u_eq: 4 of 5 rows (the rest NaN)',
        'u_sw: 4 of 5 rows (the rest NaN)',
        'u_ad: 4 of 5 rows (the rest NaN)',
        'base pose on 3 of 5 rows (/base/odom comes every odom_every steps)',
        "the bag holds 5 of the run's 5 states",
    )


def test_a_lockstep_bag_gives_its_metrics_over_every_row_and_says_which() -> None:
    r = assemble(PATH, lockstep(), 'controller')
    m = r.metrics
    assert m['samples'] == 5
    assert m['duration_s'] == pytest.approx(0.04)
    # |tau| of the rows: the commands 1..5 and 0.5..2.5.
    assert m['peak_torque_Nm'] == 5.0
    # Joint a's limit is 3 N*m: the rows with |tau_a| = 4 and 5 exceed it (b's 100 never).
    assert m['saturation_count'] == 2
    assert m['missed_steps'] == 0
    assert m['base_attitude_drift_rad'] == pytest.approx(THETA, abs=1e-12)
    assert m['final_abs_error'] == {'position': pytest.approx(0.6),
                                    'velocity': pytest.approx(2.5)}
    assert m['not_computable'] == {}
    rows = '5 of 5 states in the bag (those with e1, e2 and tau known)'
    assert r.metric_rows['samples'] == rows and r.metric_rows['peak_torque_Nm'] == rows
    assert r.metric_rows['base_attitude_drift_rad'] == (
        'the first and last of the 3 states with a base pose (/base/odom)')
    assert r.metric_rows['missed_steps'] == "the simulator's last /diagnostics status"
    assert not {'tolerances', 'not_computable'} & set(r.metric_rows)
    assert r.completeness is not None and r.completeness.expected == 5
    assert r.completeness.complete
    assert (r.path, r.topics, r.scenario, r.urdf, r.joint_names, r.sim_steps) == (
        PATH, {'/joint_states': 6}, 'hand', URDF, JOINTS, 4)


def test_parameter_changes_sit_at_the_latest_state_at_or_before_them() -> None:
    r = assemble(PATH, lockstep(), 'controller')
    # On the axis by stamp (its ends included: by log time k3 and k4 would be rows 3 and 0);
    # off it by log time against the states' log times made monotonic
    # ([100, 200, 300, 290, 500] -> [100, 200, 300, 300, 500]: 320 is row 3, not row 2).
    got = [(c.t, c.log_time_ns, c.node, c.name, c.value) for c in r.changes]
    assert got == [(0.02, 350, '/controller', 'k1', 2.0), (0.03, 360, '/controller', 'k2', 3),
                   (0.0, 450, '/controller', 'k3', True), (0.04, 150, '/controller', 'k4', 'y'),
                   (0.03, 320, '/sim', 'p', 'x'),
                   (0.0, 50, '/sim', 'early', 1.5), (0.03, 350, '/sim', 'before', 0.5),
                   (0.04, 10_000, '/sim', 'late', [1, 2])]


def test_the_last_command_logged_before_the_last_state_is_no_answer_to_it() -> None:
    # Logged at 450 < 500: the last state's applied torque is u_eq + u_sw + u_ad of its row.
    c = lockstep(command_log_ns=i64([150, 250, 260, 350, 450, 450]))
    same(assemble(PATH, c, 'controller').series['tau_applied'][-1], [4.75, 4.625])
    # Without u_* the last row of tau_applied is NaN; tau (the answers) is still whole.
    for key in ('u_eq', 'u_sw', 'u_ad'):
        c = lockstep(command_log_ns=i64([150, 250, 260, 350, 450, 450]))
        del c.stamped[key]
        r = assemble(PATH, c, 'controller')
        assert np.isnan(r.series['tau_applied'][-1]).all()
        same(r.series['tau'][-1], CMDS[-1])
    # Logged at exactly the last state's log time: it answers it.
    c = lockstep(command_log_ns=i64([150, 250, 260, 350, 450, 500]))
    same(assemble(PATH, c, 'controller').series['tau_applied'][-1], CMDS[-1])


def test_a_gap_between_states_leaves_the_torque_before_it_unknown() -> None:
    # Distinct states at 0, D, 2D, 5D, 6D: the step before 5D is 3 D > 1.5 times the median D.
    stamps = [0, D, 2 * D, 5 * D, 6 * D]
    q = [[0.1 * k, 0.2 * k] for k in range(5)]
    effort = [[k, -k] for k in range(5)]
    c = Collected(joints=JOINTS, states=states(stamps, q, q, effort), counts={},
                  stamped={'q_d': (i64(stamps), f64(q)), 'qdot_d': (i64(stamps), f64(q))})
    r = assemble(PATH, c, 'controller')
    # No command: the last row has neither a command nor u_*; the row before the gap none.
    same(r.series['tau_applied'], [[1, -1], [2, -2], [NAN, NAN], [4, -4], [NAN, NAN]])
    same(r.series['tau'], r.series['tau_applied'])
    same(r.series['e1'], np.zeros((5, 2)))
    assert '1 gap(s) between states: no torque for the rows before them (first at t = 0.02 s)' \
        in r.notes
    assert 'metrics over the 3 of 5 rows where e1, e2 and tau are all known' in r.notes
    assert 'tau: 3 of 5 rows (the rest NaN)' in r.notes
    assert r.metrics['samples'] == 3
    # No /diagnostics: the run's length is unknown, the gap is still seen in the stamps.
    assert r.completeness is not None and r.completeness.expected is None
    assert len(r.completeness.gaps) == 1 and r.sim_steps is None
    assert r.metrics['base_attitude_drift_rad'] is None
    assert 'base_attitude_drift_rad' not in r.metric_rows
    assert r.metrics['saturation_count'] is None


def _no_efforts(commands: list[list[float]], valid: list[bool], **stamped: Any) -> Collected:
    stamps = [0, D, 2 * D]
    q = [[1.0, 2.0], [1.5, 2.5], [2.0, 3.0]]
    return Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                     stamped={'q_d': (i64(stamps), f64(q)), 'qdot_d': (i64(stamps), f64(q)),
                              **stamped},
                     commands=f64(commands).reshape(-1, 2), command_valid=np.asarray(valid),
                     command_log_ns=i64(list(range(len(commands)))))


def test_without_efforts_the_commands_in_order_are_the_torque() -> None:
    r = assemble(PATH, _no_efforts([[1, 2], [3, 4], [5, 6]], [True] * 3), 'controller')
    same(r.series['tau'], [[1, 2], [3, 4], [5, 6]])
    same(r.series['tau_applied'], [[1, 2], [3, 4], [5, 6]])
    assert r.notes == ()
    # A command of another size among them is left out, and said; the rest still pair.
    bad = [NAN, NAN]
    r = assemble(PATH, _no_efforts([[1, 2], bad, bad, [3, 4], bad, bad, [5, 6]],
                                   [True, False, False, True, False, False, True]), 'controller')
    same(r.series['tau_applied'], [[1, 2], [3, 4], [5, 6]])
    assert r.notes == (f'4 of 7 {COMMANDS} messages are not 2 finite values; '
                       'ignored',)


def test_without_efforts_commands_that_do_not_pair_give_the_laws_sum() -> None:
    u = {'u_eq': (i64([0, D, 2 * D]), f64([[1, 1], [2, 2], [3, 3]])),
         'u_sw': (i64([0, D, 2 * D]), f64([[10, 10], [20, 20], [30, 30]])),
         'u_ad': (i64([0, D, 2 * D]), f64([[100, 100], [200, 200], [300, 300]]))}
    c = _no_efforts([[1, 2], [3, 4], [5, 6], [7, 8]], [True] * 4, **u)
    r = assemble(PATH, c, 'controller')
    same(r.series['tau'], [[111, 111], [222, 222], [333, 333]])
    assert ('/joint_states carries no efforts and 4 commands do not pair with 3 states: '
            'tau = u_eq + u_sw + u_ad') in r.notes
    # Without one of the three: nothing to give the metrics.
    del u['u_ad']
    with pytest.raises(ToolsError, match='fewer than 2 states with e1, e2 and tau known'):
        assemble(PATH, _no_efforts([[1, 2]] * 4, [True] * 4, **u), 'controller')


def test_with_the_true_state_the_errors_are_the_true_ones_and_the_measurement_is_kept() -> None:
    stamps = [0, D, 2 * D]
    measured = [[1.0, 2.0], [1.5, 2.5], [2.0, 3.0]]
    true = [[1.25, 2.25], [1.75, 2.75], [2.25, 3.25]]
    q_d = [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]
    effort = [[1, 1], [2, 2], [3, 3]]
    c = Collected(joints=JOINTS, states=states(stamps, measured, measured, effort), counts={},
                  stamped={'q_true': (i64(stamps), f64(true)),
                           'qdot_true': (i64(stamps), -f64(true)),
                           'q_d': (i64(stamps), f64(q_d)), 'qdot_d': (i64(stamps), f64(q_d)),
                           # the controller's errors, of the measurement: not the metrics'
                           'e1': (i64(stamps), f64(measured) - f64(q_d)),
                           'e2': (i64(stamps), f64(measured) - f64(q_d))},
                  commands=f64([[9, 9]] * 5), command_valid=np.ones(5, bool),
                  command_log_ns=i64([1, 2, 3, 4, 5]))
    r = assemble(PATH, c, 'controller')
    s = r.series
    same(s['q'], true)
    same(s['qdot'], -f64(true))
    same(s['q_measured'], measured)
    same(s['qdot_measured'], measured)
    same(s['e1'], f64(true) - f64(q_d))
    same(s['e2'], -f64(true) - f64(q_d))
    assert 'q_true' not in s and 'qdot_true' not in s
    # Five commands for three states, no reference: tau is what the joints got, and said.
    same(s['tau'], [[2, 2], [3, 3], [NAN, NAN]])
    assert (f'the 5 {COMMANDS} messages do not pair with the 3 states: tau is what '
            "the joints got, not the law's command") in r.notes
    # Without the reference the true state's errors cannot be made.
    del c.stamped['q_d']
    with pytest.raises(ToolsError, match='neither /controller/reference nor /controller/e1'):
        assemble(PATH, c, 'controller')


def test_without_e2_or_its_reference_the_bag_is_refused() -> None:
    stamps = [0, D, 2 * D]
    q = [[0.0, 0.0]] * 3
    c = Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                  stamped={'e1': (i64(stamps), f64(q))})
    with pytest.raises(ToolsError, match=r"bag 'hand.mcap' has neither /ctl/reference nor "
                                         r'/ctl/e2: e2 cannot be computed'):
        assemble(PATH, c, 'ctl')
    c.stamped['e2'] = (i64(stamps), f64(q))
    c.commands, c.command_valid = f64([[1, 1]] * 3), np.ones(3, bool)
    c.command_log_ns = i64([0, 1, 2])
    r = assemble(PATH, c, 'ctl')
    same(r.series['e1'], q)
    assert 'q_d' not in r.series


@pytest.mark.parametrize(('which', 'by'), [('q', 1e-9), ('q', -1e-9), ('qdot', 1e-9),
                                           ('qdot', -1e-9)])
def test_two_different_states_at_one_stamp_are_refused(which: str, by: float) -> None:
    c = lockstep()
    values = {'q': f64(Q), 'qdot': f64(QDOT)}
    values[which][2, 1] += by  # (the re-send of the state at D, a little above or below)
    c.states = states([0, D, D, 2 * D, 3 * D, 4 * D], values['q'], values['qdot'], EFFORT)
    with pytest.raises(ToolsError, match=r"bag 'hand.mcap' has two different states at "
                                         r't = 0.01 s'):
        assemble(PATH, c, 'controller')


def test_rows_put_values_on_the_rows_of_their_stamps() -> None:
    stamps = i64([10, 20, 30, 40])
    values = f64([[1, 1], [2, 2], [3, 3], [4, 4], [5, 5], [6, 6]])
    # 20 twice (the first counts), 5 before every row, 35 between, 50 past the last.
    got = _rows(stamps, i64([20, 5, 20, 35, 40, 50]), values)
    same(got, [[NAN, NAN], [1, 1], [NAN, NAN], [5, 5]])
    same(_rows(stamps, i64([]), np.zeros((0, 3))), np.full((4, 3), NAN))
    same(_rows(stamps, i64([40, 10]), f64([[4], [1]])), [[1], [NAN], [NAN], [4]])


def _c_hat_bag(n_states: int, c_hat: int, *, reference: int = 0, timing: int = 0,
               c_hat_log: list[int] | None = None, timing_log: list[int] | None = None
               ) -> Collected:
    stamps = [k * D for k in range(n_states)]
    q = [[0.0, 0.0]] * n_states
    return Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                     reference_stamps=i64(stamps[:reference]),
                     timing_stamps=i64([k * D + 1 for k in range(timing)]),
                     timing_log_ns=i64(timing_log or []),
                     c_hat=f64([[k, k, k] for k in range(c_hat)]).reshape(-1, 3),
                     c_hat_log_ns=i64(c_hat_log or []))


def test_c_hat_takes_the_stamps_of_whichever_topic_has_its_count() -> None:
    stamps = i64([k * D for k in range(6)])
    notes: list[str] = []
    for kwargs, want in (({'reference': 4, 'timing': 4}, [0, D, 2 * D, 3 * D]),
                         ({'reference': 5, 'timing': 4}, [1, D + 1, 2 * D + 1, 3 * D + 1]),
                         ({'reference': 5, 'timing': 5}, None)):
        got = _c_hat_stamps(_c_hat_bag(6, 4, **kwargs), stamps, notes)
        if want is None:
            assert got is None
        else:
            assert got is not None
            assert got[0].tolist() == want and got[1].tolist() == [[k] * 3 for k in range(4)]
    got = _c_hat_stamps(_c_hat_bag(6, 6, reference=5, timing=5), stamps, notes)
    assert got is not None and got[0].tolist() == stamps.tolist()  # the states' own count
    assert notes == ['4 c_hat messages pair with neither the 5 reference nor the 5 timing '
                     'messages nor the 6 states (messages dropped): c_hat left out']


def test_c_hat_pairs_in_order_with_the_timing_messages_at_the_nearest_shift() -> None:
    stamps = i64([k * D for k in range(8)])
    # 5 timing messages, logged at 1000 k; 4 c_hat, logged 10 ns after timing k + 1 (the
    # first c_hat of the run was not recorded): shift +1, every c_hat kept.
    c = _c_hat_bag(8, 4, reference=7, timing=5, c_hat_log=[1010, 2010, 3010, 4010],
                   timing_log=[0, 1000, 2000, 3000, 4000])
    notes: list[str] = []
    got = _c_hat_stamps(c, stamps, notes)
    assert got is not None
    assert got[0].tolist() == [D + 1, 2 * D + 1, 3 * D + 1, 4 * D + 1]
    assert got[1].tolist() == [[k] * 3 for k in range(4)]
    assert notes == ['4 c_hat and 5 timing messages: paired in order, c_hat message k with '
                     'timing message k+1 (0 c_hat left out)']
    # Logged 10 ns before timing k - 2: shift -2, the first two c_hat left out.
    c = _c_hat_bag(8, 4, reference=7, timing=5, c_hat_log=[-2010, -1010, -10, 990],
                   timing_log=[0, 1000, 2000, 3000, 4000])
    notes = []
    got = _c_hat_stamps(c, stamps, notes)
    assert got is not None
    assert got[0].tolist() == [1, D + 1] and got[1].tolist() == [[2] * 3, [3] * 3]
    assert notes == ['4 c_hat and 5 timing messages: paired in order, c_hat message k with '
                     'timing message k-2 (2 c_hat left out)']
    # A shift of 20 messages is tried, 21 is not; fewer than two pairs is no pairing.
    far = _c_hat_bag(40, 22, reference=39, timing=2, c_hat_log=list(range(22)),
                     timing_log=[20, 21])
    got = _c_hat_stamps(far, i64([k * D for k in range(40)]), [])
    assert got is not None and got[1].tolist() == [[20] * 3, [21] * 3]
    farther = _c_hat_bag(40, 23, reference=39, timing=2, c_hat_log=list(range(23)),
                         timing_log=[21, 22])
    got = _c_hat_stamps(farther, i64([k * D for k in range(40)]), [])
    # (shift -21 would pair c_hat 21 and 22 at a log gap of 0; -20, at 1, is the nearest tried)
    assert got is not None and got[1].tolist() == [[20] * 3, [21] * 3]
    one = _c_hat_bag(8, 1, reference=7, timing=5, c_hat_log=[5],
                     timing_log=[0, 1000, 2000, 3000, 4000])
    assert _c_hat_stamps(one, stamps, []) is None


def test_c_hat_left_out_of_the_series_when_nothing_pairs() -> None:
    c = lockstep(c_hat=f64([[1, 2, 3]] * 4), c_hat_log_ns=i64([1, 2, 3, 4]))
    r = assemble(PATH, c, 'controller')
    assert 'c_hat' not in r.series and 'c_hat' not in r.coverage
    assert ('4 c_hat messages pair with neither the 6 reference nor the 0 timing messages '
            'nor the 5 states (messages dropped): c_hat left out') in r.notes
    r = assemble(PATH, lockstep(c_hat=np.zeros((0, 3))), 'controller')
    assert 'c_hat' not in r.series


def test_effort_limits_are_the_urdfs_in_the_joints_order() -> None:
    limits = effort_limits(URDF, ('b', 'a'))
    assert limits is not None and limits.dtype == np.float64
    assert limits.tolist() == [100.0, 3.0]
    assert effort_limits(URDF, ('a', 'c')) is None
    assert effort_limits('not xml', ('a',)) is None
    r = assemble(PATH, lockstep(urdf=None), 'controller')
    assert r.metrics['saturation_count'] is None and r.urdf is None


# --- from the survivors of config/mutation/report_series.toml (docs/testing.md) ---------------


def test_the_refusal_names_the_first_stamp_with_two_different_states() -> None:
    c = lockstep()
    q = f64(Q)
    q[2, 1] += 1e-9
    q_end = np.vstack([q, [[9.0, 9.0]]])
    c.states = states([0, D, D, 2 * D, 3 * D, 4 * D, 2 * D], q_end, [*QDOT, [0, 0]],
                      [*EFFORT, [0, 0]])
    with pytest.raises(ToolsError, match=r'two different states at t = 0.01 s'):
        assemble(PATH, c, 'controller')


@pytest.mark.parametrize(('late', 'gap'), [(2 * D, True), (int(1.5 * D), False),
                                           (int(1.5 * D) + 1, True)])
def test_one_missing_state_is_a_gap_and_half_a_step_late_is_not(late: int, gap: bool) -> None:
    # Steps D, D, `late`, D: a gap when `late` > 1.5 times the median step D.
    stamps = [0, D, 2 * D, 2 * D + late, 3 * D + late]
    q = [[0.1 * k, 0.2 * k] for k in range(5)]
    effort = [[k, -k] for k in range(5)]
    c = Collected(joints=JOINTS, states=states(stamps, q, q, effort), counts={},
                  stamped={'q_d': (i64(stamps), f64(q)), 'qdot_d': (i64(stamps), f64(q))})
    r = assemble(PATH, c, 'controller')
    same(r.series['tau_applied'][:4], [[1, -1], [2, -2], [NAN, NAN] if gap else [3, -3],
                                       [4, -4]])
    assert any(n.startswith('1 gap(s) between states') for n in r.notes) == gap


def test_a_rejected_command_after_the_last_answer_still_pairs() -> None:
    # A re-send (so the order alone pairs, skipping repeats), then another publisher's command
    # after the last answer: every state keeps its answer.
    stamps = [0, D, D, 2 * D]
    q = [[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 2.0]]
    commands = [[1, 1], [2, 2], [2, 2], [3, 3], [NAN, NAN]]
    c = Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                  stamped={'q_d': (i64([0, D, 2 * D]), f64(q[1:])),
                           'qdot_d': (i64([0, D, 2 * D]), f64(q[1:]))},
                  commands=f64(commands), command_valid=np.array([1, 1, 1, 1, 0], bool),
                  command_log_ns=i64([1, 2, 3, 4, 5]))
    r = assemble(PATH, c, 'controller')
    same(r.series['tau'], [[1, 1], [2, 2], [3, 3]])


def test_c_hat_shifts_of_plus_twenty_are_tried_and_not_more() -> None:
    stamps = i64([k * D for k in range(40)])
    for m, want in ((22, [20, 21]), (23, [20, 21])):
        # c_hat logged at m - 2 and m - 1, timing message k at k: shift m - 2, at most 20.
        c = _c_hat_bag(40, 2, reference=39, timing=m, c_hat_log=[m - 2, m - 1],
                       timing_log=list(range(m)))
        got = _c_hat_stamps(c, stamps, [])
        assert got is not None
        assert got[0].tolist() == [k * D + 1 for k in want], m


def test_a_row_without_e1_is_left_out_of_the_metrics_even_with_e2_and_tau() -> None:
    # q_d lacks the row at 2D and no e1 topic has it: e1 NaN there; e2 has its own topic.
    stamps = [0, D, 2 * D, 3 * D, 4 * D]
    q = [[0.1 * k, 0.2 * k] for k in range(5)]
    effort = [[k, -k] for k in range(5)]
    have = [0, D, 3 * D, 4 * D]
    c = Collected(joints=JOINTS, states=states(stamps, q, q, effort), counts={},
                  stamped={'q_d': (i64(have), f64([q[0], q[1], q[3], q[4]])),
                           'qdot_d': (i64(stamps), f64(q)), 'e2': (i64(stamps), f64(q))},
                  commands=f64([[5, 5]]), command_valid=np.ones(1, bool),
                  command_log_ns=i64([10_000]))
    r = assemble(PATH, c, 'controller')
    same(r.series['e1'], [[0, 0], [0, 0], [NAN, NAN], [0, 0], [0, 0]])
    same(r.series['e2'], q)
    assert 'metrics over the 4 of 5 rows where e1, e2 and tau are all known' in r.notes
    assert r.metrics['samples'] == 4


def test_rows_of_a_topic_with_one_message() -> None:
    same(_rows(i64([10, 20, 30]), i64([20]), f64([[7, 8]])), [[NAN, NAN], [7, 8], [NAN, NAN]])


def test_a_reference_two_messages_short_is_not_used_and_the_order_pairs() -> None:
    # Real time, one command a state; the reference lost two of its messages (at D and 3D).
    # Off by more than one, it is not used: the commands pair in order, every state answered.
    stamps = [0, D, 2 * D, 3 * D, 4 * D]
    q = [[0.1 * k, 0.2 * k] for k in range(5)]
    effort = [[10 + k, 10 - k] for k in range(5)]
    commands = [[k, -k] for k in range(5)]
    c = Collected(joints=JOINTS, states=states(stamps, q, q, effort), counts={},
                  stamped={'q_d': (i64(stamps), f64(q)), 'qdot_d': (i64(stamps), f64(q))},
                  reference_stamps=i64([0, 2 * D, 4 * D]), commands=f64(commands),
                  command_valid=np.ones(5, bool), command_log_ns=i64([150, 250, 350, 450, 550]))
    r = assemble(PATH, c, 'controller')
    same(r.series['tau'], commands)
    same(r.series['tau_applied'], [*effort[1:], commands[-1]])


def test_commands_that_run_out_before_the_last_two_states_do_not_pair() -> None:
    # A re-send of the state at D (the order pairs, skipping repeats); answers to the first
    # two states only: more than the last state lacks one, so the order cannot tell.
    stamps = [0, D, D, 2 * D, 3 * D]
    q = [[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]
    c = Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                  commands=f64([[1, 1], [2, 2]]), command_valid=np.ones(2, bool),
                  command_log_ns=i64([1, 2]))
    keep = _unique_states(PATH, c)
    assert _answers(c, keep) is None
    c.commands, c.command_valid = f64([[1, 1], [2, 2], [3, 3]]), np.ones(3, bool)
    got = _answers(c, keep)
    assert got is not None and got.tolist() == [0, 1, 2, -1]  # (only the last lacks one)


def test_every_state_sent_three_times_is_counted_once() -> None:
    stamps = [0, 0, 0, D, D, D, 2 * D, 2 * D, 2 * D]
    q = [[k // 3, 0.0] for k in range(9)]
    c = Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                  stamped={'e1': (i64([0, D, 2 * D]), f64([[1, 1]] * 3)),
                           'e2': (i64([0, D, 2 * D]), f64([[2, 2]] * 3))},
                  commands=f64([[1, 1], [2, 2], [3, 3]]), command_valid=np.ones(3, bool),
                  command_log_ns=i64([1, 2, 3]))
    r = assemble(PATH, c, 'controller')
    assert r.notes[0] == '6 repeated state(s) (lockstep re-sends) counted once'
    same(r.series['tau'], [[1, 1], [2, 2], [3, 3]])


def test_a_row_without_e1_and_e2_is_left_out_of_the_metrics() -> None:
    stamps = [0, D, 2 * D, 3 * D, 4 * D]
    q = [[0.1 * k, 0.2 * k] for k in range(5)]
    effort = [[k, -k] for k in range(5)]
    have = [0, D, 3 * D, 4 * D]
    rows = f64([q[0], q[1], q[3], q[4]])
    c = Collected(joints=JOINTS, states=states(stamps, q, q, effort), counts={},
                  stamped={'q_d': (i64(have), rows), 'qdot_d': (i64(have), rows)},
                  commands=f64([[5, 5]]), command_valid=np.ones(1, bool),
                  command_log_ns=i64([10_000]))
    r = assemble(PATH, c, 'controller')
    assert np.isnan(r.series['e1'][2]).all() and np.isnan(r.series['e2'][2]).all()
    assert np.isfinite(r.series['tau'][2]).all()
    assert 'metrics over the 4 of 5 rows where e1, e2 and tau are all known' in r.notes
    assert r.metrics['samples'] == 4


def test_a_long_lockstep_bag_pairs_past_cpythons_small_integers() -> None:
    # 300 states, every tenth re-sent and answered again: the counts and indices are compared
    # by value (300 is not one object in CPython as 3 is).
    k = 300
    stamps, commands, truth = [], [], []
    for i in range(k):
        stamps.append(i * D)
        truth.append(len(commands))
        commands.append([i, -i])
        if i % 10 == 0:
            stamps.append(i * D)
            commands.append([i, -i])
    q = [[s / D, 0.0] for s in stamps]
    for rejected in (0, 1):  # (and with another publisher's command at the end)
        rows = commands + [[NAN, NAN]] * rejected
        c = Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                      stamped={'e1': (i64(stamps), f64(q)), 'e2': (i64(stamps), f64(q))},
                      commands=f64(rows), command_valid=np.arange(len(rows)) < len(commands),
                      command_log_ns=i64(list(range(len(rows)))))
        got = _answers(c, _unique_states(PATH, c))
        assert got is not None and got.tolist() == truth
        r = assemble(PATH, c, 'controller')
        same(r.series['tau'], [[i, -i] for i in range(k)])
        ignored = [n for n in r.notes if n.endswith('finite values; ignored')]
        assert ignored == ([f'1 of {len(rows)} {COMMANDS} messages are not 2 finite values; '
                            'ignored'] if rejected else [])
    # The last state re-sent and not answered again; or the bag stopped before its answer.
    ends = ((stamps + [k * D] * 2, commands + [[k, -k]], truth + [len(commands)]),
            (stamps + [k * D], commands, truth + [-1]))
    for more, rows, want in ends:
        q = [[s / D, 0.0] for s in more]
        c = Collected(joints=JOINTS, states=states(more, q, q), counts={},
                      commands=f64(rows), command_valid=np.ones(len(rows), bool))
        got = _answers(c, _unique_states(PATH, c))
        assert got is not None and got.tolist() == want


def test_a_base_pose_on_every_row_needs_no_note() -> None:
    odom = f64([odom_row(0.5 * k, 0.05 * k) for k in range(5)])
    r = assemble(PATH, lockstep(odom_stamps=i64([0, D, 2 * D, 3 * D, 4 * D]), odom=odom),
                 'controller')
    same(r.series['base_position'], odom[:, :3])
    assert r.coverage['base_quaternion'] == 5
    assert not any(n.startswith('base pose on') for n in r.notes)
    assert r.metric_rows['base_attitude_drift_rad'] == (
        'the first and last of the 5 states with a base pose (/base/odom)')
    assert r.metrics['base_attitude_drift_rad'] == pytest.approx(0.2, abs=1e-12)


def test_the_gap_note_names_the_first_of_two_gaps() -> None:
    stamps = [0, D, 3 * D, 4 * D, 7 * D, 8 * D]
    q = [[0.1 * k, 0.2 * k] for k in range(6)]
    effort = [[k, -k] for k in range(6)]
    c = Collected(joints=JOINTS, states=states(stamps, q, q, effort), counts={},
                  stamped={'q_d': (i64(stamps), f64(q)), 'qdot_d': (i64(stamps), f64(q))})
    r = assemble(PATH, c, 'controller')
    same(r.series['tau_applied'][:5], [[1, -1], [NAN, NAN], [3, -3], [NAN, NAN], [5, -5]])
    assert '2 gap(s) between states: no torque for the rows before them (first at t = 0.01 s)' \
        in r.notes


def test_a_bag_stopped_before_the_last_answer_keeps_the_applied_torque_there() -> None:
    # The last command and its reference not recorded: the last state has no answer (-1),
    # its tau is what the joints got (here u_eq + u_sw + u_ad: no later command either).
    c = lockstep(commands=f64(CMDS[:-1]), command_valid=np.ones(5, bool),
                 command_log_ns=i64([150, 250, 260, 350, 450]), reference_stamps=i64(REF[:-1]),
                 c_hat=np.zeros((0, 3)))
    r = assemble(PATH, c, 'controller')
    same(r.series['tau'], [*[CMDS[i] for i in (0, 1, 3, 4)], [4.75, 4.625]])
    same(r.series['tau_applied'], [[11, 12], [21, 22], [31, 32], [41, 42], [4.75, 4.625]])


def test_a_long_real_time_bag_past_cpythons_small_integers() -> None:
    # 300 states, one command each and no efforts; c_hat and the reference one a state; the
    # base pose on every row: counts compared by value.
    k = 300
    stamps = [i * D for i in range(k)]
    q = [[0.5 * i, 0.0] for i in range(k)]
    commands = f64([[i, -i] for i in range(k)])
    odom = f64([odom_row(0.0, 0.0)] * k)
    c = Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                  stamped={'e1': (i64(stamps), f64(q)), 'e2': (i64(stamps), f64(q))},
                  commands=commands, command_valid=np.ones(k, bool),
                  command_log_ns=i64(list(range(k))), reference_stamps=i64(stamps),
                  c_hat=f64([[i, i, i] for i in range(k)]), c_hat_log_ns=i64(list(range(k))),
                  odom_stamps=i64(stamps), odom=odom)
    r = assemble(PATH, c, 'controller')
    same(r.series['tau_applied'], commands)
    same(r.series['tau'], commands)
    same(r.series['c_hat'], [[i, i, i] for i in range(k)])
    assert r.notes == ()
    # c_hat against one timing message more (the reference not recorded): shift 0 by log time.
    c = _c_hat_bag(k + 1, k, timing=k + 1, c_hat_log=[1000 * i + 5 for i in range(k)],
                   timing_log=[1000 * i for i in range(k + 1)])
    got = _c_hat_stamps(c, i64([i * D for i in range(k + 2)]), [])
    assert got is not None and got[0].tolist() == [i * D + 1 for i in range(k)]


def test_without_efforts_fewer_commands_than_states_give_the_laws_sum() -> None:
    # Two commands for three states (the last answer not recorded): they pair in order with
    # the first two; what the joints got is u_eq + u_sw + u_ad.
    u = {'u_eq': (i64([0, D, 2 * D]), f64([[1, 1], [2, 2], [3, 3]])),
         'u_sw': (i64([0, D, 2 * D]), f64([[10, 10], [20, 20], [30, 30]])),
         'u_ad': (i64([0, D, 2 * D]), f64([[100, 100], [200, 200], [300, 300]]))}
    r = assemble(PATH, _no_efforts([[1, 2], [3, 4]], [True] * 2, **u), 'controller')
    same(r.series['tau_applied'], [[111, 111], [222, 222], [333, 333]])
    same(r.series['tau'], [[1, 2], [3, 4], [333, 333]])
    assert ('/joint_states carries no efforts and 2 commands do not pair with 3 states: '
            'tau = u_eq + u_sw + u_ad') in r.notes


def test_c_hat_shifts_are_judged_on_two_pairs_at_least() -> None:
    # Shift 0 pairs both c_hat 95 ns from their timing message; shift -1 would pair the second
    # alone 10 ns from the first timing message: one pair is no evidence.
    c = _c_hat_bag(5, 2, reference=4, timing=3, c_hat_log=[100, 200],
                   timing_log=[190, 300, 400])
    notes: list[str] = []
    got = _c_hat_stamps(c, i64([k * D for k in range(5)]), notes)
    assert got is not None and got[0].tolist() == [1, D + 1]
    assert notes == ['2 c_hat and 3 timing messages: paired in order, c_hat message k with '
                     'timing message k+0 (0 c_hat left out)']


def _real_time(stamps: list[int], reference: list[int]) -> Collected:
    q = [[s / D, 0.0] for s in stamps]
    n = len(reference)
    return Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                     commands=f64([[i, i] for i in range(n)]), command_valid=np.ones(n, bool),
                     command_log_ns=i64(list(range(n))), reference_stamps=i64(reference))


def test_a_reference_past_the_last_state_or_of_a_lost_state_pairs_no_row() -> None:
    # The recorder lost the state at 2D, and the last one at 5D, but kept their answers'
    # references; the controller missed the state at 3D (no answer, no reference).
    c = _real_time([0, D, 3 * D, 4 * D], [0, D, 2 * D, 4 * D, 5 * D])
    got = _answers(c, _unique_states(PATH, c))
    assert got is not None and got.tolist() == [0, 1, -1, 3]


def test_a_rejected_command_between_an_answer_and_its_repeat_is_skipped() -> None:
    # The state at 0 re-sent and answered twice, another publisher's command in between.
    stamps = [0, 0, D]
    q = [[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]
    c = Collected(joints=JOINTS, states=states(stamps, q, q), counts={},
                  commands=f64([[1, 1], [NAN, NAN], [1, 1], [2, 2]]),
                  command_valid=np.array([True, False, True, True]),
                  command_log_ns=i64([1, 2, 3, 4]))
    got = _answers(c, _unique_states(PATH, c))
    assert got is not None and got.tolist() == [0, 3]


def test_c_hat_shifts_of_equal_gaps_keep_the_first_tried() -> None:
    # Shifts 0 and +1 both pair at a median gap of 25 ns: the first tried (the smaller) is kept,
    # so a report does not change with the order of equal candidates.
    c = _c_hat_bag(5, 2, reference=4, timing=3, c_hat_log=[100, 200],
                   timing_log=[100, 150, 200])
    got = _c_hat_stamps(c, i64([k * D for k in range(5)]), [])
    assert got is not None and got[0].tolist() == [1, D + 1]


def test_a_bag_of_two_states_and_one_usable_row() -> None:
    # Two states: no step to call a gap. The last row's tau is unknown (no command, no u_*),
    # so one row has e1, e2 and tau: fewer than two, no metrics.
    stamps = [0, D]
    q = [[0.0, 0.0], [1.0, 1.0]]
    c = Collected(joints=JOINTS, states=states(stamps, q, q, [[1, 1], [2, 2]]), counts={},
                  stamped={'e1': (i64(stamps), f64(q)), 'e2': (i64(stamps), f64(q))})
    with pytest.raises(ToolsError, match="bag 'hand.mcap': fewer than 2 states with e1, e2 "
                                         'and tau known; no metrics'):
        assemble(PATH, c, 'controller')
    c.commands, c.command_valid = f64([[5, 5], [6, 6]]), np.ones(2, bool)
    c.command_log_ns = i64([1, 10_000])
    r = assemble(PATH, c, 'controller')
    same(r.series['tau_applied'], [[2, 2], [6, 6]])
    assert not any('gap' in n for n in r.notes)


def test_metrics_the_bag_cannot_give_are_blank_and_said() -> None:
    # The simulator counted 8 steps; the bag ends at step 4: its end is missing.
    c = lockstep(sim_counters={'steps': '8', 'dt_s': '0.01', 'end_step': '8', 'finished': '1'})
    r = assemble(PATH, c, 'controller')
    assert r.completeness is not None and r.completeness.not_computable
    for metric, reason in r.completeness.not_computable.items():
        assert f'{metric}: not computable ({reason})' in r.notes
        head, _, tail = metric.partition('.')
        assert (r.metrics[head][tail] if tail else r.metrics[head]) is None
    assert "the bag holds 5 of the run's 9 states" in r.notes
