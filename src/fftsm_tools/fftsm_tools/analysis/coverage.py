"""How much of a run a bag holds, and which metrics its data can then give (docs/reports.md).

A run's own count comes from the simulator's last ``/diagnostics`` status (its ``steps``, ``dt_s``,
``end_step`` and ``finished`` counters) and from the stamp sequence of the states, which
advance by exactly ``dt``. Against them :func:`assess` finds a bag that starts after t = 0, gaps
in the middle, a bag that ends before the run did and a run that was interrupted; each makes
some metrics not computable (:data:`NEEDS`), and :func:`blank_metrics` replaces those by None
with the reason, so that a report never prints a number its data cannot give.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: What each metric needs of the run: 'start' (the states from t = 0), 'middle' (no gap),
#: 'end' (the states up to the run's end) and 'finished' (the run reached its planned end).
NEEDS: Mapping[str, frozenset[str]] = {
    'settling_time_s.position': frozenset({'start', 'middle', 'end', 'finished'}),
    'settling_time_s.velocity': frozenset({'start', 'middle', 'end', 'finished'}),
    'rms_after_settling.position': frozenset({'start', 'middle', 'end', 'finished'}),
    'rms_after_settling.velocity': frozenset({'start', 'middle', 'end', 'finished'}),
    'final_abs_error.position': frozenset({'end', 'finished'}),
    'final_abs_error.velocity': frozenset({'end', 'finished'}),
    'peak_torque_Nm': frozenset({'start', 'middle', 'end'}),
    'torque_total_variation_Nm': frozenset({'start', 'middle', 'end'}),
    'chattering_index': frozenset({'start', 'middle', 'end'}),
    'saturation_count': frozenset({'start', 'middle', 'end'}),
    'base_attitude_drift_rad': frozenset({'start', 'end', 'finished'}),
    'missed_steps': frozenset({'finished'}),
}


@dataclass(frozen=True)
class Gap:
    """States missing from the bag: those after ``after_s`` and before ``before_s``."""

    after_s: float | None  #: the last state held before the gap (None: the run's start)
    before_s: float | None  #: the first state held after it (None: the run's end)
    missing: int

    def describe(self) -> str:
        after = 't = 0' if self.after_s is None else f't = {self.after_s:.3f} s'
        before = 'the end' if self.before_s is None else f't = {self.before_s:.3f} s'
        return f'{self.missing} state(s) missing between {after} and {before}'


@dataclass(frozen=True)
class RunFacts:
    """The simulator's own account of the run (None: not in the bag)."""

    steps: int | None = None
    dt_s: float | None = None
    end_step: int | None = None  #: planned steps; 0 for a run without a planned end
    finished: bool | None = None
    sim_time_s: float | None = None

    @classmethod
    def from_counters(cls, counters: Mapping[str, str] | None) -> RunFacts:
        """From the KeyValues of the simulator's latest /diagnostics status."""
        if counters is None:
            return cls()

        def number(key: str, kind: type) -> Any:
            try:
                return kind(counters[key])
            except (KeyError, ValueError):
                return None

        finished = number('finished', int)
        return cls(number('steps', int), number('dt_s', float), number('end_step', int),
                   None if finished is None else bool(finished), number('sim_time_s', float))


