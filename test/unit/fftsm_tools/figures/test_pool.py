"""A report's figures drawn on two cores (fftsm_tools.figures.pool): the same files as when one
process draws them all, errors raised where the caller waits, and bad worker counts refused."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from report_bags import KnownRun

from fftsm_sim.description import URDF_PATH
from fftsm_tools.cli import main as fftsm_main
from fftsm_tools.figures.pool import FigurePool, default_workers
from fftsm_tools.report import write_report


def _bag(path: Path) -> None:
    """A bag with every figure to draw: the arm's description (the replay) and the
    simulator's loop timing (the histograms)."""
    from fftsm_msgs_py.loop_timing import LoopTiming

    timing = LoopTiming(window=50)
    for t in np.cumsum(np.random.default_rng(3).uniform(0.9e-3, 1.2e-3, size=80)):
        timing.tick(float(t))
        timing.execution_time.add(float(t) * 1e-3)
    KnownRun().write(path, sim=timing.fields(), urdf=URDF_PATH.read_text(encoding='utf-8'))


def test_a_report_drawn_by_two_processes_is_the_same_files_as_by_one(tmp_path: Path) -> None:
    """Every file, byte for byte: the figures the worker drew (the replay, the timing
    histograms), those this process drew, the figure data and the page that lists them."""
    _bag(tmp_path / 'bag')
    for workers in (1, 2):
        write_report([tmp_path / 'bag'], tmp_path / f'w{workers}', workers=workers)
    one = sorted(p.name for p in (tmp_path / 'w1').iterdir())
    assert one == sorted(p.name for p in (tmp_path / 'w2').iterdir())
    assert {'replay.gif', 'timing.png', 'position_error.png', 'index.html'} <= set(one), one
    for name in one:
        assert (tmp_path / 'w1' / name).read_bytes() == (tmp_path / 'w2' / name).read_bytes(), \
            name


def test_fftsm_report_draws_with_the_workers_it_is_given(tmp_path: Path) -> None:
    _bag(tmp_path / 'bag')
    assert fftsm_main(['report', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out'),
                       '--quiet', '--workers', '3']) == 0
    assert (tmp_path / 'out' / 'replay.gif').is_file()
    assert (tmp_path / 'out' / 'timing.png').is_file()


def test_a_worker_count_below_one_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        fftsm_main(['report', 'bag', '--out', 'out', '--workers', '0'])
    assert done.value.code == 2
    assert '--workers' in capsys.readouterr().err
    with pytest.raises(ValueError, match='workers must be >= 1, got 0'):
        FigurePool(0)
    assert 1 <= default_workers() <= 2


@pytest.mark.parametrize('workers', [1, 2])
def test_a_figure_gives_its_result_or_its_error_where_the_caller_waits(workers: int) -> None:
    with FigurePool(workers) as pool:
        good = pool.submit(math.sqrt, 16.0)
        bad = pool.submit(math.sqrt, -1.0)
        assert good.result() == 4.0
        with pytest.raises(ValueError, match='math domain error'):
            bad.result()
    assert pool._pool is None  # (the workers are stopped on leaving)
