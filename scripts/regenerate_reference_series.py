"""Regenerate test/data/paper_case1_1s.npz, the stored time series that
test/test_paper_results.py holds the headless run of paper_case1 (first 1 s) against.

    .venv/bin/python scripts/regenerate_reference_series.py

Run it only when a change is meant to change the numbers (a law or plant fix), and say in the
commit why the stored series had to change (docs/testing.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fftsm_tools.headless import run_headless
from fftsm_tools.scenario import load_scenario

OUT = Path(__file__).resolve().parents[1] / 'test' / 'data' / 'paper_case1_1s.npz'
KEYS = ('t', 'q', 'qdot', 'tau', 'c_hat')


def main() -> int:
    result = run_headless(load_scenario('paper_case1').with_duration(1.0))
    np.savez_compressed(OUT, **{k: result.series[k] for k in KEYS})
    print(f'wrote {OUT} ({OUT.stat().st_size} bytes)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
