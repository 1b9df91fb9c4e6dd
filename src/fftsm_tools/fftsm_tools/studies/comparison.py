"""The comparison of laws on one scenario (``fftsm compare``, docs/comparison.md): each run
the scenario with its ``controller.law`` replaced (``law_options`` cleared, so every law runs
with its documented defaults, or with the options given), headless, so the numbers are
deterministic; each law's summary (its metrics, the transient, a common second-half window, the
surface at a small error), the Markdown tables and the torque overlay.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: The proposed law, compared against the laws of fftsm_controller.law.comparison.
PROPOSED = 'nfsms'
PROPOSED_DESCRIPTION = 'the proposed adaptive NFSMS law, eqs. (7)-(24)'


def law_names() -> dict[str, str]:
    """Every built-in law of the comparison, name -> one-line description (the proposed one
    first)."""
    from fftsm_controller.law.comparison import COMPARISON_LAWS

    return {PROPOSED: PROPOSED_DESCRIPTION,
            **{name: entry.description for name, entry in COMPARISON_LAWS.items()}}


def describe_laws(names: Sequence[str]) -> dict[str, str]:
    """``names`` -> one-line description: a built-in law's, a plug-in's docstring line.

    Raises:
        ToolsError: no names, or an unknown or broken law (the message lists the known ones).
    """
    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.plugins import resolve_law
    from fftsm_tools.errors import ToolsError

    if not names:
        raise ToolsError('--laws: no law named')
    builtin = law_names()
    out: dict[str, str] = {}
    for name in names:
        try:
            plugin = None if name in builtin else resolve_law(name)
        except LawError as err:
            raise ToolsError(f'--laws: {err}') from err
        out[name] = builtin[name] if plugin is None else plugin.description
    return out


def with_law(scenario: Any, law: str, options: Mapping[str, Any] | None = None) -> Any:
    """``scenario`` with its ``controller.law`` replaced by ``law`` and its options by
    ``options`` (none: the law's defaults)."""
    from fftsm_tools.scenario import parse_scenario

    document = dict(scenario.document)
    document['controller'] = {**document['controller'], 'law': law,
                              'law_options': dict(options or {})}
    return parse_scenario(document, scenario.source)


#: Where the surface figure of the table is taken: e1 = this in the first joint, 0 elsewhere.
SURFACE_PROBE_RAD = 1e-3


def surface_error_part(law: str, gains: Any) -> float | None:
    """``phi_1(e1)`` (rad/s) of the surface of ``law``, a surface law (None for the others),
    at e1 = SURFACE_PROBE_RAD in joint 1 and 0 elsewhere, e2 = 0: the surface value a position
    error of that size makes, and so, for a residual s, the position error it leaves."""
    from fftsm_controller.law.comparison_surfaces import (
        cao_surface,
        classic_fixed_time_surface,
        ni_surface,
    )
    from fftsm_controller.law.surface import NfsmsSurface

    factories: dict[str, Any] = {PROPOSED: NfsmsSurface, 'nfsms_no_adaptive': NfsmsSurface,
                                 'classic_fixed_time': classic_fixed_time_surface,
                                 'ni': ni_surface, 'cao': cao_surface}
    factory = factories.get(law)
    if factory is None:
        return None
    e1 = np.zeros(7)
    e1[0] = SURFACE_PROBE_RAD
    return float(factory(gains).evaluate(e1, np.zeros(7)).s[0])


def transient(series: Mapping[str, NDArray[np.float64]]) -> dict[str, float | None]:
    """The start of a run: when the peak torque comes (s) and how much of it is the adaptive
    term (``|u_ad| / |tau|`` of that joint at that step; None for a law without one), and
    ``max_i |s_i(0)|`` (rad/s)."""
    tau = np.abs(series['tau'])
    if not tau.size:
        return {'peak_torque_t_s': None, 'peak_u_ad_share': None, 'max_abs_s0': None}
    k, j = np.unravel_index(int(np.argmax(tau)), tau.shape)
    u_ad = series.get('u_ad')
    share = None if u_ad is None or not np.isfinite(u_ad[k, j]) or not tau[k, j] \
        else float(abs(u_ad[k, j]) / tau[k, j])
    s = series.get('s')
    return {'peak_torque_t_s': float(series['t'][k]), 'peak_u_ad_share': share,
            'max_abs_s0': None if s is None or not np.isfinite(s[0]).all()
            else float(np.abs(s[0]).max())}


def law_summary(series: Mapping[str, NDArray[np.float64]], metrics: Mapping[str, Any]
                ) -> dict[str, Any]:
    """The comparison figures of one run: its metrics, plus a common window.

    The run's own metrics (:func:`~fftsm_tools.analysis.metrics.compute_metrics`: settling
    times, final errors, RMS after settling, peak torque, chattering index after settling,
    ...) and, under ``second_half``, the RMS errors and the chattering index over the second
    half of the run, the same window for every law, so laws that settle late or never compare
    on equal terms.
    """
    from fftsm_tools.analysis.metrics import chattering_index, rms_after

    if 'divergence' in metrics:  # (the series end with the sample that tripped the check)
        series = {name: values[:-1] for name, values in series.items()}
    t = series['t']
    if not t.size:
        return {**metrics, 'second_half': {'from_s': None, 'rms_error': {
            'position': None, 'velocity': None}, 'chattering_index': None, 'rms_s': None},
            'transient': transient(series)}
    half = float(t[0] + (t[-1] - t[0]) / 2.0)
    return {
        **metrics,
        'second_half': {
            'from_s': half,
            'rms_error': {'position': rms_after(t, series['e1'], half),
                          'velocity': rms_after(t, series['e2'], half)},
            'chattering_index': chattering_index(t, series['tau'], half),
            'rms_s': (rms_after(t, series['s'], half)
                      if 's' in series and np.isfinite(series['s'][t >= half]).all()
                      else None),
        },
        'transient': transient(series),
    }


def _fmt(x: float | str | None, spec: str, none: str = 'never') -> str:
    """``x`` in ``spec``; ``none`` for None, a text (``'diverged'``) as it is."""
    return none if x is None else x if isinstance(x, str) else format(x, spec)


def comparison_markdown(laws: Mapping[str, Mapping[str, Any]],
                        descriptions: Mapping[str, str]) -> str:
    """The Markdown table of ``comparison.json``'s laws, then one line per law."""
    lines = ['| law | t_s e1 (s) | t_s e2 (s) | final abs e1 (rad) | final abs e2 (rad/s) | '
             'RMS e1, 2nd half (rad) | RMS e2, 2nd half (rad/s) | peak abs tau (N*m) | '
             'TV of tau, whole run (N*m) | chattering, 2nd half (N*m/s) |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for name, m in laws.items():
        ts, fe, half = m['settling_time_s'], m['final_abs_error'], m['second_half']
        lines.append(
            f'| {name} | {_fmt(ts["position"], ".3f")} | {_fmt(ts["velocity"], ".3f")} | '
            f'{_fmt(fe["position"], ".2e", "n/a")} | {_fmt(fe["velocity"], ".2e", "n/a")} | '
            f'{_fmt(half["rms_error"]["position"], ".2e")} | '
            f'{_fmt(half["rms_error"]["velocity"], ".2e")} | '
            f'{_fmt(m["peak_torque_Nm"], ".0f", "n/a")} | '
            f'{_fmt(m["torque_total_variation_Nm"], ".0f", "n/a")} | '
            f'{_fmt(half["chattering_index"], ".1f", "n/a")} |')
    lines += ['', '| law | peak abs tau at t (s) | u_ad share of that peak | max abs s(0) '
              '(rad/s) | RMS s, 2nd half (rad/s) | phi_1 at e1_1 = 1e-3 rad (rad/s) |',
              '|---|---|---|---|---|---|']
    for name, m in laws.items():
        start, half = m['transient'], m['second_half']
        lines.append(
            f'| {name} | {_fmt(start["peak_torque_t_s"], ".3f", "n/a")} | '
            f'{_fmt(start["peak_u_ad_share"], ".0%", "n/a")} | '
            f'{_fmt(start["max_abs_s0"], ".2f", "n/a")} | '
            f'{_fmt(half["rms_s"], ".1e", "n/a")} | '
            f'{_fmt(m.get("surface_phi_rad_s"), ".4f", "n/a")} |')
    lines.append('')
    lines += [f'- `{name}`: {descriptions[name]}' for name in laws]
    lines += [f'- `{name}` {m["divergence"]["reason"]}' for name, m in laws.items()
              if 'divergence' in m]
    return '\n'.join(lines) + '\n'


def plot_torque_overlay(runs: Mapping[str, Mapping[str, NDArray[np.float64]]],
                        path: Path) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """``max_i |tau_i|`` of several runs against time, log axis (N*m); the lines drawn."""
    from fftsm_tools.figures.backend import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
    drawn = {}
    for label, series in runs.items():
        peak = np.maximum(np.max(np.abs(series['tau']), axis=1), 1e-6)
        ax.semilogy(series['t'], peak, lw=1.0, label=label)
        drawn[label] = (series['t'], peak)
    ax.set_xlabel('t (s)')
    ax.set_ylabel('max_i |tau_i| (N*m)')
    ax.set_title('Joint torque')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return drawn


def run_comparison(scenario: Any, laws: Sequence[str], progress: bool = False,
                   options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Run ``scenario`` once per law (with its ``options``, if any); return law -> RunResult,
    in ``laws`` order."""
    from fftsm_tools.headless.loop import run_headless

    results = {}
    for i, name in enumerate(laws, 1):
        if progress:
            print(f'[{i}/{len(laws)}] {scenario.name}: {name}', file=sys.stderr)
        results[name] = run_headless(with_law(scenario, name, (options or {}).get(name)),
                                     progress=progress)
    return results
