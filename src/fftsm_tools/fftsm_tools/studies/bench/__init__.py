"""``fftsm bench``: every law tuned under one budget, then swept over six perturbations
(docs/benchmark.md).

:mod:`~fftsm_tools.studies.bench.perturbations` (the six perturbation types and their levels) ->
:mod:`~fftsm_tools.studies.bench.plan` (the sweep studies of one law) ->
:mod:`~fftsm_tools.studies.bench.runner` (tuning, nominal runs, sweeps, resumable) ->
:mod:`~fftsm_tools.studies.bench.scores` (success, performance and robustness scores) ->
:mod:`~fftsm_tools.studies.bench.report` (DIR/bench.json, DIR/bench.md) and
:mod:`~fftsm_tools.studies.bench.plots`.
"""
