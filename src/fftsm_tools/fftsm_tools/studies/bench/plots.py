"""The plots of ``fftsm bench`` (docs/benchmark.md "The outputs"), drawn from ``bench.json``'s
content: the robustness curves (a panel a perturbation, a line a law), the heat map law x
perturbation, and the settling time against the initial error with Theorem 1's bound.

Each function returns what its axes hold, read back from matplotlib's line objects (the
tests compare that with bench.json).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fftsm_tools.figures.backend import pyplot

Line = tuple[list[float], list[float]]
Curves = dict[str, dict[str, Line]]
_SCALE = {'s': (1e3, 'ms'), 'rad': (1.0, 'rad'), '-': (100.0, '%'), 'N*m': (1.0, 'N*m'),
          'N*s': (1.0, 'N*s')}


def _colours(laws: list[str]) -> dict[str, Any]:
    plt = pyplot()
    cmap = plt.get_cmap('tab10')
    return {law: cmap(i % 10) for i, law in enumerate(laws)}


def plot_robustness(doc: Mapping[str, Any], path: Path) -> Curves:
    """One panel a perturbation: x its physical level, y the fraction of successful runs, a
    line a law (the proposed one thick), the legend outside the panels."""
    plt = pyplot()
    kinds = list(doc['perturbations'])
    laws = list(doc['laws'])
    colours = _colours(laws)
    cols = min(3, len(kinds))
    rows = math.ceil(len(kinds) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols + 2.2, 3.2 * rows),
                             squeeze=False, constrained_layout=True)
    curves: Curves = {}
    for i, kind in enumerate(kinds):
        ax = axes[i // cols][i % cols]
        factor, unit = _SCALE.get(doc['perturbations'][kind]['unit'], (1.0, '?'))
        for law in laws:
            r = doc['laws'][law]['robustness'][kind]
            x = [factor * v for v in r['levels']]
            ax.plot(x, r['success_fraction'], marker='o', ms=3, color=colours[law],
                    lw=2.4 if law == 'nfsms' else 1.2, label=law)
        curves[kind] = {law: ([float(v) / factor for v in line.get_xdata()],
                              [float(v) for v in line.get_ydata()])
                        for law, line in zip(laws, ax.get_lines(), strict=True)}
        ax.set_title(kind.replace('_', ' '))
        ax.set_xlabel(f'{_axis(kind, doc)} ({unit})')
        ax.set_ylabel('successful runs (fraction)')
        ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
    for j in range(len(kinds), rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc='outside right center', fontsize=8, title='law')
    fig.suptitle(f'Robustness on {doc["settings"]["scenario_name"]}: share of runs that '
                 f'settle ({doc["settings"]["seeds"]} seeds a level)')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return curves


def _axis(kind: str, doc: Mapping[str, Any]) -> str:
    from fftsm_tools.studies.bench.perturbations import PERTURBATIONS

    return PERTURBATIONS[kind].axis if kind in PERTURBATIONS else kind


def plot_heatmap(doc: Mapping[str, Any], path: Path) -> np.ndarray[Any, Any]:
    """The robustness score of each law (rows) and perturbation (columns), written in each
    cell; returns the matrix drawn."""
    plt = pyplot()
    kinds = list(doc['perturbations'])
    laws = list(doc['laws'])
    matrix = np.array([[doc['laws'][law]['robustness'][k]['score'] for k in kinds]
                       for law in laws], dtype=float)
    fig, ax = plt.subplots(figsize=(1.3 * len(kinds) + 3.0, 0.5 * len(laws) + 1.6),
                           constrained_layout=True)
    image = ax.imshow(matrix, cmap='RdYlGn', vmin=0.0, vmax=1.0, aspect='auto')
    ax.set_xticks(range(len(kinds)), [k.replace('_', ' ') for k in kinds], rotation=20)
    ax.set_yticks(range(len(laws)), laws)
    for i in range(len(laws)):
        for j in range(len(kinds)):
            ax.text(j, i, f'{matrix[i, j]:.2f}', ha='center', va='center', fontsize=8)
    fig.colorbar(image, ax=ax, label='robustness (mean success fraction)')
    ax.set_title('Robustness score, law x perturbation')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    result: np.ndarray[Any, Any] = image.get_array().data
    return result


def plot_settling(doc: Mapping[str, Any], path: Path) -> dict[str, Line]:
    """Settling time against ``||e1(0)||`` (log axis), a line a law, runs that did not settle
    as open markers at the run's duration; the proposed law's Theorem 1 bound (sliding plus
    nominal reaching phase) as a dashed line."""
    plt = pyplot()
    laws = [law for law in doc['laws'] if doc['laws'][law]['initial_error'] is not None]
    colours = _colours(list(doc['laws']))
    duration = float(doc['settings']['duration_s'])
    fig, ax = plt.subplots(figsize=(7.5, 5.6), constrained_layout=True)
    curves: dict[str, Line] = {}
    for law in laws:
        ie = doc['laws'][law]['initial_error']
        points = [(x, t) for x, t in zip(ie['e1_0_norm_rad'], ie['settling_time_s'],
                                         strict=True) if t is not None]
        line, = ax.plot([p[0] for p in points], [p[1] for p in points], marker='o', ms=4,
                        color=colours[law], lw=2.4 if law == 'nfsms' else 1.2, label=law)
        curves[law] = ([float(v) for v in line.get_xdata()],
                       [float(v) for v in line.get_ydata()])
        # Runs with no settling time, at the top, a row a law (so that none hides another):
        # open triangles for runs that ran to the end unsettled, crosses for divergences.
        top = duration * (1.0 + 0.035 * (laws.index(law) + 1))
        status = ie.get('status') or ['ok'] * len(ie['settling_time_s'])
        rows = [(x, st) for x, t, st in zip(ie['e1_0_norm_rad'], ie['settling_time_s'],
                                            status, strict=True) if t is None]
        for ran_out, marker in ((True, '^'), (False, 'x')):  # (False: diverged or failed)
            missed = [x for x, st in rows if (st == 'ok') == ran_out]
            if missed and ran_out:
                ax.scatter(missed, [top] * len(missed), marker=marker, s=36,
                           facecolors='none', edgecolors=colours[law], linewidths=1.2)
            elif missed:
                ax.scatter(missed, [top] * len(missed), marker=marker, s=36,
                           color=colours[law], linewidths=1.2)
    nfsms = doc['laws'].get('nfsms', {}).get('initial_error')
    if nfsms is not None and nfsms['theorem1_sliding_bound_s'] is not None:
        total = nfsms['theorem1_sliding_bound_s'] + (nfsms['theorem1_reaching_bound_s'] or 0.0)
        ax.axhline(total, color='k', ls='--', lw=1.0,
                   label=f'Theorem 1 bound (nfsms, tuned gains): {total:.2f} s')
    ax.axhline(duration, color='0.6', ls=':', lw=1.0,
               label='end of the run (above: not settled, open; diverged, x)')
    ax.set_xscale('log')
    ax.set_xlabel('initial position error ||e1(0)|| (rad)')
    ax.set_ylabel('settling time, |e1| <= 1e-3 rad (s)')
    ax.set_title('Settling time against the initial error', fontsize=10)
    ax.grid(True, which='both', alpha=0.3)
    fig.legend(fontsize=7, loc='outside lower center', ncols=3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return curves
