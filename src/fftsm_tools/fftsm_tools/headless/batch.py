"""Many headless runs stepped together: the plants, the nominal model and the law over arrays
with a leading run axis (batched studies, docs/performance.md).

The loop is :func:`~fftsm_tools.headless.loop.run_headless`'s, for every run of a batch at once:
the same cores (``PlantBatch`` on the plant's stepper, ``NominalModel.batch_terms``,
``LawBatch`` on the law's kernels), so each run's series equal its single run's bit for bit
(``test_batch.py``). Runs can share a batch when :func:`batch_key` is equal: one
robot, step, duration, plant model (uncertainty), integrator, and an NFSMS law; they may differ
in gains, initial state, reference and disturbance. A run that fails leaves the batch with the
error its single run would raise, at the same step, and one that diverges with its single run's
divergence and series; the others go on.
"""

from __future__ import annotations

import copy
import pickle
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.batch import BATCHABLE_LAWS, LawBatch
from fftsm_msgs_py.divergence import Divergence, DivergenceCheck, effort_limits
from fftsm_tools.headless.loop import build_cores, fill_ideal_io, run_metrics, sample_shape
from fftsm_tools.scenario import Scenario

#: The series a batched run keeps (the metrics' inputs and the state), with their
#: :data:`~fftsm_tools.headless.loop.SERIES` names.
BATCH_SERIES: tuple[str, ...] = ('t', 'q', 'qdot', 'e1', 'e2', 'tau', 's', 'c_hat',
                                 'base_quaternion', 'tau_applied', 'q_measured',
                                 'qdot_measured')
#: The metrics' inputs among them (``run_batch(..., series=False)`` keeps these only).
_METRIC_SERIES: tuple[str, ...] = ('t', 'e1', 'e2', 'tau', 'base_quaternion')


@dataclass
class BatchRun:
    """One run of a batch: its series (:data:`BATCH_SERIES`, up to the failing step, or with
    the sample it diverged at), its metrics (None if it failed), the error and the number of
    plant steps made, and its divergence (as its single run gives them)."""

    scenario: Scenario
    series: dict[str, NDArray[np.float64]]
    metrics: dict[str, object] | None
    error: Exception | None
    steps_done: int
    divergence: Divergence | None = None


def batch_key(scenario: Scenario) -> Hashable | None:
    """What runs must share to be stepped together, or None when this run cannot be batched
    (a comparison law: only the NFSMS controllers have batch kernels,
    :data:`~fftsm_controller.law.batch.BATCHABLE_LAWS`)."""
    if scenario.controller.law not in BATCHABLE_LAWS:
        return None
    plant = scenario.plant
    return (scenario.robot.urdf, tuple(scenario.robot.joints), scenario.dt, scenario.steps,
            pickle.dumps(plant.uncertainty), plant.integrator, plant.substeps,
            plant.actuator.armature)


_T = TypeVar('_T')


def _shared(objects: Sequence[_T], key: Callable[[_T], Hashable]
            ) -> tuple[list[_T], NDArray[np.intp]]:
    """The distinct objects (by ``key``) and, for each input, the index of its distinct one:
    runs that share a reference or a disturbance sample it once a step."""
    seen: dict[Hashable, int] = {}
    distinct: list[_T] = []
    index = np.empty(len(objects), dtype=np.intp)
    for i, obj in enumerate(objects):
        k = key(obj)
        if k not in seen:
            seen[k] = len(distinct)
            distinct.append(obj)
        index[i] = seen[k]
    return distinct, index


