"""What ``fftsm tune`` leaves in its directory (docs/tuning.md): the tuned scenario and node
parameters, the summary, every trial, and the plots.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from fftsm_tools.studies.tuning.space import SearchSpace
from fftsm_tools.studies.tuning.study import TrialRecord, TuneResult, trial_document

SCENARIO_YAML = 'scenario.yaml'
NODE_YAML = 'controller_node.yaml'
SUMMARY_JSON = 'summary.json'
TRIALS_CSV = 'trials.csv'
PARETO_PNG = 'pareto.png'
CONVERGENCE_PNG = 'convergence.png'


def tuned_document(base: Mapping[str, Any], source: Path | None, space: SearchSpace,
                   best: TrialRecord) -> dict[str, Any]:
    """The base scenario with the best trial's gains, its robot's URDF path made absolute (so
    the file works from the output directory)."""
    doc = trial_document(base, space, best.params)
    robot = doc.get('robot')
    if isinstance(robot, Mapping) and isinstance(robot.get('urdf'), str) and source is not None:
        urdf = str(robot['urdf'])
        if not urdf.startswith('package://') and not Path(urdf).is_absolute():
            doc['robot'] = {**robot, 'urdf': str((source.parent / urdf).resolve())}
    about = f'gains tuned by fftsm tune (law {space.law}, trial {best.number})'
    doc['description'] = f'{doc.get("description", "")} [{about}]'.strip()
    return doc


def _yaml_gains(values: Mapping[str, Any]) -> dict[str, Any]:
    return {k: [float(x) for x in v] if isinstance(v, list | tuple) else float(v)
            for k, v in values.items()}


def node_parameters(scenario_path: Path, space: SearchSpace, best: TrialRecord
                    ) -> dict[str, Any]:
    """The ``controller_node`` parameters file: the tuned scenario, the law and its gains."""
    from fftsm_tools.studies.tuning.space import shared_gain_names

    params: dict[str, Any] = {'scenario': str(scenario_path.resolve()), 'law': space.law}
    if space.target == 'gains':
        params.update(_yaml_gains(best.gains))
    else:  # (a baseline's per-joint scales are node parameters; its options are in the file)
        params.update(_yaml_gains({k: v for k, v in best.gains.items()
                                   if k in shared_gain_names(space.law)}))
    return {'controller_node': {'ros__parameters': params}}


def summary(result: TuneResult) -> dict[str, Any]:
    """``summary.json``: the best trial, the counts, the settings."""
    trials = result.trials
    best = result.best
    feasible = [t for t in trials if t.outcome.feasible]
    diverged = [t for t in trials if t.outcome.status != 'ok']
    settings = result.settings
    doc: dict[str, Any] = {
        'scenario': settings.scenario_name, 'law': settings.space.law,
        'sampler': settings.sampler, 'seed': settings.seed,
        'objectives': list(settings.objectives),
        'torque_limit_Nm': list(settings.torque_limit),
        'trials': len(trials), 'trials_this_run': result.run_now,
        'feasible': len(feasible), 'infeasible': len(trials) - len(feasible),
        'diverged': len(diverged), 'interrupted': result.interrupted,
        'any_feasible': bool(feasible),
        'wall_s': round(result.wall_s, 3),
    }
    if best is not None:
        doc['best'] = {'trial': best.number, 'feasible': best.outcome.feasible,
                       'gains': _yaml_gains(best.gains),
                       'params': dict(best.params),
                       'outcome': dict(best.outcome.values),
                       'constraints': list(best.outcome.constraints()),
                       'violation': best.outcome.violation}
    return doc


def summary_line(result: TuneResult) -> str:
    """The one-line summary ``fftsm tune`` ends with."""
    best = result.best
    head = (f'tune {result.settings.space.law} on {result.settings.scenario_name}: '
            f'{len(result.trials)} trials')
    if best is None:
        return f'{head}, none finished'
    o = best.outcome.values
    if best.outcome.feasible:
        return (f'{head}, best trial {best.number}: settles in {o["settling_time_s"]:.3f} s '
                f'at a {o["peak_torque_Nm"]:.4g} N*m peak '
                f'({100 * o["peak_torque_ratio"]:.0f} % of the limit)')
    what = (f'final error {o["final_error_rad"]:.3g} rad, peak {o["peak_torque_Nm"]:.4g} N*m'
            if best.outcome.status == 'ok' else f'{o.get("reason")}')
    return (f'{head}: none met the tolerance within the torque limit; closest: trial '
            f'{best.number} ({what})')


def write_trials_csv(trials: Sequence[TrialRecord], space: SearchSpace, path: Path) -> None:
    keys = ('status', 'settling_time_s', 'velocity_settling_time_s', 'final_error_rad',
            'peak_torque_Nm', 'peak_torque_ratio', 'torque_total_variation_Nm', 'reason')
    with path.open('w', newline='', encoding='utf-8') as f:
        writer = csv.writer(f)
        writer.writerow(['trial', *[d.name for d in space.dimensions], 'feasible',
                         'violation', *keys])
        for t in trials:
            writer.writerow([t.number, *[repr(t.params[d.name]) for d in space.dimensions],
                             t.outcome.feasible, repr(t.outcome.violation),
                             *['' if t.outcome.values.get(k) is None else t.outcome.values[k]
                               for k in keys]])


def write_outputs(result: TuneResult, base: Mapping[str, Any], source: Path | None,
                  out: Path, plots: bool = True) -> dict[str, Any]:
    """Every output file; returns the summary."""
    space = result.settings.space
    doc = summary(result)
    best = result.best
    if best is not None:
        tuned = tuned_document(base, source, space, best)
        (out / SCENARIO_YAML).write_text(yaml.safe_dump(tuned, sort_keys=False),
                                         encoding='utf-8')
        (out / NODE_YAML).write_text(
            yaml.safe_dump(node_parameters(out / SCENARIO_YAML, space, best), sort_keys=False),
            encoding='utf-8')
    write_trials_csv(result.trials, space, out / TRIALS_CSV)
    if plots and result.trials:
        from fftsm_tools.studies.tuning.plots import plot_convergence, plot_pareto

        doc['plots'] = [plot_pareto(result, out / PARETO_PNG).name,
                        plot_convergence(result, out / CONVERGENCE_PNG).name]
    doc['summary'] = summary_line(result)
    (out / SUMMARY_JSON).write_text(json.dumps(doc, indent=2) + '\n', encoding='utf-8')
    return doc
