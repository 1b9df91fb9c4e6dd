"""The plots of ``fftsm tune``: settling time against peak torque for every trial (the Pareto
view), and the best feasible settling time against the trial number (convergence).

Each plot's data is also written beside it (``<name>.npz``) so that a test, or a reader, can
check what is drawn against the trials.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fftsm_tools.figures.backend import pyplot
from fftsm_tools.studies.tuning.study import TuneResult


def pareto_points(result: TuneResult) -> dict[str, np.ndarray]:
    """Trial number, settling time (s; NaN when it did not settle), peak torque (N*m) and
    feasibility of every trial that did not diverge; the non-dominated feasible trials."""
    rows = [t for t in result.trials if t.outcome.status == 'ok']
    number = np.array([t.number for t in rows], dtype=np.int64)
    settling = np.array([math.nan if t.outcome.settling is None else t.outcome.settling
                         for t in rows])
    peak = np.array([float(t.outcome.values['peak_torque_Nm']) for t in rows])
    feasible = np.array([t.outcome.feasible for t in rows], dtype=bool)
    front = np.zeros(len(rows), dtype=bool)
    for i in np.flatnonzero(feasible):
        dominated = feasible & (settling <= settling[i]) & (peak <= peak[i]) & (
            (settling < settling[i]) | (peak < peak[i]))
        front[i] = not dominated.any()
    return {'trial': number, 'settling_time_s': settling, 'peak_torque_Nm': peak,
            'feasible': feasible, 'front': front}


def plot_pareto(result: TuneResult, path: Path) -> Path:
    """Settling time against peak torque: feasible trials, the feasible front, trials that
    did not settle or broke the torque limit (at the run's duration when unsettled), and the
    torque limit; the count of diverged trials in the title."""
    plt = pyplot()
    data = pareto_points(result)
    np.savez(path.with_suffix('.npz'), **data)  # type: ignore[arg-type]
    duration = max((float(t.outcome.values.get('duration_s') or 0.0) for t in result.trials),
                   default=1.0)
    settling = np.where(np.isnan(data['settling_time_s']), duration, data['settling_time_s'])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    feasible, front = data['feasible'], data['front']
    ax.scatter(data['peak_torque_Nm'][~feasible], settling[~feasible], marker='x', c='0.6',
               label='infeasible (unsettled: at the duration)')
    ax.scatter(data['peak_torque_Nm'][feasible], settling[feasible], c='tab:blue', s=18,
               label='feasible')
    order = np.argsort(data['peak_torque_Nm'][front])
    ax.plot(data['peak_torque_Nm'][front][order], settling[front][order], 'o-', c='tab:red',
            ms=5, label='feasible front')
    limit = max(result.settings.torque_limit)
    ax.axvline(limit, ls='--', c='k', lw=1, label=f'torque limit ({limit:g} N*m)')
    ax.set_xscale('log')
    ax.set_xlabel('peak |tau| (N*m)')
    ax.set_ylabel('position settling time (s)')
    diverged = sum(t.outcome.status != 'ok' for t in result.trials)
    ax.set_title(f'{result.settings.space.law} on {result.settings.scenario_name}: '
                 f'{len(result.trials)} trials, {diverged} diverged (not shown)', fontsize=10)
    ax.legend(fontsize=8, loc='best')
    ax.grid(True, which='both', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def convergence_points(result: TuneResult) -> dict[str, np.ndarray]:
    """Trial number and the best feasible settling time (s) among the trials up to it (NaN
    before the first feasible one)."""
    trials = sorted(result.trials, key=lambda t: t.number)
    best = math.inf
    values = []
    for t in trials:
        if t.outcome.feasible and t.outcome.settling is not None:
            best = min(best, t.outcome.settling)
        values.append(math.nan if math.isinf(best) else best)
    return {'trial': np.array([t.number for t in trials], dtype=np.int64),
            'best_settling_time_s': np.array(values)}


def plot_convergence(result: TuneResult, path: Path) -> Path:
    """The best feasible settling time against the trial number."""
    plt = pyplot()
    data = convergence_points(result)
    np.savez(path.with_suffix('.npz'), **data)  # type: ignore[arg-type]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.step(data['trial'], data['best_settling_time_s'], where='post', c='tab:blue')
    ax.set_xlim(0, max(1, int(data['trial'].max(initial=0))))
    ax.set_xlabel('trial')
    ax.set_ylabel('best feasible settling time (s)')
    if np.isnan(data['best_settling_time_s']).all():
        ax.text(0.5, 0.5, 'no feasible trial', transform=ax.transAxes, ha='center')
    ax.set_title(f'{result.settings.space.law} on {result.settings.scenario_name} '
                 f'({result.settings.sampler}, seed {result.settings.seed})', fontsize=10)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
