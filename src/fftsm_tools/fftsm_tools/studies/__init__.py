"""Studies of many runs (docs/sweeps.md, docs/tuning.md, docs/benchmark.md,
docs/fixed_time.md): parameter sweeps (:mod:`~fftsm_tools.studies.sweep`), gain tuning
(:mod:`~fftsm_tools.studies.tuning`), the fair benchmark of the laws
(:mod:`~fftsm_tools.studies.bench`) and the fixed-time systems' settling study
(:mod:`~fftsm_tools.studies.fixed_time`)."""
