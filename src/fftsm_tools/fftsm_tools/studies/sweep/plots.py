"""Plots of a study (``fftsm sweep``): settling time against the initial error, and per factor.

Every function takes the table rows of :func:`fftsm_tools.studies.sweep.results.table_rows` (one
mapping per run, every metric included) and writes PNG files with the Agg backend.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fftsm_tools.figures.backend import pyplot

if TYPE_CHECKING:
    from fftsm_tools.studies.sweep.spec import Study

Row = Mapping[str, Any]

POSITION = 'settling_time_s.position'
VELOCITY = 'settling_time_s.velocity'
#: Factors with at most this many distinct values get a box per value, others a scatter.
MAX_CATEGORIES = 12
_PANELS = ((POSITION, 'position, |e1| <= 1e-3 rad', 'tab:blue'),
           (VELOCITY, 'velocity, |e2| <= 1e-2 rad/s', 'tab:orange'))


#: The unit of each scenario key path a factor can vary (docs/sweeps.md), list indices
#: dropped; the gains' come from their schema (``controller.gains.<name>``). '-': a ratio.
UNITS: Mapping[str, str] = {
    'initial_error.magnitude': 'rad', 'duration': 's', 'dt': 's',
    'plant.initial_state.q': 'rad', 'plant.initial_state.qdot': 'rad/s',
    'plant.initial_state.base_twist': 'm/s, rad/s', 'plant.substeps': '-',
    **{f'plant.uncertainty.{k}': '-' for k in ('mass_scale', 'inertia_scale',
                                                'base_mass_scale', 'base_inertia_scale')},
    'plant.uncertainty.payload.mass': 'kg', 'plant.uncertainty.payload.inertia': 'kg*m^2',
    'plant.uncertainty.payload.offset': 'm',
    'plant.disturbance.amplitude': 'N*m', 'plant.disturbance.omega': 'rad/s',
    'plant.disturbance.phase_step': 'rad', 'plant.disturbance.values': 'N*m',
    'plant.disturbance.std': 'N*m', 'plant.disturbance.cutoff_hz': 'Hz',
    'plant.disturbance.n_components': '-',
    'controller.trajectory.center': 'rad', 'controller.trajectory.amplitude': 'rad',
    'controller.trajectory.omega': 'rad/s', 'controller.trajectory.phase': 'rad',
    'robot.base.mass': 'kg', 'robot.base.inertia': 'kg*m^2', 'robot.base.mount.xyz': 'm',
    'robot.base.mount.rpy': 'rad',
}
#: Factor columns that hold names, not quantities.
LABELS = ('initial_error.direction',)
_GAIN = 'controller.gains.'


def axis_label(column: str) -> str:
    """A factor column with its unit, for an axis: ``dt (s)``; a label column says so, and a
    column of no known unit (a whole section, a new key) says that."""
    if column in LABELS:
        return f'{column} (a name)'
    key = re.sub(r'\[\d+\]', '', column)
    unit = UNITS.get(key)
    if unit is None and key.startswith(_GAIN):
        from fftsm_controller.law.gains import GAIN_SPECS

        spec = {g.name: g for g in GAIN_SPECS}.get(key[len(_GAIN):])
        found = re.search(r'\(([^()]*)\)\.?$', spec.description) if spec is not None else None
        unit = found.group(1) if found else None
    return f'{column} ({unit})' if unit is not None else f'{column} (unit not known)'


def _settled(row: Row, key: str) -> float | None:
    value = row.get(key)
    return float(value) if row['status'] == 'ok' and value is not None else None


def _label(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.3g}'
    return str(value)


def _bound_lines(ax: Any, rows: Sequence[Row]) -> None:
    sliding = sorted({r['theorem1_sliding_bound_s'] for r in rows
                      if r['theorem1_sliding_bound_s'] is not None})
    totals = sorted({r['theorem1_sliding_bound_s'] + r['theorem1_reaching_bound_s']
                     for r in rows if r['theorem1_sliding_bound_s'] is not None
                     and r['theorem1_reaching_bound_s'] is not None})
    for i, value in enumerate(sliding[:6]):
        ax.axhline(value, color='k', ls='--', lw=1.0,
                   label=f'Theorem 1 bound, sliding phase (surface gains): {value:.2f} s'
                   if i == 0 else None)
    for i, value in enumerate(totals[:6]):
        ax.axhline(value, color='0.4', ls=':', lw=1.2,
                   label=f'sliding + nominal reaching bounds: {value:.2f} s' if i == 0 else None)


def plot_settling_vs_initial_error(rows: Sequence[Row], path: Path) -> None:
    """Settling time (position and velocity) against ||e1(0)|| on a log axis, with the
    Theorem 1 bounds; runs that never settled sit at their end time, failed runs at 0."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.6), constrained_layout=True)
    x_all = np.array([float(r['e1_0_norm_rad']) for r in rows])
    for key, label, colour in _PANELS:
        points = [(float(r['e1_0_norm_rad']), t) for r in rows
                  if (t := _settled(r, key)) is not None]
        if points:
            xs, ys = zip(*points, strict=True)
            ax.scatter(xs, ys, s=16, color=colour, alpha=0.75, label=f'settling time, {label}')
            worst: dict[float, float] = {}
            for x, y in points:
                worst[x] = max(worst.get(x, 0.0), y)
            order = sorted(worst)
            ax.plot(order, [worst[x] for x in order], color=colour, lw=0.8, alpha=0.6)
    unsettled = [(float(r['e1_0_norm_rad']), float(r['duration_s'])) for r in rows
                 if r['status'] == 'ok' and r[POSITION] is None]
    if unsettled:
        xs, ys = zip(*unsettled, strict=True)
        ax.scatter(xs, ys, s=30, marker='^', facecolors='none', edgecolors='tab:purple',
                   label='not settled by the end of the run (plotted at its end)')
    failed = [float(r['e1_0_norm_rad']) for r in rows if r['status'] != 'ok']
    if failed:
        ax.scatter(failed, np.zeros(len(failed)), s=30, marker='x', color='tab:red',
                   label=f'run failed ({len(failed)}; plotted at 0)')
    _bound_lines(ax, rows)
    ax.set_xscale('log')
    if x_all.size:
        ax.set_xlim(x_all.min() / 1.6, x_all.max() * 1.6)
    ax.set_ylim(bottom=-0.1)
    ax.set_xlabel('initial position error ||e1(0)|| = ||q0 - q_d(0)|| (rad)')
    ax.set_ylabel('settling time (s)')
    ax.set_title('Settling time against the initial error (the fixed-time claim)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=7, loc='upper left')
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def plot_factor(rows: Sequence[Row], column: str, path: Path) -> None:
    """Settling time per value of one factor: box + strip per value (few values) or a
    scatter against the value (many, e.g. random draws). One panel each for position and
    velocity; the counts of unsettled and failed runs are written above each box."""
    plt = pyplot()
    distinct: dict[str, Any] = {}
    for row in rows:
        distinct.setdefault(repr(row[column]), row[column])
    values = list(distinct.values())
    numeric = _numeric(values)
    if numeric:
        values.sort()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True, sharey=True)
    jitter = np.random.default_rng(0)
    for ax, (key, label, colour) in zip(axes, _PANELS, strict=True):
        if len(values) <= MAX_CATEGORIES:
            groups = [[t for r in rows if r[column] == v and (t := _settled(r, key)) is not None]
                      for v in values]
            positions = np.arange(1, len(values) + 1)
            filled = [i for i, g in enumerate(groups) if g]
            if filled:
                ax.boxplot([groups[i] for i in filled], positions=positions[filled],
                           widths=0.5, showfliers=False)
            for pos, group in zip(positions, groups, strict=True):
                ax.scatter(pos + jitter.uniform(-0.15, 0.15, len(group)), group, s=10,
                           color=colour, alpha=0.7, zorder=3)
            for pos, value in zip(positions, values, strict=True):
                group_rows = [r for r in rows if r[column] == value]
                missing = sum(r['status'] == 'ok' and r[key] is None for r in group_rows)
                failed = sum(r['status'] != 'ok' for r in group_rows)
                notes = ([f'{missing} n.s.'] if missing else []) + \
                    ([f'{failed} failed'] if failed else [])
                if notes:
                    ax.annotate('\n'.join(notes), (pos, 0.98),
                                xycoords=('data', 'axes fraction'), ha='center', va='top',
                                fontsize=7, color='tab:red')
            ax.set_xticks(positions, [_label(v) for v in values], rotation=30, fontsize=8)
            ax.set_xlim(0.5, len(values) + 0.5)
            ax.margins(y=0.15)  # room for the counts above the boxes
        else:
            points = [(float(r[column]), t) for r in rows
                      if (t := _settled(r, key)) is not None] if numeric else []
            if points:
                xs, ys = zip(*points, strict=True)
                ax.scatter(xs, ys, s=12, color=colour, alpha=0.7)
                low, high = min(xs), max(xs)
                if low > 0.0 and high / low > 100.0:
                    ax.set_xscale('log')
        ax.set_xlabel(axis_label(column))
        ax.set_title(f'settling time, {label}', fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel('settling time (s)')
    fig.suptitle(f'Settling time per value of {column} (n.s.: not settled by the end)',
                 fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _file_name(column: str) -> str:
    return 'settling_by_' + re.sub(r'[^A-Za-z0-9_.-]+', '_', column) + '.png'


def plot_study(study: Study, rows: Sequence[Row], out: Path) -> list[Path]:
    """Every plot of a study; returns the files written.

    ``settling_vs_initial_error.png`` when the initial error takes more than one value, and
    ``settling_by_<factor column>.png`` for every factor column that takes more than one.
    """
    written: list[Path] = []
    e1_0 = {round(float(r['e1_0_norm_rad']), 12) for r in rows}
    if len(e1_0) > 1 and not any(math.isnan(x) for x in e1_0):
        path = out / 'settling_vs_initial_error.png'
        plot_settling_vs_initial_error(rows, path)
        written.append(path)
    for column in study.input_columns:
        if len({repr(r[column]) for r in rows}) > 1:
            path = out / _file_name(column)
            plot_factor(rows, column, path)
            written.append(path)
    return written
