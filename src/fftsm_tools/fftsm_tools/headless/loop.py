"""Headless closed loop: the plant and the law in one process, no ROS transport.

The loop is the docs/design.md one: at ``t_k`` the controller reads the state, computes ``tau_k``,
and the plant holds ``tau_k`` (plus the disturbance at ``t_k``) over ``[t_k, t_k+1)``. It uses
the same :class:`~fftsm_controller.core.ControllerCore` and :class:`~fftsm_sim.core.SimCore`
as the ROS nodes, which is why a lockstep ROS run reproduces it to round-off.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.divergence import Divergence, DivergenceCheck, effort_limits
from fftsm_msgs_py.jit import kernel
from fftsm_tools.analysis.metrics import compute_metrics
from fftsm_tools.scenario import Scenario

if TYPE_CHECKING:
    import pinocchio as pin

    from fftsm_controller.core import ControllerCore
    from fftsm_controller.law.control import LawOutput
    from fftsm_controller.nominal import NominalModel
    from fftsm_controller.trajectory import Reference
    from fftsm_sim.core import SimCore
    from fftsm_sim.plant import FreeFloatingPlant

#: Stands for the number of joints n in the shapes of :data:`SERIES`.
N = -1

#: The arrays of ``timeseries.npz``, with their shapes per sample (``N``: one per joint) and
#: units.
SERIES: dict[str, tuple[tuple[int, ...], str]] = {
    't': ((), 's'),
    'q': ((N,), 'rad'), 'qdot': ((N,), 'rad/s'),
    'q_d': ((N,), 'rad'), 'qdot_d': ((N,), 'rad/s'), 'qddot_d': ((N,), 'rad/s^2'),
    'e1': ((N,), 'rad'), 'e2': ((N,), 'rad/s'),
    'tau': ((N,), 'N*m'), 'u_eq': ((N,), 'N*m'), 'u_sw': ((N,), 'N*m'), 'u_ad': ((N,), 'N*m'),
    's': ((N,), 'rad/s'), 'c_hat': ((3,), '-'), 'disturbance': ((N,), 'N*m'),
    'base_position': ((3,), 'm'), 'base_quaternion': ((4,), 'x, y, z, w'),
    'base_twist': ((6,), 'm/s, rad/s (base frame)'),
    # What the joints got over [t_k, t_k+1) (after the actuators: delay, lag, saturation,
    # friction; the disturbance aside) and what the controller saw (after the sensors). Both
    # equal tau and the state when the plant section has no actuator, sensor or push.
    'tau_applied': ((N,), 'N*m'), 'q_measured': ((N,), 'rad'), 'qdot_measured': ((N,), 'rad/s'),
}
#: The last :data:`SERIES` of a sample, which :func:`record_sample` leaves to the loop.
_IO_SERIES = ('tau_applied', 'q_measured', 'qdot_measured')


def sample_shape(name: str, n: int) -> tuple[int, ...]:
    """The shape of one sample of the :data:`SERIES` array ``name``, for ``n`` joints."""
    return tuple(n if d == N else d for d in SERIES[name][0])


def series_metrics(series: Mapping[str, NDArray[np.float64]], model: pin.Model
                   ) -> dict[str, object]:
    """:func:`~fftsm_tools.analysis.metrics.compute_metrics` of a run's series, with the arm's
    effort limits from the plant's Pinocchio ``model`` (past its 6 free-flyer entries)."""
    return compute_metrics(series['t'], series['e1'], series['e2'], series['tau'],
                           base_quat_xyzw=series['base_quaternion'],
                           effort_limit=effort_limit(model))


def effort_limit(model: pin.Model) -> NDArray[np.float64]:
    """The arm's effort limits (N*m) in the plant's Pinocchio ``model`` (past its 6
    free-flyer entries)."""
    return np.asarray(model.effortLimit, dtype=np.float64)[6:]


