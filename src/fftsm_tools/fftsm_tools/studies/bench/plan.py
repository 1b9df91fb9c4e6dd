"""The sweep studies of ``fftsm bench`` for one tuned law (docs/benchmark.md "How it runs").

A perturbation's study varies its one key path over the distinct values of its levels x
seeds grid (:func:`perturbation_sweep`): a value that several cells share (every seed of a
deterministic type, every seed at level 0) is one run, which counts for each cell it stands
for. The initial-error study (:func:`initial_error_sweep`) is the ``initial_error`` factor of
docs/sweeps.md over decades.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fftsm_tools.studies.bench.perturbations import PERTURBATIONS, run_seed
from fftsm_tools.studies.sweep.spec import Study, parse_study

#: The metrics each study's results.csv shows (its run records hold every metric).
METRICS = ['settling_time_s.position', 'final_abs_error.position', 'saturation_count',
           'samples', 'duration_s', 'peak_torque_Nm', 'torque_total_variation_Nm']
#: The initial position errors of the settling-time study: 1e-3 to 10 rad, 2 a decade.
INITIAL_ERROR_DECADES = (-3.0, 1.0, 9)
INITIAL_ERROR = 'initial_error'


@dataclass(frozen=True)
class Sweep:
    """One study of the bench and where each of its cells' runs is."""

    law: str
    kind: str  #: a perturbation name, or :data:`INITIAL_ERROR`
    study: Study
    out: Path  #: its directory (``DIR/runs/<law>/<kind>``)
    levels: tuple[float, ...]  #: physical level of each row (the perturbation's unit)
    fractions: tuple[float, ...]  #: level fraction of each row
    seeds: tuple[int, ...]  #: the seed of each column
    cells: tuple[tuple[str, ...], ...]  #: [level][seed] -> run id

    @property
    def runs(self) -> int:
        return len(self.study.runs)


def _key(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(',', ':'))


def perturbation_sweep(law: str, kind: str, base: Path, doc: Mapping[str, Any],
                       fractions: Sequence[float], seeds: int, bench_seed: int,
                       out: Path) -> Sweep:
    """The study of perturbation ``kind`` on ``law``'s tuned scenario ``base`` (its document
    ``doc``): every level fraction with ``seeds`` seeds (one column for a type that ignores
    the seed).

    Raises:
        SweepError: a level's scenario is invalid (e.g. a key this fftsm_sim does not read).
    """
    p = PERTURBATIONS[kind]
    columns = [run_seed(bench_seed, kind, j) for j in range(seeds if p.seeded else 1)]
    values: list[Any] = []
    index: dict[str, int] = {}
    grid: list[list[int]] = []
    for f in fractions:
        row = []
        for s in columns:
            value = p.value(f, s, doc)
            key = _key(value)
            if key not in index:
                index[key] = len(values)
                values.append(value)
            row.append(index[key])
        grid.append(row)
    spec = {'study': f'bench-{law}-{kind}',
            'description': f'fftsm bench: {p.about}, law {law}',
            'base': str(base), 'seed': bench_seed, 'vary': {p.path: values},
            'metrics': METRICS}
    study = parse_study(spec)
    ids = [run.run_id for run in study.runs]
    return Sweep(law, kind, study, out, tuple(p.level(f, doc) for f in fractions),
                 tuple(fractions), tuple(columns),
                 tuple(tuple(ids[i] for i in row) for row in grid))


def initial_error_sweep(law: str, base: Path, bench_seed: int, out: Path) -> Sweep:
    """The settling time against the initial position error: ``||e1(0)||`` log-spaced
    over :data:`INITIAL_ERROR_DECADES` (rad) in one seeded random joint-space direction,
    about the reference (``q0 = q_d(0) + offset``)."""
    low, high, count = INITIAL_ERROR_DECADES
    spec = {'study': f'bench-{law}-{INITIAL_ERROR}',
            'description': f'fftsm bench: settling time against the initial error, law {law}',
            'base': str(base), 'seed': bench_seed,
            'vary': {INITIAL_ERROR: {'magnitude': {'logspace': [low, high, count]},
                                     'direction': 'random', 'samples': 1,
                                     'about': 'reference'}},
            'metrics': METRICS}
    study = parse_study(spec)
    levels = tuple(run.e1_0_norm for run in study.runs)
    return Sweep(law, INITIAL_ERROR, study, out, levels, levels, (bench_seed,),
                 tuple((run.run_id,) for run in study.runs))
