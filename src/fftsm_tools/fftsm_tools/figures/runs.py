"""Plots of runs (headless time series or series read back from bags), one or several overlaid.

Every function takes ``runs``: run label -> series mapping with the keys of
:data:`fftsm_tools.headless.loop.SERIES` (those present are plotted) and writes PNG files. A series
read from a bag may lack rows (NaN: decimated introspection, a lost message): only the rows it
has are drawn, as dots joined by a line when some are missing, never as an empty axis. Every
function returns the arrays it drew (:data:`Drawn`), which :func:`plot_run` also saves beside
the figures.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fftsm_tools.analysis.metrics import POSITION_TOL, VELOCITY_TOL, attitude_angle
from fftsm_tools.figures.backend import pyplot

Series = Mapping[str, NDArray[np.float64]]
#: PNG encoding of the figures: zlib's fastest level (the files are a few percent larger).
PNG = {'dpi': 120, 'pil_kwargs': {'compress_level': 1}}


def save_png(fig: Any, path: Path) -> None:
    """``fig`` as a PNG (:data:`PNG`), its log axes' ticks made only where they are drawn
    (:mod:`~fftsm_tools.figures.ticks`: the same image; 0.94 of the CPU time of a report's
    figures, 3 interleaved pairs, warm)."""
    from fftsm_tools.figures.ticks import trim_log_ticks

    trim_log_ticks(fig)
    fig.savefig(path, **PNG)


#: Fixed margins (figure fractions) instead of a layout engine measuring every label.
_MARGINS = {'left': 0.09, 'right': 0.98, 'bottom': 0.12, 'top': 0.91}
#: A title over a logarithmic axis, put at the axes' top: matplotlib would first look for
#: tick labels or an offset text in its way (a pass over the y axis's ticks before the draw:
#: 8 % of two such figures' CPU time, measured); such an axis has neither above it.
LOG_TITLE = {'y': 1.0}
#: What a figure shows: line label -> (t, y) of the points drawn.
Drawn = dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]


def _draw(ax: Any, t: NDArray[np.float64], y: NDArray[np.float64], label: str, drawn: Drawn,
          log: bool = False, **style: Any) -> None:
    """Plot the finite points of ``y`` against ``t``; dots as well when some are missing."""
    known = np.isfinite(y)
    if not known.all():
        style = {'marker': '.', 'markersize': 2.5, **style}
    (ax.semilogy if log else ax.plot)(t[known], y[known], label=label, **style)
    drawn[label] = (t[known], y[known])


def _mark_events(ax: Any, events: Sequence[tuple[float, str]]) -> None:
    for t, label in events:
        ax.axvline(t, color='tab:red', lw=0.8, ls=':')
        ax.annotate(label, (t, 1.0), xycoords=('data', 'axes fraction'), fontsize=7,
                    rotation=90, va='top', ha='right', color='tab:red')


#: Line styles that tell overlaid runs apart where their curves coincide (cases 1 and 3).
_STYLES = ('-', '--', '-.', ':', (0, (5, 1, 1, 1)), (0, (1, 1)))


def plot_joints(series: Series, key: str, ylabel: str, title: str, path: Path,
                events: Sequence[tuple[float, str]] = (), t_max: float | None = None,
                labels: Sequence[str] | None = None, linthresh: float | None = None) -> Drawn:
    """One curve per joint (or per ``labels`` entry) of ``series[key]`` against time (paper
    figures 1-3 style). ``linthresh``: a symlog axis, linear within +-linthresh (torques:
    kN*m at the start beside tens of N*m after)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    fig.subplots_adjust(**_MARGINS)
    t = series['t']
    x = series[key]
    drawn: Drawn = {}
    for i in range(x.shape[1]):
        label = labels[i] if labels is not None else (
            f'joint {i + 1}' if x.shape[1] == 7 else f'{i + 1}')
        _draw(ax, t, x[:, i], label, drawn, lw=1.0)
    if linthresh is not None:
        ax.set_yscale('symlog', linthresh=linthresh)
        ylabel += f' (symlog, linear within +-{linthresh:g})'
    ax.set_xlabel('t (s)')
    ax.set_ylabel(ylabel)
    ax.set_title(title, **(LOG_TITLE if linthresh is not None else {}))
    if t_max is not None and min(t_max, t[-1]) > t[0]:  # (a run of one sample: no span)
        ax.set_xlim(t[0], min(t_max, t[-1]))
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=4, fontsize=8)
    _mark_events(ax, events)
    save_png(fig, path)
    plt.close(fig)
    return drawn


