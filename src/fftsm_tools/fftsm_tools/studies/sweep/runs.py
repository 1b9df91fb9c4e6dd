"""The runs of a study: each run's scenario document built from the base and its levels, its
stable id, and :func:`execute_run`, which computes one run headless in any worker.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import time
import warnings
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fftsm_controller.law.fixed_time import theorem1_bounds
from fftsm_msgs_py.divergence import Divergence
from fftsm_tools.analysis.metrics import flatten_metrics
from fftsm_tools.studies.sweep.errors import SweepError
from fftsm_tools.studies.sweep.factors import INITIAL_ERROR, Q0_PATH, Factor, Level
from fftsm_tools.studies.sweep.keypaths import set_path
from fftsm_tools.studies.sweep.values import plain

if TYPE_CHECKING:
    from fftsm_controller.law.gains import Gains
    from fftsm_tools.scenario import Scenario

#: Format of the run files and of the hashed inputs; bump it to invalidate every stored run.
RUN_FORMAT = 1


@dataclass(frozen=True)
class Run:
    """One run of a study: its inputs (table cells), its scenario document and derived data."""

    index: int
    run_id: str
    inputs: Mapping[str, Any]
    document: Mapping[str, Any]
    e1_0_norm: float  #: ||q0 - q_d(0)|| (rad)
    sliding_bound: float | None  #: Theorem 1 bound of the surface, s
    reaching_bound: float | None  #: Theorem 1 bound of the nominal reaching law, s
    batch_group: str | None = None  #: runs of one group can share a batch (None: alone)


@dataclass(frozen=True)
class RunTask:
    """What a worker needs to compute one run (picklable; no file access beyond packages)."""

    run_id: str
    document: Mapping[str, Any]
    source: str | None
    base_gains: Gains
    #: :func:`batch_group` of the run's scenario, when known (else batch_plan works it out)
    batch_group: str | None = None


class RunBuilder:
    """Builds (and validates) the scenario document of each run from the base and the levels."""

    def __init__(self, base: dict[str, Any], base_gains: Gains, about: str,
                 factors: Sequence[Factor], source: Path | None) -> None:
        self.base = base
        self.source = source  # the base scenario's file: its robot.urdf is relative to it
        self.base_gains = base_gains
        self.about = about
        self.names = {id(level): f.name for f in factors for level in f.levels}

    def _parse(self, doc: Mapping[str, Any]) -> Scenario:
        from fftsm_tools.scenario import ScenarioError, parse_scenario

        try:
            return parse_scenario(doc, self.source, self.base_gains)
        except ScenarioError as err:
            raise InvalidRunError(str(err)) from err

    def document(self, levels: Sequence[Level]) -> tuple[dict[str, Any], Scenario]:
        doc = copy.deepcopy(self.base)
        offset = None
        for level in levels:
            name = f'vary.{self.names[id(level)]}'
            if level.offset is not None:
                offset = level.offset
                continue
            for path, value in level.overrides:
                set_path(doc, path, value, name)
        scenario = self._parse(doc)
        if offset is not None:
            anchor = scenario.plant.q0 if self.about == 'q0' else \
                scenario.controller.trajectory(scenario.robot.n).sample(0.0).q_d
            q0 = [float(x) for x in np.asarray(anchor) + np.asarray(offset)]
            set_path(doc, Q0_PATH, q0, f'vary.{INITIAL_ERROR}')
            scenario = self._parse(doc)
        return doc, scenario

    def check(self, name: str, levels: Sequence[Level]) -> Scenario:
        try:
            return self.document(levels)[1]
        except InvalidRunError as err:
            shown = ', '.join(f'{k}={v!r}' for level in levels for k, v in level.columns)
            raise SweepError(f'{name}: {shown + ": " if shown else ""}not a valid scenario: '
                             f'{err}') from err

    def build(self, index: int, levels: Sequence[Level]) -> Run:
        try:
            doc, scenario = self.document(levels)
        except InvalidRunError as err:
            for level in levels:  # blame the first value that is invalid on its own
                self.check(f'vary.{self.names[id(level)]}', (level,))
            inputs = {k: v for level in levels for k, v in level.columns}
            raise SweepError(f'vary: run {index} ({inputs}) is not a valid scenario: {err}'
                             ) from err
        q_d0 = scenario.controller.trajectory(scenario.robot.n).sample(0.0).q_d
        e1_0 = float(np.linalg.norm(scenario.plant.q0 - q_d0))
        sliding, reaching = theorem1_bounds(scenario.controller.gains)
        inputs = {k: v for level in levels for k, v in level.columns}
        return Run(index, run_id(doc, self.base_gains), inputs, doc, e1_0, sliding, reaching,
                   batch_group(scenario))


class InvalidRunError(Exception):
    """A run document that parse_scenario refuses (internal: becomes a SweepError)."""


def run_id(document: Mapping[str, Any], base_gains: Gains) -> str:
    """A stable hash (16 hex digits) of everything a run computes from: the scenario document
    (its name and description excepted) and the base gains of ``config/controller.yaml``."""
    physics = {k: v for k, v in document.items() if k not in ('name', 'description')}
    payload = {'format': RUN_FORMAT, 'scenario': plain(physics, 'scenario'),
               'base_gains': plain(base_gains.as_dict(), 'base_gains')}
    try:
        text = json.dumps(payload, sort_keys=True, separators=(',', ':'), allow_nan=False)
    except ValueError as err:
        raise SweepError(f'vary: a run has a non-finite input: {err}') from err
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


def run_record(run_id: str, metrics: Mapping[str, Any] | None, error: str | None,
               error_time: float | None, divergence: Divergence | None, wall: float,
               notes: Sequence[str]) -> dict[str, Any]:
    """The record of one run: status ``ok``, ``error`` or ``diverged`` (then ``divergence``
    holds its record, ``error`` its line and ``error_time_s`` its time, and the metrics are
    those the samples before it give; docs/sweeps.md)."""
    flat: dict[str, Any] = {}
    if metrics is not None:
        flat = {name: None if isinstance(value, float) and not math.isfinite(value) else value
                for name, value in flatten_metrics(metrics).items()
                if not name.startswith('divergence.')}
    record: dict[str, Any] = {
        'id': run_id, 'status': 'ok' if error is None else 'error', 'error': error,
        'error_time_s': error_time, 'metrics': flat, 'wall_s': wall,
        'warnings': list(notes)[:5]}
    if divergence is not None:
        record.update({'status': 'diverged', 'error': divergence.line(),
                       'error_time_s': round(divergence.t, 9),
                       'divergence': divergence.as_dict()})
    return record


def execute_run(task: RunTask) -> dict[str, Any]:
    """Compute one run headless (runs in a worker). Any failure of the run is returned as an
    ``error`` record, and a divergence as a ``diverged`` one, never raised: one bad run must
    not stop a study."""
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import parse_scenario

    start = time.perf_counter()
    metrics: dict[str, Any] | None = None
    divergence = None
    error = None
    error_time = None
    reached = [0]  # index of the latest state: the plant has made that many steps

    def on_step(k: int) -> None:
        reached[0] = k + 1

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        scenario = None
        try:
            source = None if task.source is None else Path(task.source)
            scenario = parse_scenario(task.document, source, task.base_gains)
            result = run_headless(scenario, on_step=on_step)
            metrics, divergence = result.metrics, result.divergence
        except Exception as err:  # recorded with the run, by design
            error = f'{type(err).__name__}: {err}'
            error_time = None if scenario is None else round(reached[0] * scenario.dt, 9)
    notes = list(dict.fromkeys(f'{w.category.__name__}: {w.message}' for w in caught))
    return run_record(task.run_id, metrics, error, error_time, divergence,
                      time.perf_counter() - start, notes)


def batch_group(scenario: Scenario) -> str | None:
    """A short name of the scenario's :func:`~fftsm_tools.headless.batch.batch_key` (runs with
    one name can be stepped together), None when it cannot be batched."""
    import pickle

    from fftsm_tools.headless.batch import batch_key

    key = batch_key(scenario)
    return None if key is None else hashlib.sha256(pickle.dumps(key)).hexdigest()[:16]


def batch_plan(tasks: Sequence[RunTask], batch: int, workers: int = 1) -> list[list[RunTask]]:
    """The tasks in batches that :func:`execute_batch` steps together: runs of one
    :func:`~fftsm_tools.headless.batch.batch_key` (in study order), at most ``batch`` a batch.
    A group is cut into the fewest batches that keep to ``batch`` and that ``workers`` can
    share evenly (a multiple of ``workers``, where there are enough runs), of sizes that
    differ by one at most: every worker gets as many runs, and no batch is a small remainder
    that costs a batch's fixed per-step work for a few runs. A run that cannot be batched (or
    does not parse: its record says why) is a batch of its own."""
    from fftsm_tools.scenario import parse_scenario

    if batch <= 1:
        return [[task] for task in tasks]
    groups: dict[Any, list[RunTask]] = {}
    alone: list[list[RunTask]] = []
    for task in tasks:
        key = task.batch_group
        if key is None:
            try:
                source = None if task.source is None else Path(task.source)
                key = batch_group(parse_scenario(task.document, source, task.base_gains))
            except Exception:  # the worker records the error, with the run
                key = None
        if key is None:
            alone.append([task])
        else:
            groups.setdefault(key, []).append(task)
    plan: list[list[RunTask]] = []
    for group in groups.values():
        count = math.ceil(len(group) / batch)
        if workers > 1:
            count = min(len(group), math.ceil(count / workers) * workers)
        size, larger = divmod(len(group), count)  # the first `larger` take one run more
        start = 0
        for i in range(count):
            end = start + size + (i < larger)
            plan.append(group[start:end])
            start = end
    return plan + alone


def execute_batch(tasks: Sequence[RunTask], threads: int = 1,
                  progress: Callable[[float], None] | None = None) -> list[dict[str, Any]]:
    """Compute the runs of one :func:`batch_plan` batch together (runs in a worker; the
    plants' accelerations on ``threads`` threads), one record per task as
    :func:`execute_run` gives it: the same metrics, errors and error times. ``wall_s`` is the
    batch's time shared out evenly; a warning raised while the batch steps is noted on every
    run of it. ``progress`` gets the fraction of the batch's steps made, every 100 steps."""
    from fftsm_tools.headless.batch import run_batch
    from fftsm_tools.scenario import parse_scenario

    if len(tasks) == 1:
        return [execute_run(tasks[0])]
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        try:
            scenarios = [parse_scenario(task.document, None if task.source is None
                                        else Path(task.source), task.base_gains)
                         for task in tasks]
            on_step = None
            if progress is not None:
                report, steps = progress, max(1, scenarios[0].steps)

                def on_step(k: int) -> None:
                    if k % 100 == 99:
                        report((k + 1) / steps)

            runs = run_batch(scenarios, on_step, threads=threads, series=False)
        except Exception:  # the batch cannot start: each run on its own says why
            return [execute_run(task) for task in tasks]
    shared = list(dict.fromkeys(f'{w.category.__name__}: {w.message}' for w in caught))
    wall = (time.perf_counter() - start) / len(tasks)
    records = []
    for task, run, scenario in zip(tasks, runs, scenarios, strict=True):
        error = None if run.error is None else f'{type(run.error).__name__}: {run.error}'
        records.append(run_record(
            task.run_id, run.metrics, error,
            None if error is None else round(run.steps_done * scenario.dt, 9),
            run.divergence, wall, shared))
    return records


Records = Generator[dict[str, Any], None, None]


def lost_record(task: RunTask, err: BaseException) -> dict[str, Any]:
    """The record of a run whose worker failed (not stored: the next invocation retries it)."""
    return {'id': task.run_id, 'status': 'error', 'lost': True, 'metrics': {},
            'error': f'not computed: the worker failed ({type(err).__name__}: {err})'}
