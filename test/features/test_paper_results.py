"""The paper reproduction pinned: the four paper cases' settling times, peak torques and final
errors to the digits docs/paper_deviations.md prints, and paper_case1's first second against a
stored time series (regenerated only by scripts/regenerate_reference_series.py, docs/testing.md).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from repo_paths import ROOT

from fftsm_tools.headless.loop import run_headless
from fftsm_tools.scenario import load_scenario

REFERENCE = ROOT / 'test' / 'data' / 'paper_case1_1s.npz'


def _printed_table() -> dict[int, list[str]]:
    """The rows of the results table of docs/paper_deviations.md: case -> its cells."""
    text = (ROOT / 'docs' / 'paper_deviations.md').read_text(encoding='utf-8')
    rows = {}
    for line in text.splitlines():
        match = re.match(r'\| ([1-4]) \| (.*) \|$', line)
        if match:
            rows[int(match.group(1))] = [c.strip() for c in match.group(2).split('|')]
    assert sorted(rows) == [1, 2, 3, 4], 'the results table of paper_deviations.md is gone'
    return rows


def _digits(cell: str) -> tuple[float, float]:
    """A printed number and half a unit of its last printed digit."""
    mantissa, _, exponent = cell.lower().partition('e')
    decimals = len(mantissa.partition('.')[2])
    scale = 10.0 ** int(exponent) if exponent else 1.0
    return float(cell), 0.5 * 10.0 ** -decimals * scale


@pytest.mark.slow
@pytest.mark.parametrize('case', [1, 2, 3, 4])
def test_each_paper_case_gives_the_figures_the_docs_print(case: int) -> None:
    cells = _printed_table()[case]
    metrics = run_headless(load_scenario(f'paper_case{case}')).metrics
    got = [metrics['settling_time_s']['position'], metrics['settling_time_s']['velocity'],
           metrics['peak_torque_Nm'], metrics['final_abs_error']['position'],
           metrics['final_abs_error']['velocity']]
    assert len(cells) == len(got), cells
    for name, cell, value in zip(('t_s position', 't_s velocity', 'peak torque',
                                  'final |e1|', 'final |e2|'), cells, got, strict=True):
        printed, half = _digits(cell)
        assert value is not None and abs(value - printed) <= half * (1 + 1e-9), (
            f'case {case} {name}: {value!r} is not the printed {cell}')
    assert max(got[:2]) < 1.0  # the paper's claim: settled within 1 s


@pytest.mark.parametrize('case', [1, 2, 3, 4])
def test_each_paper_case_repeats_its_stored_time_series(case: int) -> None:
    """The numpy law and plant of 2026-12-16 wrote these; the compiled kernels must stay
    within round-off of them (docs/performance.md)."""
    stored = np.load(REFERENCE.with_name(f'paper_case{case}_1s.npz'))
    result = run_headless(load_scenario(f'paper_case{case}').with_duration(1.0))
    s = result.series
    np.testing.assert_array_equal(s['t'], stored['t'])
    np.testing.assert_allclose(s['q'], stored['q'], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s['qdot'], stored['qdot'], rtol=0, atol=1e-10)
    np.testing.assert_allclose(s['tau'], stored['tau'], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(s['c_hat'], stored['c_hat'], rtol=1e-12, atol=1e-15)
