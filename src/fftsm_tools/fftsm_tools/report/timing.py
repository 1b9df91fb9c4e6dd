"""The nodes' loop timing in a report (docs/reports.md "Loop timing"): the periodicity and
execution-time statistics of each node's last /diagnostics status in the bag, and their
histograms since the start (:mod:`fftsm_msgs_py.loop_timing`), drawn as ``timing.png``."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fftsm_msgs_py.contract import CONTROLLER_NODE, SIM_NODE
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.loop_timing import (
    EXECUTION_TIME,
    PERIODICITY,
    QUANTITIES,
    Histogram,
    histograms_from_fields,
)

#: The report's figure of the histograms.
TIMING_FIGURE = 'timing.png'
#: The statistics of a quantity, in the order the page shows them (keys without the prefix).
STATISTICS = ('window_size', 'sample_count', 'average_us', 'min_us', 'max_us',
              'standard_deviation_us')
_TITLES = {PERIODICITY: 'state period (us)', EXECUTION_TIME: 'update execution time (us)'}


@dataclass(frozen=True)
class NodeTiming:
    """One node's loop timing as its last /diagnostics status in the bag gave it."""

    statistics: dict[str, dict[str, str]]  #: quantity -> statistic -> value (as published)
    histograms: dict[str, Histogram]  #: quantity -> bins since the start


def node_timing(counters: Mapping[str, str] | None) -> NodeTiming | None:
    """The timing in a node's /diagnostics values; None for a node that publishes none (a bag
    of an older stack) or whose histogram does not read."""
    if not counters or f'{PERIODICITY}.window_size' not in counters:
        return None
    try:
        histograms = histograms_from_fields(counters)
    except InterfaceError:
        return None
    statistics = {q: {s: counters[f'{q}.{s}'] for s in STATISTICS if f'{q}.{s}' in counters}
                  for q in QUANTITIES}
    return NodeTiming(statistics, histograms)


def bag_timing(sim: Mapping[str, str] | None, controller: Mapping[str, str] | None
               ) -> dict[str, NodeTiming]:
    """node name -> its timing, for the nodes whose status has it."""
    found = {SIM_NODE: node_timing(sim), CONTROLLER_NODE: node_timing(controller)}
    return {node: t for node, t in found.items() if t is not None}


def plot_timing(runs: Mapping[str, Mapping[str, NodeTiming]], path: Path) -> Path | None:
    """The histograms of every run (bag name -> node -> timing), one panel per node and
    quantity, as fractions of each run's samples on logarithmic axes; None when no run has
    any."""
    from fftsm_tools.figures.backend import pyplot
    from fftsm_tools.figures.runs import LOG_TITLE, save_png

    nodes = [n for n in (SIM_NODE, CONTROLLER_NODE) if any(n in r for r in runs.values())]
    if not nodes:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(len(nodes), 2, figsize=(9, 2.8 * len(nodes)), squeeze=False)
    for row, node in enumerate(nodes):
        for col, quantity in enumerate(QUANTITIES):
            ax = axes[row][col]
            for label, timing in runs.items():
                h = timing[node].histograms.get(quantity) if node in timing else None
                if h is None or not h.counts.sum():
                    continue
                low = np.maximum(h.low_us, 0.5)  # (the open bins, drawn a bin wide)
                high = np.where(np.isfinite(h.high_us), h.high_us, 2 * low)
                ax.bar(low, h.counts / h.counts.sum(), width=high - low, align='edge',
                       alpha=0.5, label=label)
            ax.set_xscale('log')
            ax.set_yscale('log')
            ax.set_title(f'{node}: {_TITLES[quantity]}', fontsize=9, **LOG_TITLE)
            ax.set_ylabel('fraction of samples', fontsize=8)
            if len(runs) > 1:
                ax.legend(fontsize=7)
    # A fixed layout (what tight_layout gives these labels): tight_layout measures it by a
    # draw, which on these log axes cost as much as the figure itself (0.5 s).
    fig.subplots_adjust(left=0.09, right=0.985, bottom=0.09 / len(nodes) + 0.03,
                        top=1 - 0.1 / len(nodes), wspace=0.25, hspace=0.35)
    save_png(fig, path)
    plt.close(fig)
    return path
