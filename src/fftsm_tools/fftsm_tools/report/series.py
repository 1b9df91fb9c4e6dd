"""A bag's arrays (:class:`~fftsm_tools.report.reading.Collected`) as the headless time series,
their metrics and the parameter changes on the run's time axis (docs/reports.md "How the
series are rebuilt": one row per state stamp, ``tau_k = effort_{k+1}``, ``c_hat`` by message
order). A row that a topic lacks is NaN, and coverage (:mod:`~fftsm_tools.analysis.coverage`)
decides which metrics the data can give.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.contract import (
    COMMANDS,
    E1,
    E2,
    JOINT_STATES,
    REFERENCE,
    expand_private,
)
from fftsm_tools.analysis.coverage import RunFacts, assess, blank_metrics
from fftsm_tools.analysis.metrics import compute_metrics
from fftsm_tools.errors import ToolsError
from fftsm_tools.report.model import Array, BagReport, ParameterChange
from fftsm_tools.report.reading import Collected

Int64 = NDArray[np.int64]


def _unique_states(path: Path, c: Collected) -> NDArray[np.intp]:
    """Indices of the first state of each distinct stamp, in stamp order; two different states
    with one stamp are refused."""
    s = c.states
    stamps, first, inverse = np.unique(s.stamp_ns, return_index=True, return_inverse=True)
    of = first[inverse.ravel()]
    differs = ~((s.q == s.q[of]).all(axis=1) & (s.qdot == s.qdot[of]).all(axis=1))
    if differs.any():
        raise ToolsError(f'bag {str(path)!r} has two different states at t = '
                         f'{int(s.stamp_ns[int(np.flatnonzero(differs)[0])]) / 1e9!r} s: it '
                         'holds more than one run (a simulator restart?); record one run per '
                         'bag')
    return first


def _rows(stamps: Int64, at: Int64, values: Array) -> Array:
    """``values`` (rows stamped ``at``; the first of a stamp counts) on the rows of ``stamps``,
    NaN where no value has that row's stamp."""
    out = np.full((stamps.size, values.shape[1]), np.nan)
    if at.size == 0:
        return out
    unique, first = np.unique(at, return_index=True)
    row = np.searchsorted(stamps, unique)
    hit = row < stamps.size
    hit[hit] = stamps[row[hit]] == unique[hit]
    out[row[hit]] = values[first[hit]]
    return out


def _torque(c: Collected, keep: NDArray[np.intp], stamps: Int64, log_ns: Int64,
            series: dict[str, Array], notes: list[str]) -> Array:
    K, n = stamps.size, len(c.joints)
    parts = [series[k] for k in ('u_eq', 'u_sw', 'u_ad') if k in series]
    u_sum = parts[0] + parts[1] + parts[2] if len(parts) == 3 else np.full((K, n), np.nan)
    count = c.command_valid.size
    valid = np.flatnonzero(c.command_valid)
    if valid.size != count:
        notes.append(f'{count - valid.size} of {count} {COMMANDS} messages are not {n} finite '
                     'values; ignored')
    if c.states.has_effort[keep].all():
        tau = np.full((K, n), np.nan)
        tau[:-1] = c.states.effort[keep][1:]
        steps = np.diff(stamps)
        gaps = np.flatnonzero(steps > 1.5 * np.median(steps)) if K > 1 else steps
        tau[gaps] = np.nan
        if gaps.size:
            notes.append(f'{gaps.size} gap(s) between states: no torque for the rows before '
                         f'them (first at t = {int(stamps[int(gaps[0])]) / 1e9!r} s)')
        # The last command answers the last state if it came after it.
        last = int(valid[-1]) if valid.size else None
        tau[-1] = c.commands[last] if last is not None and \
            c.command_log_ns[last] >= log_ns[-1] else u_sum[-1]
        return tau
    if valid.size == K:
        return c.commands[valid].copy()
    notes.append(f'{JOINT_STATES} carries no efforts and {valid.size} commands do not pair '
                 f'with {K} states: tau = u_eq + u_sw + u_ad')
    return u_sum


