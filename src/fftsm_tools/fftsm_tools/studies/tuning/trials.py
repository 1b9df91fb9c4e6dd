"""One trial of ``fftsm tune``: a scenario with a sampled gains set, run headless, judged by
docs/tuning.md's objectives and constraints.

:func:`evaluate_trials` runs in a worker (in this process, a local worker process or a Dask
worker): the trials of one law, robot and plant are stepped together
(:func:`~fftsm_tools.headless.batch.run_batch`), each giving the result it gives alone. A
trial's outcome is a plain mapping (picklable, JSON-able); :class:`TrialOutcome` reads it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from fftsm_tools.analysis.metrics import POSITION_TOL, compute_metrics

if TYPE_CHECKING:
    from fftsm_tools.scenario import Scenario


@dataclass(frozen=True)
class TrialTask:
    """What a worker needs for one trial (picklable; no file access beyond the robot's)."""

    number: int  #: the trial's number in the study
    document: Mapping[str, Any]  #: the scenario with the trial's gains
    source: str | None  #: the base scenario's path (its robot.urdf is relative to it)
    torque_limit: tuple[float, ...]  #: per joint (N*m)


def _outcome(t: NDArray[np.float64], e1: NDArray[np.float64], e2: NDArray[np.float64],
             tau: NDArray[np.float64], limit: NDArray[np.float64], duration: float,
             stop: str | None) -> dict[str, Any]:
    """A trial's outcome from its series (up to the stop, if it stopped early: the sample
    that tripped the divergence check may hold no torque, NaN)."""
    if stop is not None:  # the samples before the stop
        keep = np.isfinite(tau).all(axis=1) & np.isfinite(e1).all(axis=1)
        t, e1, e2, tau = t[keep], e1[keep], e2[keep], tau[keep]
    if not len(t):
        return {'status': 'diverged', 'reason': stop, 'duration_s': duration,
                'stopped_at_s': 0.0}
    m = compute_metrics(t, e1, e2, tau)
    peak = np.max(np.abs(tau), axis=0)
    ratio = float(np.max(peak / limit))
    settled = m['settling_time_s']['position'] if stop is None else None
    return {
        'status': 'ok' if stop is None else 'diverged', 'reason': stop,
        'settling_time_s': settled,
        'velocity_settling_time_s': m['settling_time_s']['velocity'] if stop is None else None,
        'final_error_rad': float(m['final_abs_error']['position']) if stop is None else None,
        'peak_torque_Nm': float(np.max(peak)), 'peak_torque_ratio': ratio,
        'peak_torque_joint': int(np.argmax(peak / limit)),
        'torque_total_variation_Nm': float(m['torque_total_variation_Nm']),
        'stopped_at_s': None if stop is None else float(t[-1]) if len(t) else 0.0,
        'duration_s': duration,
    }


def evaluate_trials(tasks: Sequence[TrialTask], threads: int = 1) -> list[dict[str, Any]]:
    """The outcome of every trial (in order); a run that fails is a ``diverged`` or ``error``
    outcome, never an exception (one bad trial must not stop a study)."""
    from fftsm_tools.headless.batch import batch_key, run_batch
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import parse_scenario

    scenarios: list[Scenario | None] = []
    outcomes: list[dict[str, Any] | None] = []
    for task in tasks:
        try:
            source = None if task.source is None else Path(task.source)
            scenarios.append(parse_scenario(task.document, source))
            outcomes.append(None)
        except Exception as err:  # a sampled set the scenario refuses: recorded, by design
            scenarios.append(None)
            outcomes.append({'status': 'error', 'reason': f'{type(err).__name__}: {err}'})
    todo = [i for i, s in enumerate(scenarios) if s is not None]
    ready = [s for s in scenarios if s is not None]
    if not todo:
        return [o for o in outcomes if o is not None]
    keys = {batch_key(s) for s in ready}
    if len(keys) == 1 and None not in keys:
        runs = run_batch(ready, threads=threads, series=False)
        for i, run in zip(todo, runs, strict=True):
            task = tasks[i]
            s = run.series
            stop = None
            if run.divergence is not None:
                stop = run.divergence.line()
            elif run.error is not None:
                stop = f'{type(run.error).__name__}: {run.error}'
            outcome = _outcome(s['t'], s['e1'], s['e2'], s['tau'],
                               np.asarray(task.torque_limit), run.scenario.duration, stop)
            if run.divergence is None and run.error is not None:
                outcome['status'] = 'error'  # (the law refused: not diverged)
            outcomes[i] = outcome
    else:
        for i in todo:
            scenario = scenarios[i]
            assert scenario is not None
            try:
                result = run_headless(scenario)
            except Exception as err:  # the law refused (e.g. gains it cannot evaluate)
                outcomes[i] = {'status': 'error', 'reason': f'{type(err).__name__}: {err}',
                               'duration_s': scenario.duration}
                continue
            s = result.series
            stop = None if result.divergence is None else result.divergence.line()
            outcomes[i] = _outcome(s['t'], s['e1'], s['e2'], s['tau'],
                                   np.asarray(tasks[i].torque_limit), scenario.duration, stop)
    return [o for o in outcomes if o is not None]


#: A diverged (or failed) trial's violation of "does not diverge" is at least this, larger
#: than any other violation, and up to twice it for a run that stopped at once.
DIVERGED_VIOLATION = 100.0


@dataclass(frozen=True)
class TrialOutcome:
    """A trial's outcome read back (from a worker or from the study's storage)."""

    values: Mapping[str, Any]

    @property
    def status(self) -> str:
        return str(self.values['status'])

    @property
    def settling(self) -> float | None:
        """Position settling time (s), None when it did not settle or diverged."""
        value = self.values.get('settling_time_s')
        return None if value is None else float(value)

    def constraints(self, tolerance: float = POSITION_TOL) -> tuple[float, float, float]:
        """``(diverged, settled, torque)`` violations, each feasible when <= 0: a diverged or
        failed run gives :data:`DIVERGED_VIOLATION` times ``2 - t_stop / duration`` (a run
        that diverges later is closer); a run that does not settle ``log10(final error /
        tolerance)``; the peak torque ``log10(max_i peak_i / limit_i)`` (decades, like the
        error's, so that neither swamps the other in the sum)."""
        if self.status != 'ok':
            duration = float(self.values.get('duration_s') or 0.0)
            stopped = float(self.values.get('stopped_at_s') or 0.0)
            late = min(max(stopped / duration, 0.0), 1.0) if duration > 0 else 0.0
            return (DIVERGED_VIOLATION * (2.0 - late), 0.0, 0.0)
        settle = 0.0
        if self.settling is None:
            final = float(self.values['final_error_rad'])
            settle = max(math.log10(max(final, 1e-300) / tolerance), 1e-6)
        ratio = max(float(self.values['peak_torque_ratio']), 1e-300)
        return (0.0, settle, math.log10(ratio))

    @property
    def feasible(self) -> bool:
        return all(c <= 0.0 for c in self.constraints())

    @property
    def violation(self) -> float:
        """The sum of the positive violations: how far from feasible (0 when feasible)."""
        return sum(max(c, 0.0) for c in self.constraints())

    def objectives(self, names: Sequence[str]) -> list[float]:
        """The objective values (minimised); a trial that did not settle takes the run's
        duration as its settling time (it is infeasible anyway), a diverged one the duration
        and infinite torques."""
        duration = float(self.values.get('duration_s') or 0.0)
        table = {
            'settling_time': duration if self.settling is None else self.settling,
            'peak_torque': float(self.values.get('peak_torque_Nm') or math.inf),
            'torque_total_variation': float(self.values.get('torque_total_variation_Nm')
                                            or math.inf),
        }
        if self.status != 'ok':
            table['peak_torque'] = table['torque_total_variation'] = 1e300
        return [table[name] for name in names]
