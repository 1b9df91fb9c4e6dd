"""Node health on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): the standard place that
rqt_runtime_monitor, Foxglove and PlotJuggler read; every counter of a node is one KeyValue."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from fftsm_msgs_py.contract import DIAGNOSTICS

__all__ = ['DIAGNOSTICS', 'counters_from_message', 'counters_message']


def counters_message(name: str, hardware_id: str, counters: Mapping[str, object],
                     warn: str = '', stamp: object | None = None,
                     error: bool = False) -> DiagnosticArray:
    """One status named ``name`` with every counter; level WARN with message ``warn`` if set
    (ERROR with ``error``)."""
    msg = DiagnosticArray()
    if stamp is not None:
        msg.header.stamp = stamp
    status = DiagnosticStatus(name=name, hardware_id=hardware_id)
    status.level = DiagnosticStatus.ERROR if error else \
        DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
    status.message = warn or 'running'
    status.values = [KeyValue(key=k, value=str(v)) for k, v in counters.items()]
    msg.status = [status]
    return msg


def counters_from_message(msg: DiagnosticArray, name: str) -> dict[str, str] | None:
    """The counters of status ``name`` in ``msg`` (None if absent)."""
    for status in msg.status:
        if status.name == name:
            return {kv.key: kv.value for kv in status.values}
    return None
