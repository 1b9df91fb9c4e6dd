"""What the simulator reports on /diagnostics (fftsm_sim.status), at fixed times (no ROS).

The values are built from a real StepProtocol, RunEnd and LoopTiming fed known samples; the test
checks each field against the samples, written out another way (numpy's percentiles).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from fftsm_msgs_py.loop_timing import LoopTiming
from fftsm_sim.run_end import RunEnd
from fftsm_sim.status import COUNTER_ORDER, counters, status_message, status_values
from fftsm_sim.stepping import StepProtocol

MS = 1_000_000  # ns
OWN = {'steps': 12, 'rejected_commands': 1, 'recorder_holds': 2, 'recorder_stalls': 0}


def _protocol() -> StepProtocol:
    return StepProtocol(7, True, 10 * MS, 0.05, 3)


def test_the_counters_come_in_their_order_whoever_keeps_them() -> None:
    protocol = _protocol()
    protocol.counters['state_resends'] = 4
    merged = counters(dict(reversed(OWN.items())), protocol.counters)
    assert tuple(merged) == COUNTER_ORDER
    assert merged == {**dict.fromkeys(COUNTER_ORDER, 0), **OWN, 'state_resends': 4}
    with pytest.raises(KeyError):  # (a counter nobody keeps is a mistake, not a 0)
        counters({'steps': 1}, protocol.counters)


def test_before_the_start_there_is_no_wall_time_and_no_statistics() -> None:
    protocol = _protocol()
    run = RunEnd(None, True)
    values = status_values(counters(OWN, protocol.counters), 0.0, 0.001, run, protocol,
                           LoopTiming(), 50.0)
    assert list(values)[:len(COUNTER_ORDER)] == list(COUNTER_ORDER)
    assert values['sim_time_s'] == '0.0' and values['dt_s'] == '0.001'
    assert values['end_step'] == 0 and values['finished'] == 0  # (0: unbounded)
    assert 'wall_time_s' not in values
    assert [values[f'{q}_p{p}_us'] for q in ('latency', 'jitter') for p in (50, 99)] == \
        ['nan'] * 4
    assert set(LoopTiming().fields()) <= set(values)


def test_a_running_and_a_finished_run_report_their_facts_and_percentiles_in_us() -> None:
    protocol = _protocol()
    rng = np.random.default_rng(7)
    latency = rng.uniform(50e-6, 900e-6, 300)
    jitter = rng.normal(0.0, 40e-6, 300)
    for value in latency:
        protocol.latency.append(float(value))
    for value in jitter:
        protocol.jitter.append(float(value))
    timing = LoopTiming()
    for k in range(5):
        timing.tick(0.001 * k)
    run = RunEnd(5000, True)
    run.began(10.0)
    counted = counters(OWN, protocol.counters)
    values = status_values(counted, 1.234, 0.001, run, protocol, timing, 12.5)
    assert values['sim_time_s'] == '1.234' and values['end_step'] == 5000
    assert values['finished'] == 0 and values['wall_time_s'] == '2.500000'
    for name, samples in (('latency', latency), ('jitter', np.abs(jitter))):
        for pct in (50, 99):
            assert values[f'{name}_p{pct}_us'] == f'{np.percentile(samples, pct) * 1e6:.1f}'
    assert {k: values[k] for k in timing.fields()} == timing.fields()
    run.finish(14.0, 5.0, counted)
    values = status_values(counted, 5.0, 0.001, run, protocol, timing, 99.0)
    assert values['finished'] == 1 and values['wall_time_s'] == '4.000000'


def test_the_message_is_the_divergence_else_the_watchdog_else_empty() -> None:
    run = RunEnd(None, True)
    assert status_message(run, zero_torque=False) == ''
    assert status_message(run, zero_torque=True) == 'watchdog: zero torque'
    run.diverge(0.25, 'nan', [0.0])
    assert status_message(run, zero_torque=True) == 'diverged at t = 0.250 s'


def test_the_status_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_sim.status; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