def run_metrics(series: Mapping[str, NDArray[np.float64]], model: pin.Model,
                divergence: Divergence | None) -> dict[str, object]:
    """:func:`series_metrics` of a run; for one that diverged, over the samples before the
    divergence (the series end with the sample that tripped the check), with settling times
    that say ``'diverged'``, no RMS after settling and the divergence under ``divergence``
    (docs/design.md "Metrics")."""
    if divergence is None:
        return series_metrics(series, model)
    before = {name: values[:-1] for name, values in series.items()}
    if before['t'].size:
        metrics = series_metrics(before, model)
    else:  # (diverged at the first sample: nothing before it to measure)
        first = series_metrics({name: values[:1] for name, values in series.items()}, model)
        metrics = {key: value if key == 'tolerances' else
                   {k: None for k in value} if isinstance(value, dict) else None
                   for key, value in first.items()}
        metrics['samples'] = 0
    metrics['settling_time_s'] = {'position': 'diverged', 'velocity': 'diverged'}
    metrics['rms_after_settling'] = {'position': None, 'velocity': None}
    metrics['divergence'] = divergence.as_dict()
    return metrics


def _widths(n: int) -> dict[str, int]:
    """The number of values a sample of each :data:`SERIES` array holds."""
    return {name: int(np.prod(sample_shape(name, n), dtype=int)) for name in SERIES}


@dataclass(frozen=True)
class Record:
    """The :data:`SERIES` arrays of a run, all views of one block with a row a sample (so
    that :func:`record_sample` stores a sample in one compiled call)."""

    block: NDArray[np.float64]  #: (samples, width): :data:`SERIES`' values side by side
    series: dict[str, NDArray[np.float64]]  #: name -> view of ``block``'s columns


def allocate_series(samples: int, n: int) -> Record:
    """Zeroed :data:`SERIES` arrays for ``samples`` samples of an ``n``-joint robot, in the
    order of :data:`SERIES`, side by side in one block."""
    widths = _widths(n)
    block = np.zeros((samples, sum(widths.values())))
    series = {}
    start = 0
    for name, (shape, _) in SERIES.items():
        stop = start + widths[name]
        series[name] = block[:, start] if shape == () else block[:, start:stop]
        start = stop
    return Record(block, series)


@dataclass
class RunResult:
    """A run's series (up to and with the sample that tripped the divergence check, if one
    did), its metrics, and its divergence (None: it ran to its end)."""

    scenario: Scenario
    series: dict[str, NDArray[np.float64]]
    metrics: dict[str, object]
    divergence: Divergence | None = None


def build_cores(scenario: Scenario, urdf: str | None = None
                ) -> tuple[ControllerCore[NominalModel], SimCore]:
    """The controller core (nominal URDF model) and the sim core (uncertain plant)."""
    from fftsm_controller.core import ControllerCore
    from fftsm_controller.nominal import NominalModel
    from fftsm_sim.core import SimCore

    robot = scenario.robot
    urdf = robot.urdf if urdf is None else urdf
    n = robot.n
    controller = ControllerCore(NominalModel.from_urdf_string(urdf, robot.joints),
                                scenario.controller.make_law(n), scenario.controller.trajectory(n))
    sim = SimCore(urdf, scenario.plant, scenario.dt, robot.joints)
    return controller, sim


@kernel
def _put(row: NDArray[np.float64], k: int, v: NDArray[np.float64], size: int) -> int:
    """``row[k:k + size] = v``; returns ``k + size``. (Checked: compiled indexing is not.)"""
    if v.shape[0] != size or k + size > row.shape[0]:
        raise ValueError('a recorded value does not have the size of its series')
    for j in range(size):
        row[k + j] = v[j]
    return k + size


