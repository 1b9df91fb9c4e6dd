"""``fftsm report``'s files: bags read (:mod:`~fftsm_tools.report.reading`), assembled
(:mod:`~fftsm_tools.report.series`) and written as ``metrics.json``, ``report.json``, the
series, the plots, the replay and ``index.html`` (docs/reports.md "What DIR holds")."""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np

from fftsm_msgs_py.contract import CONTROLLER_NODE
from fftsm_tools.errors import ToolsError
from fftsm_tools.figures.pool import FigurePool
from fftsm_tools.report.documents import (
    details_document,
    file_name,
    metrics_document,
    run_names,
)
from fftsm_tools.report.model import REPLAY, BagReport
from fftsm_tools.report.page import index_html
from fftsm_tools.report.reading import collect
from fftsm_tools.report.series import assemble


def read_bag(path: Path | str, controller_node: str = CONTROLLER_NODE,
             progress: bool = False) -> BagReport:
    """Read one bag (a rosbag2 directory or an .mcap file) into series and metrics."""
    from fftsm_tools.recording.description import read_description
    from fftsm_tools.report.divergence import with_divergence
    from fftsm_tools.report.timing import bag_timing

    path = Path(path)
    collected = collect(path, controller_node, progress)
    report = with_divergence(assemble(path, collected, controller_node),
                             collected.controller_counters, collected.sim_counters)
    description = read_description(collected.custom_data)
    scenario = report.scenario or description.scenario
    return dataclasses.replace(
        report, description=description, scenario=scenario,
        timing=bag_timing(collected.sim_counters, collected.controller_counters))


def write_replay_of(report: BagReport, path: Path) -> Path | None:
    """The run's motion as ``replay.gif`` (:mod:`fftsm_tools.figures.replay`), when the bag has the
    robot description and states to draw; a description that does not build is a note."""
    from fftsm_msgs_py.errors import InterfaceError
    from fftsm_tools.figures.replay import write_replay

    if not report.urdf or not report.joint_names:
        return None
    try:
        return write_replay(report.series, report.urdf, report.joint_names, path)
    except InterfaceError as err:
        print(f'fftsm report: no replay: {err}', file=sys.stderr)
        return None


def write_report(bags: Sequence[Path | str], out: Path, controller_node: str = CONTROLLER_NODE,
                 plots: bool = True, progress: bool = False, scenario: str | None = None,
                 workers: int = 1) -> list[BagReport]:
    """Read ``bags`` and write their report into ``out`` (what ``fftsm report`` does).
    ``scenario``: the scenario's name for a bag that does not record it (``fftsm run`` knows
    it). ``workers``: processes that draw the figures (:class:`FigurePool`; its workers
    start before the bags are read, and import while they are)."""
    with FigurePool(workers if plots else 1) as pool:
        reports = [read_bag(bag, controller_node, progress) for bag in bags]
        if scenario is not None:
            reports = [r if r.scenario else dataclasses.replace(r, scenario=scenario)
                       for r in reports]
        write_reports(reports, out, plots, pool)
    return reports


def write_reports(reports: Sequence[BagReport], out: Path, plots: bool = True,
                  pool: FigurePool | None = None) -> list[Path]:
    """``out/metrics.json``, ``out/report.json``, the series (``.npz``), the plots and
    ``out/index.html`` of bags already read; returns the files written. ``pool``: the replay
    and the timing histograms are drawn by its workers while this process draws the rest
    (about half of the figures' time each, for one bag)."""
    if not reports:
        raise ToolsError('no bag to report on')
    out.mkdir(parents=True, exist_ok=True)
    names = run_names([r.path for r in reports])
    by_name = dict(zip(names, reports, strict=True))
    single = len(reports) == 1
    handed: list[Future[Path | None]] = []
    if plots:
        from fftsm_tools.report.timing import TIMING_FIGURE, plot_timing

        pool = pool or FigurePool()
        # handed away first: the workers draw them while this process writes and draws the rest
        if single:
            handed.append(pool.submit(write_replay_of, reports[0], out / REPLAY))
        handed.append(pool.submit(plot_timing, {n: r.timing for n, r in by_name.items()},
                                  out / TIMING_FIGURE))
    written: list[Path] = []
    metrics: Any = metrics_document(reports[0]) if single else {
        n: metrics_document(r) for n, r in by_name.items()}
    details: Any = details_document(reports[0]) if single else {
        n: details_document(r) for n, r in by_name.items()}
    for name, doc in (('metrics.json', metrics), ('report.json', details)):
        (out / name).write_text(json.dumps(doc, indent=2) + '\n', encoding='utf-8')
        written.append(out / name)
    savez: Any = np.savez_compressed  # numpy's stub mistypes **arrays beside allow_pickle
    for name, report in by_name.items():
        npz = out / ('timeseries.npz' if single else f'timeseries_{file_name(name)}.npz')
        savez(npz, **report.series)
        written.append(npz)
    images: list[Path] = []
    if plots:
        from fftsm_tools.figures.runs import plot_run

        events = [(ch.t, ch.label if single else f'{n}: {ch.label}')
                  for n, r in by_name.items() for ch in r.changes]
        images = plot_run({n: r.series for n, r in by_name.items()}, out, events)
        images += [p for p in (f.result() for f in handed) if p is not None]
        written += images
    (out / 'index.html').write_text(index_html(by_name, [p.name for p in images]),
                                    encoding='utf-8')
    written.append(out / 'index.html')
    return written