def _answers(c: Collected, keep: NDArray[np.intp]) -> NDArray[np.intp] | None:
    """For each distinct state, the index of the command that answered it, -1 where the bag
    has none (a real-time step the controller missed; the last state when the recording
    stopped first), or None when the commands cannot be paired with the states.

    A command carries no stamp. The controller publishes the reference, stamped with the
    state's time, right after each command it sends: with the reference recorded, command j
    answered the state of reference j's stamp (the first of a stamp: a lockstep state re-sent
    can be answered twice, and the simulator applied the first). The two sequences start
    together (the simulator's first step waits until the recorder has matched every
    publisher) and the last command can lack its reference; any other difference in their
    counts, or a command not of the joints' size, and the reference is not used. Without it,
    :func:`_answers_in_order`.
    """
    if keep.size == 0:
        return None
    stamps = c.states.stamp_ns[keep]
    ref, n = c.reference_stamps, c.command_valid.size
    if ref.size and c.command_valid.all() and abs(ref.size - n) <= 1:
        m = min(ref.size, n)  # (the recording stopped between a command and its reference)
        at, first = np.unique(ref[:m], return_index=True)
        row = np.searchsorted(stamps, at)
        inside = row < stamps.size
        inside[inside] = stamps[row[inside]] == at[inside]
        out = np.full(keep.size, -1, dtype=np.intp)
        out[row[inside]] = first[inside]  # (a reference of a state the bag lost: no row)
        return out
    return _answers_in_order(c, keep)


def _answers_in_order(c: Collected, keep: NDArray[np.intp]) -> NDArray[np.intp] | None:
    """:func:`_answers` from the order of the commands alone.

    The controller answers every state it receives, in order, and the recorder keeps one
    writer's messages in order. A state the lockstep simulator re-sent (in the bag once a
    sending) can be answered once more: that repeat is bit for bit the answer already given
    (the controller saw the same state again, with dt = 0), and the simulator dropped it. So
    the states take the valid commands in order, each skipping up to its re-sends' worth of
    repeats of its own answer, as the simulator did. One ambiguity remains, which only the
    reference resolves: a re-send that was not answered again, followed by a next answer
    equal bit for bit to this one (a saturated command) is taken for the repeat. A real-time
    run (no re-sends) pairs only with one command a state, the last maybe missing.
    """
    stamps = c.states.stamp_ns
    resends = np.bincount(np.searchsorted(stamps[keep], stamps), minlength=keep.size) - 1
    valid = c.command_valid
    commands = c.commands
    out = np.full(keep.size, -1, dtype=np.intp)
    if not resends.any():  # (no repeats to skip: one command a state, the last maybe missing)
        index = np.flatnonzero(valid)
        if index.size not in (keep.size, keep.size - 1):
            return None
        out[:index.size] = index
        return out
    j, m = 0, valid.size
    for k in range(keep.size):
        while j < m and not valid[j]:
            j += 1
        if j == m:
            return out if k == keep.size - 1 else None
        out[k] = j
        j += 1
        for _ in range(int(resends[k])):
            while j < m and not valid[j]:
                j += 1
            if j < m and np.array_equal(commands[j], commands[out[k]]):
                j += 1
    while j < m and not valid[j]:
        j += 1
    return out if j == m else None


