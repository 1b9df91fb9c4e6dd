"""Warm-up of a study's worker processes: the cores' modules imported and their compiled
kernels loaded before the first run (docs/performance.md, "Studies on every core").

The local workers fork from a forkserver that imports this module (the executors'
``set_forkserver_preload``), so every worker starts warm; a Dask cluster's workers call
:func:`warm` once on connection. Importing the module warms this process.
"""

from __future__ import annotations

import warnings

_warm = [False]


def warm() -> bool:
    """Import the headless and batched cores and step a tiny batch and a tiny single run of
    ``paper_case1`` (2 ms, on one thread), which loads every kernel a run uses; once a
    process (later calls return at once). Returns whether this process is warm: a failure is
    not raised (the first run then pays the loading, and reports its own error)."""
    if _warm[0]:
        return True
    try:
        from fftsm_tools.headless.batch import run_batch
        from fftsm_tools.headless.loop import run_headless
        from fftsm_tools.scenario import load_scenario

        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            scenario = load_scenario('paper_case1', duration=0.002)
            run_batch([scenario, scenario], threads=1, series=False)
            run_headless(scenario)
    except Exception:  # never fatal: a forkserver that dies here would take the pool along
        return False
    _warm[0] = True
    return True


warm()