def plot_joint_panels(series: Series, key: str, unit: str, title: str, path: Path,
                      events: Sequence[tuple[float, str]] = ()) -> Drawn:
    """``||x||`` of ``series[key]`` on a log axis beside one small panel per joint (no joint
    hidden under another): drawn lines ``norm`` and ``joint i``."""
    plt = pyplot()
    t, x = series['t'], series[key]
    n = x.shape[1]
    fig = plt.figure(figsize=(10, 5.2))
    grid = fig.add_gridspec(n, 2, width_ratios=(1.3, 1.0), left=0.08, right=0.98,
                            bottom=0.1, top=0.91, wspace=0.22, hspace=0.12)
    drawn: Drawn = {}
    norm_ax = fig.add_subplot(grid[:, 0])
    known: NDArray[np.bool_] = np.asarray(np.isfinite(x).all(axis=1))
    norm = np.where(known, np.linalg.norm(np.where(known[:, None], x, 0.0), axis=1), np.nan)
    _draw(norm_ax, t, np.maximum(norm, 1e-12), 'norm', drawn, log=True, color='k', lw=1.0)
    norm_ax.set_xlabel('t (s)')
    norm_ax.set_ylabel(f'||{key}|| ({unit}, log)')
    norm_ax.grid(True, which='both', alpha=0.3)
    _mark_events(norm_ax, events)
    first = None
    for i in range(n):
        ax = fig.add_subplot(grid[i, 1], sharex=first)
        first = first or ax
        label = f'joint {i + 1}'
        _draw(ax, t, x[:, i], label, drawn, lw=0.9, color=f'C{i % 10}')
        ax.text(0.99, 0.9, label, transform=ax.transAxes, ha='right', va='top', fontsize=7)
        ax.tick_params(labelsize=6)
        ax.yaxis.set_major_locator(plt.MaxNLocator(3))
        ax.grid(True, alpha=0.3)
        if i < n - 1:
            ax.tick_params(labelbottom=False)
        for at, _ in events:
            ax.axvline(at, color='tab:red', lw=0.8, ls=':')
    ax.set_xlabel(f't (s); {key} per joint ({unit})', fontsize=8)
    fig.suptitle(title)
    save_png(fig, path)
    plt.close(fig)
    return drawn