@dataclass(frozen=True)
class Completeness:
    """What the bag holds of the run's states."""

    states: int  #: distinct states in the bag
    expected: int | None  #: states the run had (None: unknown)
    dt_s: float
    late_start: Gap | None = None
    gaps: tuple[Gap, ...] = ()
    cut_end: Gap | None = None
    interrupted: str | None = None
    not_computable: dict[str, str] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return not (self.late_start or self.gaps or self.cut_end or self.interrupted)

    def sentences(self) -> list[str]:
        out = []
        if self.expected is not None:
            out.append(f"the bag holds {self.states} of the run's {self.expected} states")
        if self.late_start is not None:
            out.append(f'the bag starts after t = 0: {self.late_start.describe()}')
        out += [f'gap: {g.describe()}' for g in self.gaps]
        if self.cut_end is not None:
            out.append(f'the bag ends before the run did: {self.cut_end.describe()}')
        if self.interrupted is not None:
            out.append(self.interrupted)
        return out

    def as_dict(self) -> dict[str, Any]:
        def gap(g: Gap | None) -> dict[str, Any] | None:
            return None if g is None else {'after_s': g.after_s, 'before_s': g.before_s,
                                           'missing': g.missing}

        return {'states': self.states, 'expected_states': self.expected, 'dt_s': self.dt_s,
                'complete': self.complete, 'late_start': gap(self.late_start),
                'gaps': [gap(g) for g in self.gaps], 'cut_end': gap(self.cut_end),
                'interrupted': self.interrupted, 'not_computable': dict(self.not_computable)}


def assess(stamps_ns: Sequence[int], facts: RunFacts) -> Completeness:
    """Compare the distinct, sorted state stamps of a bag with the run's own count."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    if facts.dt_s is not None and facts.dt_s > 0:
        dt_ns = round(facts.dt_s * 1e9)
    elif stamps.size > 1:
        dt_ns = int(np.min(np.diff(stamps)))
    else:
        dt_ns = 0
    dt = dt_ns / 1e9

    def steps(a: int, b: int) -> int:
        return round((b - a) / dt_ns) if dt_ns else 0

    late = None
    if dt_ns and stamps.size and stamps[0] > 0:
        late = Gap(None, stamps[0] / 1e9, steps(0, int(stamps[0])))
    gaps = []
    if dt_ns and stamps.size > 1:
        for i in np.flatnonzero(np.diff(stamps) > 1.5 * dt_ns):
            a, b = int(stamps[i]), int(stamps[i + 1])
            gaps.append(Gap(a / 1e9, b / 1e9, steps(a, b) - 1))
    expected = None if facts.steps is None else facts.steps + 1
    cut = None
    last_step = None if not stamps.size or not dt_ns else steps(0, int(stamps[-1]))
    if facts.steps is not None and last_step is not None and last_step < facts.steps:
        cut = Gap(stamps[-1] / 1e9, None, facts.steps - last_step)
    interrupted = None
    if facts.finished is False:
        planned = (f' of the planned {facts.end_step * dt:.3f} s' if facts.end_step and dt
                   else '')
        at = max(facts.sim_time_s or 0.0, stamps[-1] / 1e9 if stamps.size else 0.0)
        interrupted = (f"the run was interrupted: the simulator's last status is at t = "
                       f'{at:.3f} s{planned}, not at its end')
    missing = set()
    if late is not None:
        missing.add('start')
    if gaps:
        missing.add('middle')
    if cut is not None:
        missing.add('end')
    if interrupted is not None:
        missing.add('finished')
    reasons = {'start': 'the bag starts after t = 0', 'middle': 'states are missing in the '
               'middle of the run', 'end': 'the bag ends before the run did',
               'finished': 'the run was interrupted'}
    not_computable = {}
    for metric, needs in NEEDS.items():
        lacking = [reasons[k] for k in ('start', 'middle', 'end', 'finished')
                   if k in needs & missing]
        if lacking:
            not_computable[metric] = '; '.join(lacking)
    return Completeness(int(stamps.size), expected, dt, late, tuple(gaps), cut, interrupted,
                        not_computable)


def blank_metrics(metrics: Mapping[str, Any], not_computable: Mapping[str, str]
                  ) -> dict[str, Any]:
    """``metrics`` with every not computable (dotted) key set to None, and the reasons under
    ``not_computable``."""
    out: dict[str, Any] = {k: dict(v) if isinstance(v, Mapping) else v
                           for k, v in metrics.items()}
    for dotted in not_computable:
        head, _, tail = dotted.partition('.')
        if tail and isinstance(out.get(head), dict):
            out[head][tail] = None
        elif head in out:
            out[head] = None
    out['not_computable'] = dict(not_computable)
    return out
