"""Cost (and, with --accuracy, accuracy) of the plant integrators and the nominal-model terms.

    .venv/bin/python benchmarks/bench_plant.py              # microseconds per call
    .venv/bin/python benchmarks/bench_plant.py --accuracy   # integrator error vs a reference

The numbers quoted in docs/plant.md come from this script.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fftsm_controller.nominal import NominalModel
from fftsm_sim.description import load_urdf
from fftsm_sim.disturbance import BandLimitedNoise, Sinusoid
from fftsm_sim.integrators import INTEGRATORS
from fftsm_sim.plant import FreeFloatingPlant
from fftsm_sim.uncertainty import Uncertainty

DT = 1e-3  # s, the control step of the paper scenario
# The paper's case 3 (section 4): q(0) rad, qdot(0) rad/s.
Q0 = np.array([0.0, np.pi / 3, 0.0, np.pi / 4, np.pi / 4, 0.0, np.pi / 6])
QDOT0 = np.array([0.1, 0.2, -0.1, 0.05, 0.0, 0.05, -0.1])
Q_C = Q0 + 0.1  # rad, centre of the docs/design.md desired trajectory


def per_call_us(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean wall time of ``fn()``, microseconds."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(samples)


def bench_costs(calls: int, repeats: int) -> None:
    urdf = load_urdf()
    tau = np.zeros(7)
    d = Sinusoid()
    d_buf = np.zeros(7)
    for integrator in INTEGRATORS:
        plant = FreeFloatingPlant(urdf, Uncertainty.paper(), integrator=integrator)
        plant.reset(Q0, QDOT0)
        us = per_call_us(functools.partial(plant.step, tau, d_buf, DT), calls, repeats)
        print(f'plant.step ({integrator}, substeps=1):  {us:8.2f} us')
    # MuJoCo's RK4 step on the same robot (no uncertainty on either side), interleaved with
    # the plant's, as a ratio: the machine's speed drifts within a run.
    import mujoco

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
    from mujoco_reference import mujoco_model

    model = mujoco_model(urdf)
    data = mujoco.MjData(model)
    plant = FreeFloatingPlant(urdf)
    plant.reset(Q0, QDOT0)
    ratios = []
    for _ in range(repeats):
        mj = per_call_us(functools.partial(mujoco.mj_step, model, data), calls, 1)
        ours = per_call_us(functools.partial(plant.step, tau, d_buf, DT), calls, 1)
        ratios.append(ours / mj)
    print(f'mujoco.mj_step (RK4, same robot):        {mj:8.2f} us; plant.step (rk4) / mj_step '
          f'= {statistics.median(ratios):.2f} (median of {repeats}, interleaved)')
    nominal = NominalModel.from_urdf_string(urdf)
    us = per_call_us(lambda: nominal.terms(Q0, QDOT0), calls, repeats)
    print(f'NominalModel.terms:                     {us:8.2f} us')
    us = per_call_us(lambda: d(0.123, d_buf), calls, repeats)
    print(f'Sinusoid disturbance (out=):            {us:8.2f} us')


def _run(integrator: str, substeps: int, scenario: str, duration: float
         ) -> dict[str, NDArray[np.float64]]:
    """Simulate a scenario with a 1 ms zero-order hold; return sampled state histories."""
    urdf = load_urdf()
    plant = FreeFloatingPlant(urdf, Uncertainty.paper(), integrator=integrator,
                              substeps=substeps)
    steps = round(duration / DT)
    if scenario == 'open_loop':
        # Smooth random torques from rest, no controller: the light distal joints spin.
        torque = BandLimitedNoise(std=2.0, cutoff_hz=0.5, seed=0)
        plant.reset(Q0 - 0.1, np.zeros(7))
    else:
        # Computed-torque PD on the nominal model tracking the docs/design.md trajectory from
        # case 3, with the paper's uncertainty and disturbance: kN*m torques at the start.
        nominal = NominalModel.from_urdf_string(urdf)
        disturbance = Sinusoid()
        plant.reset(Q0, QDOT0)
    hist: dict[str, list[NDArray[np.float64]]] = {'q': [], 'qdot': [], 'h': [], 'R': [],
                                                  'u': []}

    def record() -> None:
        hist['q'].append(plant.q)
        hist['qdot'].append(plant.qdot)
        hist['h'].append(plant.momentum())
        hist['R'].append(plant.base_pose.rotation)

    record()
    t = 0.0
    for _ in range(steps):
        if scenario == 'open_loop':
            u = torque(t)
            d = np.zeros(7)
        else:
            q, qdot = plant.q, plant.qdot
            q_d = Q_C + 0.2 * np.sin(0.5 * t)
            qdot_d = 0.1 * np.cos(0.5 * t) * np.ones(7)
            qddot_d = -0.05 * np.sin(0.5 * t) * np.ones(7)
            H0, C0qdot = nominal.terms(q, qdot)
            u = H0 @ (qddot_d + 100.0 * (q_d - q) + 20.0 * (qdot_d - qdot)) + C0qdot
            d = disturbance(t)
        plant.step(u, d, DT)
        hist['u'].append(u + d)
        t += DT
        record()
    return {key: np.array(value) for key, value in hist.items()}


def bench_accuracy() -> None:
    runs = [('semi_implicit_euler', 1), ('semi_implicit_euler', 4), ('semi_implicit_euler', 10),
            ('rk4', 1), ('rk4', 2)]
    for scenario, duration in (('open_loop', 3.0), ('closed_loop', 2.0)):
        reference = _run('rk4', 20, scenario, duration)
        print(f'\nscenario {scenario}, {duration:.0f} s at dt = 1 ms '
              f'(reference: rk4 with 20 substeps; its peak |q - q(0)| '
              f'{np.abs(reference["q"] - reference["q"][0]).max():.2f} rad, '
              f'peak |qdot| {np.abs(reference["qdot"]).max():.2f} rad/s, '
              f'peak |tau + d| {np.abs(reference["u"]).max():.0f} N*m)')
        print(f'{"integrator":>22} {"sub":>3} {"max|dq| rad":>12} {"max|dqdot|":>12} '
              f'{"base att. rad":>13} {"|dp| kg*m/s":>12} {"|dL| kg*m^2/s":>13}')
        for integrator, substeps in runs:
            run = _run(integrator, substeps, scenario, duration)
            dq = np.abs(run['q'] - reference['q']).max()
            dqdot = np.abs(run['qdot'] - reference['qdot']).max()
            attitude = max(np.linalg.norm(pin.log3(r_ref.T @ r))
                           for r, r_ref in zip(run['R'], reference['R'], strict=True))
            drift = run['h'] - run['h'][0]  # momentum drift from the initial (zero) value
            dp = np.linalg.norm(drift[:, :3], axis=1).max()
            dL = np.linalg.norm(drift[:, 3:], axis=1).max()
            print(f'{integrator:>22} {substeps:>3} {dq:12.2e} {dqdot:12.2e} {attitude:13.2e} '
                  f'{dp:12.2e} {dL:13.2e}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--calls', type=int, default=20000, help='calls per timing repeat')
    parser.add_argument('--repeats', type=int, default=3, help='timing repeats (median shown)')
    parser.add_argument('--accuracy', action='store_true',
                        help='also compare the integrators against a fine reference '
                             '(takes about a minute)')
    args = parser.parse_args()
    bench_costs(args.calls, args.repeats)
    if args.accuracy:
        bench_accuracy()


if __name__ == '__main__':
    main()
