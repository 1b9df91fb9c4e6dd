"""The figures' log axes make ticks only where they are drawn (fftsm_tools.figures.ticks): the
report's figures come out the same pixel for pixel, with fewer tick objects made."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fftsm_tools.figures import ticks
from fftsm_tools.figures.backend import pyplot
from fftsm_tools.figures.runs import plot_run


def _pixels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert('RGBA'))


def _series(steps: int = 400) -> dict[str, np.ndarray]:
    """A run's series as the report draws them: errors decaying over decades, torques."""
    t = np.arange(steps) * 1e-3
    decay = np.exp(-t[:, None] * np.linspace(3.0, 9.0, 7)) * 0.1
    return {'t': t, 'e1': decay, 'e2': -4 * decay, 'tau': np.cos(t[:, None] * 7) * 50,
            's': decay * 2, 'q': decay, 'qdot': decay, 'q_ref': 0 * decay,
            'theta_hat': np.stack([t, t ** 2, t + 1], axis=1)}


def test_the_report_figures_are_the_same_pixels_with_fewer_ticks_made(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    made: dict[str, list[int]] = {'trimmed': [], 'whole': []}
    real = ticks.trim_log_ticks

    def counting(kind: str, trim: bool):  # type: ignore[no-untyped-def]
        def trim_and_count(fig):  # type: ignore[no-untyped-def]
            if trim:
                real(fig)
            fig.canvas.draw()  # (the ticks are made at the draw)
            made[kind].append(sum(len(a.majorTicks) + len(a.minorTicks) for ax in fig.axes
                                  for a in (ax.xaxis, ax.yaxis)))
        return trim_and_count

    images = {}
    for kind, trim in (('trimmed', True), ('whole', False)):
        monkeypatch.setattr(ticks, 'trim_log_ticks', counting(kind, trim))
        out = tmp_path / kind
        out.mkdir()
        images[kind] = plot_run({'run': _series()}, out, [(0.2, 'k_a=1.5')])
    names = sorted(p.name for p in images['whole'])
    assert names == sorted(p.name for p in images['trimmed']) and len(names) >= 5
    for name in names:
        np.testing.assert_array_equal(_pixels(tmp_path / 'trimmed' / name),
                                      _pixels(tmp_path / 'whole' / name), err_msg=name)
    assert sum(made['trimmed']) < 0.9 * sum(made['whole']), made


def test_only_the_locations_in_view_are_given_and_linear_axes_keep_theirs() -> None:
    plt = pyplot()
    fig, (log_ax, linear_ax) = plt.subplots(1, 2)
    log_ax.loglog([3e-3, 40.0], [1e-5, 0.2])
    linear_ax.plot([0.0, 1.0], [0.0, 7.0])
    whole = log_ax.xaxis.get_minor_locator()()
    linear = linear_ax.yaxis.get_major_locator()
    ticks.trim_log_ticks(fig)
    ticks.trim_log_ticks(fig)  # (twice: wrapped once)
    assert isinstance(log_ax.xaxis.get_major_locator(), ticks.InView)
    assert not isinstance(log_ax.xaxis.get_major_locator().inner, ticks.InView)
    assert linear_ax.yaxis.get_major_locator() is linear
    low, high = log_ax.get_xlim()
    trimmed = log_ax.xaxis.get_minor_locator()()
    np.testing.assert_array_equal(trimmed, whole[(whole >= low) & (whole <= high)])
    assert trimmed.size < whole.size
    # The view's own ends are kept (the margin is relative: 1e-9).
    log_ax.set_xlim(1e-2, 10.0)
    assert {1e-2, 10.0} <= set(log_ax.xaxis.get_major_locator()())
    plt.close(fig)