@kernel
def _record_row(row: NDArray[np.float64], t: float, q: NDArray[np.float64],
                qdot: NDArray[np.float64], q_d: NDArray[np.float64],
                qdot_d: NDArray[np.float64], qddot_d: NDArray[np.float64],
                e1: NDArray[np.float64], e2: NDArray[np.float64], tau: NDArray[np.float64],
                u_eq: NDArray[np.float64], u_sw: NDArray[np.float64],
                u_ad: NDArray[np.float64], s: NDArray[np.float64],
                c_hat: NDArray[np.float64], pose: NDArray[np.float64],
                twist: NDArray[np.float64]) -> None:
    """One sample into ``row``, in the order of :data:`SERIES`: the disturbance's place (after
    ``c_hat``) is skipped, the pose gives the base position and quaternion, the twist's first
    6 entries the base twist."""
    row[0] = t
    k = _put(row, 1, q, q.shape[0])
    k = _put(row, k, qdot, q.shape[0])
    k = _put(row, k, q_d, q.shape[0])
    k = _put(row, k, qdot_d, q.shape[0])
    k = _put(row, k, qddot_d, q.shape[0])
    k = _put(row, k, e1, q.shape[0])
    k = _put(row, k, e2, q.shape[0])
    k = _put(row, k, tau, q.shape[0])
    k = _put(row, k, u_eq, q.shape[0])
    k = _put(row, k, u_sw, q.shape[0])
    k = _put(row, k, u_ad, q.shape[0])
    k = _put(row, k, s, q.shape[0])
    k = _put(row, k, c_hat, 3)
    k += q.shape[0]  # (the disturbance: the loop stores the one it applies)
    k = _put(row, k, pose[:7], 7)
    _put(row, k, twist[:6], 6)


def record_sample(record: Record, k: int, t: float, q: NDArray[np.float64],
                  qdot: NDArray[np.float64], ref: Reference, out: LawOutput,
                  plant: FreeFloatingPlant) -> None:
    """Store sample ``k`` of every :data:`SERIES` array but the disturbance (the loop stores
    the one it applies), in one compiled call: this runs every step."""
    pose, twist = plant.state_views()
    _record_row(record.block[k], t, q, qdot, ref.q_d, ref.qdot_d, ref.qddot_d, out.e1,
                out.e2, out.tau, out.u_eq, out.u_sw, out.u_ad, out.s, out.c_hat, pose, twist)


def record_refused(record: Record, k: int, t: float, q: NDArray[np.float64],
                   qdot: NDArray[np.float64], ref: Reference, plant: FreeFloatingPlant) -> None:
    """Sample ``k`` of a state the law gave no command for (the run diverged there): the
    state, the reference, ``e1 = q - q_d``, ``e2 = qdot - qdot_d`` and the base; NaN for
    what the law would have given (torques, ``s``, ``c_hat``)."""
    series = record.series
    record.block[k] = np.nan
    series['t'][k] = t
    pose, twist = plant.state_views()
    for name, value in (('q', q), ('qdot', qdot), ('q_d', ref.q_d), ('qdot_d', ref.qdot_d),
                        ('qddot_d', ref.qddot_d), ('e1', q - ref.q_d),
                        ('e2', qdot - ref.qdot_d), ('base_position', pose[:3]),
                        ('base_quaternion', pose[3:7]), ('base_twist', twist[:6])):
        series[name][k] = value


