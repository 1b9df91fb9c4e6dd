"""The scores of ``fftsm bench`` (docs/benchmark.md "The scores"), from stored run records
and the nominal runs.

- A run **succeeds** when it neither diverged nor failed, settles in position (every joint's
  ``|e1_i| <= 1e-3`` rad from some time to the end, within the run's duration) and its
  commanded torque exceeds the effort limit in at most :data:`SATURATION_SHARE` of its
  samples.
- The **robustness** of a law to a perturbation is the mean over its levels of the fraction
  of successful runs (the area under the robustness curve, 0 to 1); it **breaks** at the
  first level whose fraction is below 1/2.
- The **performance** of a law is the mean over settling time, effort and torque total
  variation of the best law's value divided by its own (1: the best in all three), the best
  among the laws whose nominal run settles; a law whose run does not settle scores 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: A successful run saturates in at most this share of its samples.
SATURATION_SHARE = 0.10
#: A law breaks at the first level whose success fraction is below this.
BREAK_FRACTION = 0.5
PERFORMANCE_METRICS = ('settling_time_s', 'effort', 'torque_variation')


def succeeded(record: Mapping[str, Any] | None, share: float = SATURATION_SHARE) -> bool:
    """Whether a stored run record is a success (module docstring)."""
    if record is None or record.get('status') != 'ok':
        return False
    metrics = record.get('metrics') or {}
    settled = metrics.get('settling_time_s.position')
    duration = metrics.get('duration_s')
    if settled is None or duration is None or not float(settled) <= float(duration):
        return False
    samples = int(metrics.get('samples') or 0)
    saturated = int(metrics.get('saturation_count') or 0)
    return samples > 0 and saturated / samples <= share


def success_fractions(cells: Sequence[Sequence[str]], records: Mapping[str, Any],
                      share: float = SATURATION_SHARE) -> list[float]:
    """The fraction of successful runs at each level (a row of run ids, one a seed)."""
    return [sum(succeeded(records.get(run_id), share) for run_id in row) / len(row)
            for row in cells]


def robustness(fractions: Sequence[float]) -> float:
    """The mean success fraction over the levels (0 to 1)."""
    return float(np.mean(fractions)) if fractions else 0.0


def break_level(levels: Sequence[float], fractions: Sequence[float]) -> float | None:
    """The first level whose success fraction is below :data:`BREAK_FRACTION`, None when
    none is (the law holds up to the severe level)."""
    for level, fraction in zip(levels, fractions, strict=True):
        if fraction < BREAK_FRACTION:
            return float(level)
    return None


@dataclass(frozen=True)
class Nominal:
    """What the performance score reads from a law's nominal run."""

    status: str  #: ok, diverged or error
    settling_time_s: float | None  #: position settling time, s (None: not settled)
    effort: float | None  #: sum_k tau_k^T tau_k dt, N^2*m^2*s
    torque_variation: float | None  #: sum_k ||tau_k+1 - tau_k||_1, N*m
    chattering_index: float | None  #: N*m/s after settling
    peak_torque: float | None  #: N*m
    saturation_share: float | None  #: samples with a torque beyond the effort limit

    def as_dict(self) -> dict[str, Any]:
        return {'status': self.status, 'settling_time_s': self.settling_time_s,
                'effort': self.effort,
                'torque_variation': self.torque_variation,
                'chattering_index': self.chattering_index,
                'peak_torque': self.peak_torque,
                'saturation_share': self.saturation_share}


def effort(t: NDArray[np.float64], tau: NDArray[np.float64]) -> float:
    """``sum_k tau_k^T tau_k dt_k`` (N^2*m^2*s): each sample's torque held over its step
    (the last sample, which no step follows, counts for nothing)."""
    dt = np.diff(t)
    return float(np.sum(np.einsum('ij,ij->i', tau[:-1], tau[:-1]) * dt))


def nominal_from_metrics(status: str, metrics: Mapping[str, Any], effort_value: float | None
                         ) -> Nominal:
    """A :class:`Nominal` from a run's status, metrics (``compute_metrics``') and effort."""
    if status != 'ok':
        return Nominal(status, None, None, None, None, None, None)
    samples = int(metrics.get('samples') or 0)
    saturated = metrics.get('saturation_count')
    return Nominal(status, metrics['settling_time_s']['position'], effort_value,
                   float(metrics['torque_total_variation_Nm']),
                   float(metrics['chattering_index']), float(metrics['peak_torque_Nm']),
                   None if saturated is None or not samples else int(saturated) / samples)


def _ratio(best: float | None, value: float | None) -> float:
    if value is None or best is None or not math.isfinite(value):
        return 0.0
    if value <= 0.0:
        return 1.0
    return float(best / value)


def performance(nominal: Mapping[str, Nominal]) -> dict[str, dict[str, float]]:
    """Law -> ``{metric: best / value, ..., 'score': their mean}`` (module docstring); the
    best values are those of the laws whose nominal run settles, and a law whose run does not
    settle scores 0 (a small effort that never reaches the tolerance is no performance)."""
    settled = [n for n in nominal.values() if n.settling_time_s is not None]
    best: dict[str, float | None] = {}
    for name in PERFORMANCE_METRICS:
        values = [v for n in settled if (v := getattr(n, name)) is not None and math.isfinite(v)]
        best[name] = min(values) if values else None
    table: dict[str, dict[str, float]] = {}
    for law, n in nominal.items():
        ratios = {name: _ratio(best[name], getattr(n, name)) if n.settling_time_s is not None
                  else 0.0 for name in PERFORMANCE_METRICS}
        ratios['score'] = float(np.mean(list(ratios.values())))
        table[law] = ratios
    return table