def run_batch(scenarios: Sequence[Scenario], on_step: Callable[[int], None] | None = None,
              threads: int = 1, series: bool = True) -> list[BatchRun]:
    """Run ``scenarios`` (one :func:`batch_key`) together, to their common end; the plants'
    accelerations on ``threads`` threads (Pinocchio's ``abaInParallel``: results do not
    depend on it). ``series=False`` keeps only the metrics' inputs in each run's series
    (``t``, ``e1``, ``e2``, ``tau``, ``base_quaternion``: what a study stores).

    Raises:
        ValueError: the scenarios do not share a batch key.
        LawError, ModelError, SimError: the cores refuse the first scenario (as its single
            run would before its first step).
    """
    from fftsm_controller.errors import FftsmControllerError
    from fftsm_sim.core import io_devices
    from fftsm_sim.plant import PlantBatch

    if not scenarios:
        return []
    key = batch_key(scenarios[0])
    if key is None or any(batch_key(s) != key for s in scenarios):
        raise ValueError('run_batch: the scenarios do not share a batch key')
    first = scenarios[0]
    controller, sim = build_cores(first)
    n = first.robot.n
    size = len(scenarios)
    laws = [s.controller.make_law(n) for s in scenarios]
    law = LawBatch(laws)
    nominal = controller.nominal
    plant = PlantBatch(sim.plant, size, threads)
    for r, s in enumerate(scenarios):
        plant.reset(r, s.plant.q0, s.plant.qdot0, s.plant.base_twist0)
    trajectories, traj_of = _shared([s.controller.trajectory(n) for s in scenarios],
                                    pickle.dumps)
    disturbances, dist_of = _shared([s.plant.disturbance for s in scenarios], pickle.dumps)
    # Each run's actuator, sensor and pushes (by run, not by row: rows leave, runs stay).
    devices = [io_devices(s.plant, plant.model, nominal.joint_names, sim.dt) for s in scenarios]
    actuators = [a for a, _, _ in devices]
    sensors = [m for _, m, _ in devices]
    pushes = [p for _, _, p in devices]
    any_actuator = any(a is not None for a in actuators)
    any_sensor = any(m is not None for m in sensors)
    any_push = any(p is not None for p in pushes)

    steps = first.steps
    dt, dt_ns = sim.dt, sim.dt_ns
    recorded = {name: np.zeros((steps + 1, size, *sample_shape(name, n)))
                for name in (BATCH_SERIES if series else _METRIC_SERIES)}
    alive = np.arange(size)  # the run of each batch row (rows leave as their runs fail)
    errors: dict[int, Exception] = {}
    diverged: dict[int, Divergence] = {}
    ended = np.full(size, steps)  # the plant steps each run made
    t_prev: float | None = None
    limits = effort_limits(nominal.model, nominal.joint_names)
    checks = [DivergenceCheck(nominal.joint_names, limits, s.divergence) for s in scenarios]
    max_e1 = np.array([c.bounds.max_position_error for c in checks])
    tau_bound = np.array([c.tau_bound for c in checks])

    def drop(failed: Mapping[int, Exception | Divergence], k: int) -> None:
        """The runs of the batch rows ``failed`` end at step ``k`` with their errors or
        divergences."""
        nonlocal alive
        for row, why in failed.items():
            if isinstance(why, Divergence):
                diverged[int(alive[row])] = why
            else:
                errors[int(alive[row])] = why
            ended[alive[row]] = k
        rows = [r for r in range(len(alive)) if r not in failed]
        alive = alive[rows]
        plant.keep(rows)
        law.keep(rows)

    def refused(row: int, k: int, t: float, q: NDArray[np.float64],
                qdot: NDArray[np.float64], q_d: NDArray[np.float64],
                qdot_d: NDArray[np.float64]) -> None:
        """Sample ``k`` of the run of batch row ``row``, whose state the law gave no command
        for, as :func:`~fftsm_tools.headless.loop.record_refused` records it."""
        r = int(alive[row])
        for values in recorded.values():
            values[k, r] = np.nan
        recorded['t'][k, r] = t
        own = {'e1': q[row] - q_d[row], 'e2': qdot[row] - qdot_d[row],
               'base_quaternion': plant.X[row, 3:7], 'q': q[row], 'qdot': qdot[row]}
        for name, value in own.items():
            if name in recorded:
                recorded[name][k, r] = value

    for k in range(steps + 1):
        if not len(alive):
            break
        t = k * dt_ns / 1e9
        q, qdot = plant.q, plant.qdot
        rows_now = len(alive)
        q_d, qdot_d, qddot_d = (np.empty((rows_now, n)) for _ in range(3))
        for i, trajectory in enumerate(trajectories):
            mine = traj_of[alive] == i
            ref = trajectory.sample(t)
            q_d[mine], qdot_d[mine], qddot_d[mine] = ref.q_d, ref.qdot_d, ref.qddot_d
        if not (np.isfinite(q).all() and np.isfinite(qdot).all()):
            bad: dict[int, Exception | Divergence] = {}
            for row in np.flatnonzero(~(np.isfinite(q).all(axis=1)
                                        & np.isfinite(qdot).all(axis=1))):
                i = int(row)
                divergence = checks[alive[i]].state(t, q[i], qdot[i], q_d[i])
                if divergence is not None:  # (always: the state is not finite)
                    refused(i, k, t, q, qdot, q_d, qdot_d)
                    bad[i] = divergence
                    continue
                try:
                    nominal.check_state(q[i], qdot[i])
                except FftsmControllerError as err:
                    bad[i] = err
            keep = [r for r in range(rows_now) if r not in bad]
            drop(bad, k)
            if not len(alive):
                break
            q, qdot = plant.q, plant.qdot
            q_d, qdot_d, qddot_d = q_d[keep], qdot_d[keep], qddot_d[keep]
            rows_now = len(alive)
        q_seen, qdot_seen = q, qdot
        if any_sensor:
            q_seen, qdot_seen = q.copy(), qdot.copy()
            for i, run in enumerate(alive):
                sensor = sensors[run]
                if sensor is not None:
                    q_seen[i], qdot_seen[i] = sensor.measure(k, q[i], qdot[i])
        H0, C0qdot = nominal.batch_terms(q_seen, qdot_seen)
        out = law.step(q_seen, qdot_seen, q_d, qdot_d, qddot_d, H0, C0qdot,
                       0.0 if t_prev is None else t - t_prev)
        t_prev = t
        # (the true errors: the law's own are those of what it saw)
        e1, e2 = (out.e1, out.e2) if not any_sensor else (q - q_d, qdot - qdot_d)
        cols = slice(None) if rows_now == size else alive
        recorded['t'][k, cols] = t
        for name, value in (('e1', e1), ('e2', e2), ('tau', out.tau),
                            ('base_quaternion', plant.X[:, 3:7])):
            recorded[name][k, cols] = value
        if series:
            for name, value in (('q', q), ('qdot', qdot), ('s', out.s), ('c_hat', out.c_hat),
                                ('q_measured', q_seen), ('qdot_measured', qdot_seen)):
                recorded[name][k, cols] = value
        ends: dict[int, Exception | Divergence] = {}
        for failed_row, failure in out.failed.items():
            i = failed_row
            divergence = checks[alive[i]].state(t, q[i], qdot[i], q_d[i])
            if divergence is not None:
                refused(i, k, t, q, qdot, q_d, qdot_d)
            ends[i] = failure if divergence is None else divergence
        with np.errstate(invalid='ignore'):
            beyond = (np.abs(e1) > max_e1[alive, None]).any(axis=1) | \
                (np.abs(out.tau) > tau_bound[alive]).any(axis=1)
        for hit in np.flatnonzero(beyond):
            i = int(hit)
            if i not in ends:
                divergence = checks[alive[i]].sample(t, e1[i], out.tau[i])
                if divergence is not None:
                    ends[i] = divergence
        if series and any_actuator:
            last = ends if k < steps else range(rows_now)
            for i in last:  # (no step follows: what the joints would get over the next one)
                actuator = actuators[alive[i]]
                if actuator is not None and np.isfinite(out.tau[i]).all():
                    recorded['tau_applied'][k, alive[i]] = copy.deepcopy(actuator).apply(
                        out.tau[i], qdot[i])
        tau = out.tau
        if ends:
            drop(ends, k)
            tau = np.delete(tau, list(ends), axis=0)
            qdot = np.delete(qdot, list(ends), axis=0)
        if k < steps and len(alive):
            d = np.empty((len(alive), n))
            for i, disturbance in enumerate(disturbances):
                d[dist_of[alive] == i] = disturbance(t)
            applied = tau
            if any_actuator:
                applied = tau.copy()
                for i, run in enumerate(alive):
                    actuator = actuators[run]
                    if actuator is not None:
                        applied[i] = actuator.apply(tau[i], qdot[i])
                        if series:
                            recorded['tau_applied'][k, run] = applied[i]
            external = None
            if any_push:
                forces = [None if (push := pushes[run]) is None else push.force(k, plant.X[i])
                          for i, run in enumerate(alive)]
                if any(f is not None for f in forces):
                    external = np.zeros((len(alive), plant.model.nv))
                    for i, force in enumerate(forces):
                        if force is not None:
                            external[i] = force
            plant.step(applied, d, dt, external)
            if on_step is not None:
                on_step(k)
    runs = []
    for r, scenario in enumerate(scenarios):
        samples = int(ended[r]) + (0 if r in errors else 1)
        own = {name: np.ascontiguousarray(values[:samples, r])
               for name, values in recorded.items()}
        if series:
            fill_ideal_io(own, actuators[r] is None, sensors[r] is None)
        metrics = None if r in errors else run_metrics(own, plant.model, diverged.get(r))
        runs.append(BatchRun(scenario, own, metrics, errors.get(r), int(ended[r]),
                             diverged.get(r)))
    return runs