def run_headless(scenario: Scenario, progress: bool = False,
                 on_step: Callable[[int], None] | None = None,
                 gain_schedule: Mapping[int, Mapping[str, object]] | None = None) -> RunResult:
    """Run ``scenario`` to its end, or to the sample that trips the divergence check
    (``fftsm_msgs_py.divergence``: the run stops there), and return the time series, the
    metrics and the divergence.

    A state the law refuses is a divergence when the check says so (it is not finite, or its
    position error is beyond the bound); otherwise its error is raised, as before.

    ``gain_schedule`` maps a step index k to gain changes applied before the command of step k
    is computed (what a runtime parameter change does to the ROS controller).
    """
    import copy

    controller, sim = build_cores(scenario)
    schedule = dict(gain_schedule or {})
    steps = scenario.steps
    record = allocate_series(steps + 1, scenario.robot.n)
    series = record.series
    plant = sim.plant
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=scenario.name, unit='step', unit_scale=True,
                   mininterval=0.5, leave=False, disable=None)  # None: off a terminal
    from fftsm_controller.errors import FftsmControllerError
    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.plugins import ReplaceableGains

    joints = controller.nominal.joint_names
    check = DivergenceCheck(joints, effort_limits(controller.nominal.model, joints),
                            scenario.divergence)
    divergence = None
    sensor, actuator = sim.sensor, sim.actuator
    k = 0
    for k in range(steps + 1):
        t = sim.time
        q, qdot = plant.q, plant.qdot
        q_seen, qdot_seen = (q, qdot) if sensor is None else sim.measured()
        if k in schedule:
            gains = controller.gains
            if not isinstance(gains, ReplaceableGains):
                raise AttributeError(f'a gain schedule needs a gains record with replace(), '
                                     f'got {type(gains).__name__}')
            controller.set_gains(gains.replace(schedule[k]))
        try:
            ref, out = controller.update(t, q_seen, qdot_seen)
        except (FftsmControllerError, LawError):
            ref = controller.trajectory.sample(t)
            divergence = check.state(t, q, qdot, ref.q_d)
            if divergence is None:
                raise
            record_refused(record, k, t, q, qdot, ref, plant)
        else:
            record_sample(record, k, t, q, qdot, ref, out, plant)
            if sensor is not None:  # (the errors are the true ones; the law saw others)
                series['e1'][k] = q - ref.q_d
                series['e2'][k] = qdot - ref.qdot_d
            divergence = check.sample(t, series['e1'][k], out.tau)
        if sensor is not None:
            series['q_measured'][k] = q_seen
            series['qdot_measured'][k] = qdot_seen
        if divergence is not None:
            series['disturbance'][k] = scenario.plant.disturbance(t)
            break
        if k < steps:
            sim.step(out.tau)
            series['disturbance'][k] = sim.last_disturbance
            if actuator is not None:
                series['tau_applied'][k] = sim.last_applied
            if bar is not None and ((k + 1) % 100 == 0 or k + 1 == steps):
                bar.update(k + 1 - bar.n)  # (k + 1 steps done: it said 100 after the first)
            if on_step is not None:
                on_step(k)
    else:
        series['disturbance'][steps] = scenario.plant.disturbance(sim.time)
    if actuator is not None and np.isfinite(series['tau'][k]).all():
        # (no step follows the last sample: what the joints would get over the next one)
        series['tau_applied'][k] = copy.deepcopy(actuator).apply(series['tau'][k], plant.qdot)
    fill_ideal_io(series, actuator is None, sensor is None)
    series = {name: values[:k + 1] for name, values in series.items()}
    if bar is not None:
        bar.close()
    return RunResult(scenario, series, run_metrics(series, plant.model, divergence),
                     divergence)


def fill_ideal_io(series: Mapping[str, NDArray[np.float64]], ideal_actuator: bool,
                  ideal_sensor: bool) -> None:
    """Without actuators the joints got the command (``tau_applied = tau``); without sensors
    the controller saw the state (``q_measured = q``, ``qdot_measured = qdot``): filled in
    once, after the loop."""
    if ideal_actuator:
        series['tau_applied'][...] = series['tau']
    if ideal_sensor:
        series['q_measured'][...] = series['q']
        series['qdot_measured'][...] = series['qdot']


def write_run(result: RunResult, out: Path, plots: bool = True) -> None:
    """``out/timeseries.npz``, ``out/metrics.json`` (+ ``out/scenario.yaml``) and plots."""
    import yaml

    out.mkdir(parents=True, exist_ok=True)
    # numpy's stub types **kwds loosely enough to collide with allow_pickle: the keys are ours.
    np.savez_compressed(out / 'timeseries.npz', **result.series)  # type: ignore[arg-type]
    metrics = {'scenario': result.scenario.name, **result.metrics}
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n', encoding='utf-8')
    (out / 'scenario.yaml').write_text(yaml.safe_dump(dict(result.scenario.document),
                                                      sort_keys=False), encoding='utf-8')
    if plots:
        from fftsm_tools.figures.runs import plot_run

        plot_run({result.scenario.name: result.series}, out)