def plot_overlay_norm(runs: Mapping[str, Series], key: str, tol: float, ylabel: str,
                      title: str, path: Path, events: Sequence[tuple[float, str]] = ()
                      ) -> Drawn:
    """``max_i |x_i|`` of several runs on a log axis with the settling band (figures 5-6)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    fig.subplots_adjust(**{**_MARGINS, 'right': 0.76})  # the legend beside, not on, the curves
    drawn: Drawn = {}
    for i, (label, series) in enumerate(runs.items()):
        x = np.abs(series[key])
        peak = np.where(np.isfinite(x).all(axis=1), np.max(x, axis=1), np.nan)
        # Wider first lines under narrower, differently dashed later ones: runs whose curves
        # coincide (paper cases 1 and 3) both stay visible.
        _draw(ax, series['t'], np.maximum(peak, 1e-12), label, drawn, log=True,
              lw=max(3.2 - 0.7 * i, 1.0), ls=_STYLES[i % len(_STYLES)], alpha=0.85)
    ax.axhline(tol, color='k', ls='--', lw=0.8, label=f'tolerance {tol:g}')
    ax.set_xlabel('t (s)')
    ax.set_ylabel(ylabel)
    ax.set_title(title, **LOG_TITLE)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    _mark_events(ax, events)
    save_png(fig, path)
    plt.close(fig)
    return drawn


def plot_base(runs: Mapping[str, Series], path: Path) -> Drawn:
    """Base attitude angle from the identity (rad): the free-floating signature."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.5))
    fig.subplots_adjust(**{**_MARGINS, 'bottom': 0.14})
    drawn: Drawn = {}
    for label, series in runs.items():
        if 'base_quaternion' in series:
            angle = attitude_angle(series['base_quaternion'])
            known = np.isfinite(angle)  # a bag has the base pose every odom_every steps only
            ax.plot(series['t'][known], angle[known], label=label)
            drawn[label] = (series['t'][known], angle[known])
    ax.set_xlabel('t (s)')
    ax.set_ylabel('base attitude angle (rad)')
    ax.set_title('Base rotation caused by the arm (free-floating base)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save_png(fig, path)
    plt.close(fig)
    return drawn


#: The torque panels' symlog threshold (N*m).
TORQUE_LINTHRESH = 10.0
#: The file beside the figures of :func:`plot_run` that holds the arrays they draw: keys
#: ``<figure stem>|<line label>|t`` and ``...|y``.
FIGURE_DATA = 'figure_data.npz'


def plot_run(runs: Mapping[str, Series], out: Path,
             events: Sequence[tuple[float, str]] = ()) -> list[Path]:
    """The standard figure set of one or several runs and :data:`FIGURE_DATA`; returns the
    figures written."""
    from fftsm_msgs_py.contract import C_HAT_LABELS

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    figures: dict[str, Drawn] = {}
    first_label, first = next(iter(runs.items()))
    for key, unit, name, what in (('e1', 'rad', 'position_error.png', 'q - q_d'),
                                  ('e2', 'rad/s', 'velocity_error.png', 'qdot - qdot_d')):
        if key in first:
            figures[name] = plot_joint_panels(first, key, unit,
                                              f'{first_label}: {key} = {what}', out / name,
                                              events)
            written.append(out / name)
    panels = [('tau', 'tau (N*m)', 'torque.png', None, TORQUE_LINTHRESH),
              ('s', 's (rad/s)', 'sliding_variable.png', None, None),
              ('c_hat', 'c_hat (-)', 'adaptive_estimates.png', C_HAT_LABELS, None)]
    for key, ylabel, name, labels, linthresh in panels:
        if key in first:
            figures[name] = plot_joints(first, key, ylabel, f'{first_label}: {key}', out / name,
                                        events, labels=labels, linthresh=linthresh)
            written.append(out / name)
    if 'e1' in first:
        figures['position_error_norm.png'] = plot_overlay_norm(
            runs, 'e1', POSITION_TOL, 'max_i |e1_i| (rad)', 'Position error',
            out / 'position_error_norm.png', events)
        figures['velocity_error_norm.png'] = plot_overlay_norm(
            runs, 'e2', VELOCITY_TOL, 'max_i |e2_i| (rad/s)', 'Velocity error',
            out / 'velocity_error_norm.png', events)
        written += [out / 'position_error_norm.png', out / 'velocity_error_norm.png']
    if 'base_quaternion' in first:
        figures['base_attitude.png'] = plot_base(runs, out / 'base_attitude.png')
        written.append(out / 'base_attitude.png')
    save_figure_data(out, figures)
    return written


def save_figure_data(out: Path, figures: Mapping[str, Drawn]) -> Path:
    """:data:`FIGURE_DATA` in ``out``: what each figure (by file name) drew, so that a test or
    a reader compares the plotted lines with the series instead of looking at pixels."""
    arrays = {f'{Path(name).stem}|{label}|{axis}': xy[i]
              for name, drawn in figures.items() for label, xy in drawn.items()
              for i, axis in enumerate('ty')}
    savez: Any = np.savez_compressed
    savez(out / FIGURE_DATA, **arrays)
    return out / FIGURE_DATA
