"""Regenerate test/data/paper_case{1,2,3,4}_1s.npz, the stored time series that
test/features/test_paper_results.py holds the headless runs of the four paper cases (first
1 s) against.

    .venv/bin/python scripts/regenerate_reference_series.py

Run it only when a change is meant to change the numbers (a law or plant fix), and say in the
commit why the stored series had to change (docs/testing.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fftsm_tools.headless.loop import run_headless
from fftsm_tools.scenario import load_scenario

DATA = Path(__file__).resolve().parents[1] / 'test' / 'data'
KEYS = ('t', 'q', 'qdot', 'tau', 'c_hat')


def main() -> int:
    for case in (1, 2, 3, 4):
        out = DATA / f'paper_case{case}_1s.npz'
        result = run_headless(load_scenario(f'paper_case{case}').with_duration(1.0))
        np.savez_compressed(out, **{k: result.series[k] for k in KEYS})
        print(f'wrote {out} ({out.stat().st_size} bytes)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
