"""Studies at scale: Monte Carlo runs and gain sweeps over the headless closed loop
(docs/sweeps.md).

One concern a module: :mod:`~fftsm_tools.sweep.spec` (a spec parsed, validated and expanded),
:mod:`~fftsm_tools.sweep.factors` (the levels of each factor),
:mod:`~fftsm_tools.sweep.keypaths` and :mod:`~fftsm_tools.sweep.values` (key paths into a
scenario document; value checks and plain data), :mod:`~fftsm_tools.sweep.errors`
(:class:`SweepError`), :mod:`~fftsm_tools.sweep.runs` (each run's scenario, id and headless
computation), :mod:`~fftsm_tools.sweep.executors` (in this process, local workers, a Dask
cluster), :mod:`~fftsm_tools.sweep.results` (records, table, summary),
:mod:`~fftsm_tools.sweep.plots` and :mod:`~fftsm_tools.sweep.runner` (:func:`run_study`, which
ties them together).
"""

from fftsm_tools.sweep.errors import SweepError
from fftsm_tools.sweep.executors import DaskCluster, Executor, InProcess, LocalPool, executor_for
from fftsm_tools.sweep.factors import INITIAL_ERROR, Factor, Level
from fftsm_tools.sweep.results import (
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
from fftsm_tools.sweep.runner import run_study
from fftsm_tools.sweep.runs import Run, RunTask, execute_run, run_id
from fftsm_tools.sweep.spec import SPEC_KEYS, Study, load_study, metric_names, parse_study

__all__ = [
    'INITIAL_ERROR', 'RESULTS_CSV', 'RUNS_DIR', 'SPEC_KEYS', 'SPEC_YAML', 'SUMMARY_JSON',
    'DaskCluster', 'Executor', 'Factor', 'InProcess', 'Level', 'LocalPool', 'Run', 'RunTask',
    'Study', 'StudyOutcome', 'SweepError', 'execute_run', 'executor_for', 'load_study',
    'metric_names', 'parse_study', 'read_results', 'run_id', 'run_study', 'summarize',
    'table_rows', 'write_results',
]
