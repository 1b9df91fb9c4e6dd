"""Tick locations only where they are drawn, for the figures' logarithmic axes.

matplotlib makes a tick object (three lines, two texts) for every location an axis's locator
gives, drawn or not, and a log locator gives whole decades beyond the view: over a report's
figures 772 locations, 578 of them in view. :func:`trim_log_ticks` wraps each log axis's
locators in :class:`InView`, which gives only the locations in view: the ticks outside are
never drawn, so the image is the same pixel for pixel, with a quarter fewer ticks made.
Linear axes keep their locators: their formatter reads every location for its number of
digits. Imports matplotlib: import it where a figure is drawn.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.ticker import Locator

#: Relative margin of the view test, wider than matplotlib's own test of which ticks to draw
#: (so no tick it would draw is left out).
MARGIN = 1e-9


class InView(Locator):
    """``inner``'s locations in the axis's view interval (within :data:`MARGIN`); its view
    limits and non-singular interval as ``inner`` gives them."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def set_axis(self, axis: Any) -> None:
        super().set_axis(axis)
        self.inner.set_axis(axis)

    def __call__(self) -> Any:
        locs = np.asarray(self.inner())
        if self.axis is None:  # (not set on an axis: nothing to trim to)
            return locs
        low, high = sorted(self.axis.get_view_interval())
        return locs[(locs >= low * (1 - MARGIN)) & (locs <= high * (1 + MARGIN))]

    def tick_values(self, vmin: float, vmax: float) -> Any:
        return self.inner.tick_values(vmin, vmax)

    def view_limits(self, vmin: float, vmax: float) -> Any:
        return self.inner.view_limits(vmin, vmax)

    def nonsingular(self, v0: float, v1: float) -> Any:
        return self.inner.nonsingular(v0, v1)


def trim_log_ticks(fig: Any) -> None:
    """Every logarithmic axis of ``fig``: its major and minor locators given only in view
    (call it once the axes' scales and limits are set, before the draw)."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == 'log' and not isinstance(axis.get_major_locator(), InView):
                axis.set_major_locator(InView(axis.get_major_locator()))
                axis.set_minor_locator(InView(axis.get_minor_locator()))
