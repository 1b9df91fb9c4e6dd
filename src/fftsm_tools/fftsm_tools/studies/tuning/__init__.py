"""Gains for a scenario: ``fftsm tune``'s search space, trials, study, outputs and plots
(docs/tuning.md).

:mod:`~fftsm_tools.studies.tuning.space` (each law's gains and their ranges, from the schema) ->
:mod:`~fftsm_tools.studies.tuning.trials` (a trial run headless and judged) ->
:mod:`~fftsm_tools.studies.tuning.evaluators` (this process, local workers, Dask) ->
:mod:`~fftsm_tools.studies.tuning.study` (the Optuna study, resumable) ->
:mod:`~fftsm_tools.studies.tuning.outputs` and :mod:`~fftsm_tools.studies.tuning.plots`.
"""
