"""The time-reset and gap policy (StateTimes), driven at fixed times (no ROS).

As test_stepping drives the simulator's StepProtocol: every call gets the time the node would
have read (monotonic s for arrivals and the watchdog, state stamps for the law's steps), and the
test checks the decision against the rule written out another way.
"""

from __future__ import annotations

import itertools
import math
import subprocess
import sys

import pytest

from fftsm_controller.state_times import StateTimes, TimeStep


def test_the_watchdog_trips_once_per_silence_of_the_timeout_and_reports_its_length() -> None:
    times = StateTimes(0.5)
    assert times.silent(10.0) is None  # (nothing has arrived: nothing has stopped)
    arrivals = [0.0, 0.001, 0.002]
    for now in arrivals:
        assert times.arrived(now) is None
    checks = [0.3, 0.501, 0.503, 0.6, 1.0]
    silences = [times.silent(now) for now in checks]
    expected = [None if now - arrivals[-1] < 0.5 else now - arrivals[-1] for now in checks]
    assert silences == expected and silences[:2] == [None, None] and None not in silences[2:]
    assert times.watchdog.trips == 1  # one silence, however often it is checked
    # The state that ends it says how long it lasted; the next silence counts again.
    assert times.arrived(1.2) == 1.2 - arrivals[-1]
    assert times.silent(1.6) is None and times.silent(1.75) == pytest.approx(0.55)
    assert times.watchdog.trips == 2


def test_a_new_timeout_applies_to_the_running_silence() -> None:
    times = StateTimes(2.0)
    times.arrived(1.0)
    assert times.silent(1.8) is None
    times.timeout = 0.5
    assert times.watchdog.timeout == 0.5 and times.silent(1.8) == pytest.approx(0.8)


def _rule(t: float, last: float | None, after_silence: bool) -> bool:
    """docs/faults.md in words: a time back to 0 is a new run; after a silence, any earlier
    time is (a new or reset simulator); otherwise an earlier time is the core's to refuse."""
    if last is None or not t < last:
        return False
    return t == 0.0 or after_silence


@pytest.mark.parametrize(('t', 'last', 'after_silence'), list(itertools.product(
    (0.0, 0.5, 1.0, 2.0), (None, 0.0, 1.0), (False, True))))
def test_a_time_going_back_resets_when_it_is_0_or_follows_a_silence(
        t: float, last: float | None, after_silence: bool) -> None:
    times = StateTimes(0.1)
    times.arrived(0.0)
    if after_silence:
        assert times.silent(1.0) is not None
        assert times.arrived(1.5) is not None
    else:
        times.arrived(0.05)
    step = times.step(t, last)
    assert step == TimeStep(reset=_rule(t, last, after_silence), resumed=after_silence)


def test_the_silence_marks_only_the_first_state_used_after_it() -> None:
    times = StateTimes(0.1)
    times.arrived(0.0)
    times.silent(1.0)
    times.arrived(1.2)
    times.arrived(1.201)  # (a state the node did not use: unconfigured, inactive, held)
    assert times.step(0.5, 1.0) == TimeStep(reset=True, resumed=True)
    assert times.step(0.4, 0.5) == TimeStep(reset=False, resumed=False)  # (the core refuses)
    assert times.step(0.0, 0.5) == TimeStep(reset=True, resumed=False)


def test_without_a_timeout_the_watchdog_never_trips() -> None:
    times = StateTimes()
    assert times.timeout == math.inf
    times.arrived(0.0)
    assert times.silent(1e9) is None and times.watchdog.trips == 0


def test_the_state_times_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_controller.state_times; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
