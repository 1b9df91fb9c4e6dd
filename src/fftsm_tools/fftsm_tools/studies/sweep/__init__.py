"""Studies at scale: Monte Carlo runs and gain sweeps over the headless closed loop
(docs/sweeps.md).

One concern a module (of :mod:`fftsm_tools.studies.sweep`): ``spec`` (a spec parsed,
validated and expanded), ``factors`` (the levels of each factor), ``keypaths`` and ``values``
(key paths into a scenario document; value checks and plain data), ``errors``
(:class:`SweepError`), ``runs`` (each run's scenario, id and headless computation),
``executors`` (in this process, local workers, a Dask cluster), ``results`` (records, table,
summary), ``plots`` and ``runner`` (:func:`run_study`, which ties them together).
"""

from fftsm_tools.studies.sweep.errors import SweepError
from fftsm_tools.studies.sweep.executors import (
    DaskCluster,
    Executor,
    InProcess,
    LocalPool,
    executor_for,
)
from fftsm_tools.studies.sweep.factors import INITIAL_ERROR, Factor, Level
from fftsm_tools.studies.sweep.results import (
    RESULTS_CSV,
    RUNS_DIR,
    SPEC_YAML,
    SUMMARY_JSON,
    StudyOutcome,
    read_results,
    summarize,
    table_rows,
    write_results,
)
from fftsm_tools.studies.sweep.runner import run_study
from fftsm_tools.studies.sweep.runs import Run, RunTask, execute_run, run_id
from fftsm_tools.studies.sweep.spec import SPEC_KEYS, Study, load_study, metric_names, parse_study

__all__ = [
    'INITIAL_ERROR', 'RESULTS_CSV', 'RUNS_DIR', 'SPEC_KEYS', 'SPEC_YAML', 'SUMMARY_JSON',
    'DaskCluster', 'Executor', 'Factor', 'InProcess', 'Level', 'LocalPool', 'Run', 'RunTask',
    'Study', 'StudyOutcome', 'SweepError', 'execute_run', 'executor_for', 'load_study',
    'metric_names', 'parse_study', 'read_results', 'run_id', 'run_study', 'summarize',
    'table_rows', 'write_results',
]