def _c_hat_stamps(c: Collected, stamps: Int64, notes: list[str]
                  ) -> tuple[Int64, Array] | None:
    """The stamps of the ``c_hat`` messages (which carry none) and the rows kept.

    By count, with the reference, the timing messages or the states. Else in order with the
    timing messages, which the controller publishes beside each ``c_hat`` (the same step,
    the same decimation): a message of either topic published before its writer had matched
    the recorder's reader is not in the bag, nor one still in flight when the recorder
    stopped, so the two sequences can be shifted and cut at either end. The shift is the one
    (of at most :data:`_C_HAT_MAX_SHIFT`) whose pairs lie nearest in log time (the median
    gap: a real-time recorder that fell behind logs bursts, which that median ignores).
    """
    n = c.c_hat.shape[0]
    for candidate in (c.reference_stamps, c.timing_stamps, stamps):
        if candidate.size == n:
            return candidate, c.c_hat
    t_log, h_log, m = c.timing_log_ns, c.c_hat_log_ns, c.timing_stamps.size
    if h_log.size == n and t_log.size == m and min(n, m) >= 2:
        best: tuple[float, int, Int64] | None = None
        for shift in range(-_C_HAT_MAX_SHIFT, _C_HAT_MAX_SHIFT + 1):  # c_hat[i] ~ timing[i+shift]
            i = np.arange(max(0, -shift), min(n, m - shift))
            if i.size >= 2:
                gap = float(np.median(np.abs(h_log[i] - t_log[i + shift])))
                if best is None or gap < best[0]:
                    best = (gap, shift, i)
        if best is not None:
            _, shift, i = best
            notes.append(f'{n} c_hat and {m} timing messages: paired in order, c_hat message k '
                         f'with timing message k{shift:+d} ({n - i.size} c_hat left out)')
            return c.timing_stamps[i + shift], c.c_hat[i]
    notes.append(f'{n} c_hat messages pair with neither the {c.reference_stamps.size} '
                 f'reference nor the {c.timing_stamps.size} timing messages nor the '
                 f'{stamps.size} states (messages dropped): c_hat left out')
    return None


#: The largest shift between the c_hat and the timing messages tried (messages).
_C_HAT_MAX_SHIFT = 20


def effort_limits(urdf: str, joints: Sequence[str]) -> Array | None:
    """``<limit effort>`` (N*m) of ``joints`` in a URDF; None if any is missing
    (:func:`fftsm_msgs_py.divergence.urdf_effort_limits`, as an array)."""
    from fftsm_msgs_py.divergence import urdf_effort_limits

    limits = urdf_effort_limits(urdf, joints)
    return None if limits is None else np.array(limits, dtype=np.float64)


