"""Running a study: the pending runs on an executor, each result stored as it arrives, then
the table, the summary and the plots rebuilt from every stored run.
"""

from __future__ import annotations

import contextlib
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from fftsm_tools.studies.sweep.errors import SweepError
from fftsm_tools.studies.sweep.executors import DEFAULT_BATCH, Executor, InProcess, executor_for
from fftsm_tools.studies.sweep.results import (
    RESULTS_CSV,
    RUNS_DIR,
    SPEC_YAML,
    SUMMARY_JSON,
    StudyOutcome,
    check_study_dir,
    read_record,
    summarize,
    table_rows,
    write_json,
    write_results,
)
from fftsm_tools.studies.sweep.runs import RUN_FORMAT, RunTask
from fftsm_tools.studies.sweep.spec import Study


def run_study(study: Study, out: Path, *, workers: int = 1, dask_address: str | None = None,
              progress: bool = True, retry_errors: bool = False, plots: bool = True,
              batch: int = DEFAULT_BATCH, executor: Executor | None = None) -> StudyOutcome:
    """Run the study's pending runs and write ``out/``: results.csv, runs/<id>.json,
    spec.yaml, summary.json and the plots.

    A run is pending unless ``out/runs/<id>.json`` holds its result (``retry_errors``: also
    recompute runs stored with status error). ``workers`` 1 runs in this process, N > 1 in N
    local worker processes; ``dask_address`` sends the runs to that Dask scheduler instead.
    Runs of one robot, step, duration and plant model are stepped together in batches of up
    to ``batch`` (1: one at a time); each run's result is the one it gives alone.
    ``executor`` computes them instead of the one these options choose (e.g. a
    :class:`~fftsm_tools.studies.sweep.executors.LocalPool` started once for several studies).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f'--workers: expected an integer >= 1, got {workers!r}')
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise SweepError(f'--batch: expected an integer >= 1, got {batch!r}')
    start = time.perf_counter()
    runs_dir = out / RUNS_DIR
    check_study_dir(out, study.name)
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SweepError(f'--out {str(out)!r}: cannot create the study directory: {err}'
                         ) from err
    (out / SPEC_YAML).write_text(yaml.safe_dump(study.resolved(), sort_keys=False),
                                 encoding='utf-8')
    records: dict[str, dict[str, Any]] = {}
    for run in study.runs:
        record = read_record(runs_dir / f'{run.run_id}.json', run.run_id)
        if record is not None and not (retry_errors and record['status'] == 'error'):
            records[run.run_id] = record
    by_id = {run.run_id: run for run in study.runs}
    source = str(study.base_path)  # (the base scenario's robot.urdf is relative to it)
    tasks = [RunTask(run.run_id, run.document, source, study.base_gains, run.batch_group)
             for run in study.runs if run.run_id not in records]
    reused = len(study.runs) - len(tasks)
    if executor is None:
        executor = executor_for(workers, dask_address, len(tasks), batch)
    bar = None
    if progress and tasks:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc=study.name, unit='run', file=sys.stderr,
                   mininterval=0.5)
        if isinstance(executor, InProcess):  # how far the batch in this process has got
            shown, last = bar, [0.0]

            def batch_progress(fraction: float) -> None:
                now = time.monotonic()
                if now - last[0] >= 0.5:  # (tqdm's own pace)
                    last[0] = now
                    shown.set_postfix_str(f'batch {fraction:.0%}')

            executor.progress = batch_progress
    results = executor.run(tasks)
    executed = 0
    try:
        with contextlib.closing(results):
            for record in results:
                run = by_id[record['id']]
                if not record.get('lost'):
                    stored = {'format': RUN_FORMAT, **record, 'study': study.name,
                              'inputs': dict(run.inputs), 'scenario': run.document}
                    write_json(runs_dir / f'{run.run_id}.json', stored)
                    executed += 1
                records[run.run_id] = record
                if bar is not None:
                    bar.set_postfix_str('', refresh=False)  # (a batch's runs are in)
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    rows = table_rows(study, records)
    write_results(study, rows, out / RESULTS_CSV)
    wall = time.perf_counter() - start
    outcome = StudyOutcome(out, len(study.runs), executed, reused,
                           sum(row['status'] == 'ok' for row in rows),
                           sum(row['status'] == 'error' for row in rows), wall, rows,
                           diverged=sum(row['status'] == 'diverged' for row in rows))
    outcome.summary = summarize(study, rows, outcome)
    if plots:
        from fftsm_tools.studies.sweep.plots import plot_study

        outcome.summary['plots'] = [p.name for p in plot_study(study, rows, out)]
    write_json(out / SUMMARY_JSON, outcome.summary)
    return outcome
