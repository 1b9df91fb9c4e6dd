"""Reports of recorded runs (``fftsm report``): a rosbag2 bag back to the headless time series,
the docs/design.md metrics, the parameter changes, plots and an HTML page (docs/reports.md).

One job per module: :mod:`~fftsm_tools.report.model` (what a report holds),
:mod:`~fftsm_tools.report.reading` (the bag's raw messages decoded a topic at a time),
:mod:`~fftsm_tools.report.series` (series, metrics and changes),
:mod:`~fftsm_tools.report.documents` (the JSON files), :mod:`~fftsm_tools.report.page` (the
HTML page, from a template) and :mod:`~fftsm_tools.report.writing` (the report's files).
Reading needs rosbags and numpy only (no rclpy).
"""

from __future__ import annotations

from fftsm_tools.report.documents import metrics_document, run_names
from fftsm_tools.report.model import REPLAY, BagReport, ParameterChange, format_value
from fftsm_tools.report.page import index_html
from fftsm_tools.report.series import effort_limits
from fftsm_tools.report.writing import read_bag, write_report, write_reports

__all__ = ['REPLAY', 'BagReport', 'ParameterChange', 'effort_limits', 'format_value',
           'index_html', 'metrics_document', 'read_bag', 'run_names', 'write_report',
           'write_reports']