def assemble(path: Path, c: Collected, controller_node: str) -> BagReport:
    """The series, metrics, notes and parameter changes of one bag's arrays."""
    keep = _unique_states(path, c)
    notes: list[str] = []
    total = c.states.stamp_ns.size
    if keep.size < total:
        notes.append(f'{total - keep.size} repeated state(s) (lockstep re-sends) counted once')
    stamps = c.states.stamp_ns[keep]
    log_ns = np.maximum.accumulate(c.states.log_ns[keep])
    K = stamps.size
    series: dict[str, Array] = {'t': stamps / 1e9, 'q': c.states.q[keep],
                                'qdot': c.states.qdot[keep]}
    for key, (at, values) in c.stamped.items():
        series[key] = _rows(stamps, at, values)
    # A plant with sensors: /joint_states is what the controller saw, the true state has its
    # own topic, and the errors (so the metrics) are the true ones (docs/plant.md).
    truth = 'q_true' in series
    q_measured, qdot_measured = series['q'], series['qdot']
    if truth:
        series['q'], series['qdot'] = series.pop('q_true'), series.pop('qdot_true')
        for key in ('e1', 'e2'):
            series.pop(key, None)
    if 'q_d' in series:
        for key, x, x_d in (('e1', 'q', 'q_d'), ('e2', 'qdot', 'qdot_d')):
            derived = series[x] - series[x_d]
            series[key] = np.where(np.isnan(series[key]), derived, series[key]) \
                if key in series else derived
    for key in ('e1', 'e2'):
        if key not in series:
            raise ToolsError(f'bag {str(path)!r} has neither '
                             f'{expand_private(REFERENCE, controller_node)} nor '
                             f'{expand_private(E1 if key == "e1" else E2, controller_node)}: '
                             f'{key} cannot be computed')
    # What the joints got over each step: /joint_states' effort of the next state (with
    # plant.actuator, after the delay, lag, limit and friction; docs/plant.md).
    applied = _torque(c, keep, stamps, log_ns, series, notes)
    # The law's command: each state's own answer where the bag has it (lockstep: the same
    # values as the efforts without an actuator), else what the joints got (a real-time step
    # the controller missed: the command held).
    answer = _answers(c, keep)
    if answer is not None:
        tau = applied.copy()
        tau[answer >= 0] = c.commands[answer[answer >= 0]]
    else:
        tau = applied
        if truth:  # (with an ideal plant the two are the same)
            notes.append(f'the {c.command_valid.size} {COMMANDS} messages do not pair with the '
                         f"{K} states: tau is what the joints got, not the law's command")
    series['tau'] = tau
    series['tau_applied'] = applied
    # What the controller saw is /joint_states' state (the sensors' measurement with
    # plant.sensor); without the true state's topic, the state itself.
    series['q_measured'] = q_measured.copy()
    series['qdot_measured'] = qdot_measured.copy()
    paired = _c_hat_stamps(c, stamps, notes) if c.c_hat.shape[0] else None
    if paired is not None:
        series['c_hat'] = _rows(stamps, *paired)
    if c.odom_stamps.size:
        for key, cols in (('base_position', slice(0, 3)), ('base_quaternion', slice(3, 7)),
                          ('base_twist', slice(7, 13))):
            series[key] = _rows(stamps, c.odom_stamps, c.odom[:, cols])
    coverage = {key: int(np.count_nonzero(np.all(np.isfinite(v.reshape(K, -1)), axis=1)))
                for key, v in series.items()}
    for key, rows in coverage.items():
        if rows < K and not key.startswith('base_'):
            notes.append(f'{key}: {rows} of {K} rows (the rest NaN)')
    if c.odom_stamps.size and coverage['base_quaternion'] < K:
        notes.append(f'base pose on {coverage["base_quaternion"]} of {K} rows (/base/odom '
                     'comes every odom_every steps)')

    rows = np.all(np.isfinite(series['e1']) & np.isfinite(series['e2']) & np.isfinite(tau),
                  axis=1)
    used = int(np.count_nonzero(rows))
    if used < 2:
        raise ToolsError(f'bag {str(path)!r}: fewer than 2 states with e1, e2 and tau known; '
                         'no metrics')
    if not rows.all():
        notes.append(f'metrics over the {used} of {K} rows where e1, e2 and tau are all known')
    quat = None
    if 'base_quaternion' in series:
        q_rows = series['base_quaternion']
        quat = q_rows[np.all(np.isfinite(q_rows), axis=1)]
    limits = effort_limits(c.urdf, c.joints) if c.urdf is not None else None
    metrics = compute_metrics(series['t'][rows], series['e1'][rows], series['e2'][rows],
                              tau[rows], base_quat_xyzw=quat, effort_limit=limits,
                              missed_steps=c.missed)
    facts = RunFacts.from_counters(c.sim_counters)
    completeness = assess(stamps.tolist(), facts)
    notes += completeness.sentences()
    metrics = blank_metrics(metrics, completeness.not_computable)
    for metric, reason in completeness.not_computable.items():
        notes.append(f'{metric}: not computable ({reason})')
    state_rows = f'{used} of {K} states in the bag (those with e1, e2 and tau known)'
    metric_rows = {key: state_rows for key in metrics
                   if key not in ('tolerances', 'not_computable', 'base_attitude_drift_rad',
                                  'missed_steps')}
    if quat is not None:
        metric_rows['base_attitude_drift_rad'] = (f'the first and last of the {len(quat)} '
                                                  'states with a base pose (/base/odom)')
    metric_rows['missed_steps'] = "the simulator's last /diagnostics status"
    changes = _changes(c, series['t'], stamps, log_ns)
    return BagReport(path, series, metrics, changes, c.counts, coverage, tuple(notes),
                     c.scenario, completeness, metric_rows, c.urdf, c.joints, facts.steps)


def _changes(c: Collected, t: Array, stamps: Int64, log_ns: Int64
             ) -> tuple[ParameterChange, ...]:
    out = []
    for event_ns, event_stamp, node, name, value in c.events:
        on_axis = stamps.size > 0 and stamps[0] <= event_stamp <= stamps[-1]
        times, at = (stamps, event_stamp) if on_axis else (log_ns, event_ns)
        row = max(int(np.searchsorted(times, at, side='right')) - 1, 0)
        out.append(ParameterChange(float(t[row]), event_ns, node, name, value))
    return tuple(out)
