"""A recorded lockstep run is lossless whatever the load: CPU hogs beside the stack, and a
recorder slower than the stack (docs/recording.md). Without the recorder gate the slow
recorder loses messages, which shows that these tests can fail."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bag_helpers import distinct_stamps
from hogs import cpu_hogs
from ros_helpers import record_lockstep_run

from fftsm_msgs_py.contract import BASE_ODOM, CLOCK, COMMANDS, INTROSPECTION, JOINT_STATES
from fftsm_msgs_py.contract import expand_private as private

pytestmark = pytest.mark.ros

PER_STEP = (JOINT_STATES, COMMANDS, CLOCK, *(private(name) for name in INTROSPECTION))


def _counts(bag: Path) -> dict[str, int]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return {name: info.msgcount for name, info in reader.topics.items()}


def _states(bag: Path) -> np.ndarray:
    """The positions of the bag's joint states, one row a stamp (a lockstep re-send repeats a
    state; the repeat must be the same state)."""
    from bag_helpers import joint_states_of, once_per_stamp

    return once_per_stamp(joint_states_of(bag))[1]




def _missing(bag: Path, steps: int) -> dict[str, int]:
    counts = _counts(bag)
    for topic in (JOINT_STATES, CLOCK):
        counts[topic] = distinct_stamps(bag, topic)
    want = {topic: steps + 1 for topic in PER_STEP}
    want[BASE_ODOM] = steps // 10 + 1
    return {t: n - counts.get(t, 0) for t, n in want.items() if counts.get(t, 0) < n}


def test_two_cpu_hogs_beside_a_recorded_lockstep_run_cost_no_message(tmp_path: Path) -> None:
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 1.0
    with cpu_hogs(2):
        bag, log = record_lockstep_run(tmp_path, duration, timeout=120.0)
    steps = round(duration / 1e-3)
    assert not _missing(bag, steps), (_missing(bag, steps), log)
    headless = run_headless(load_scenario('paper_case1').with_duration(duration))
    assert np.abs(_states(bag) - headless.series['q']).max() <= 1e-9


def test_a_recorder_slower_than_the_stack_holds_it_back_and_loses_nothing(
        tmp_path: Path) -> None:
    duration = 0.5
    steps = round(duration / 1e-3)
    # 1 ms per message: 14 messages a step take the recorder 14 ms, about 20 times the stack's
    # step on a quiet machine and 4 times its slowest seen (3.2 ms under CI's load, when a
    # 2 ms recorder (150 us a message) kept up and the gate never had to hold the stack).
    slow = ('--inject-delay-us', '1000')
    bag, log = record_lockstep_run(tmp_path / 'gated', duration, recorder_args=slow,
                                   timeout=120.0)
    assert not _missing(bag, steps), (_missing(bag, steps), log)
    sim_log = (tmp_path / 'gated' / 'sim.log').read_text(encoding='utf-8')
    assert 'recorder_holds 0,' not in sim_log, sim_log  # it did have to wait
    # ... and so did the controller, without the simulator giving up a step meanwhile: the
    # run is the headless one (a missed step once moved a retune's effect in test_report).
    assert 'missed_commands 0,' in sim_log, sim_log
    ctl_log = (tmp_path / 'gated' / 'controller.log').read_text(encoding='utf-8')
    assert 'no command for this step' not in sim_log and 'Traceback' not in ctl_log
    # The same without the gate (window 0 on both nodes): at the end of the run the recorder
    # is still thousands of messages behind; what it has not taken when it stops is lost.
    ungated = ('-p', 'recorder_window:=0')
    bag, log = record_lockstep_run(tmp_path / 'ungated', duration, recorder_args=slow,
                                   node_args=ungated, timeout=120.0)
    lost = _missing(bag, steps)
    assert lost and sum(lost.values()) > 100, (lost, log)


def test_a_simulator_that_sees_the_recorders_reader_before_its_status_waits_for_it(
        tmp_path: Path) -> None:
    # Discovery matches endpoints one by one: a loaded simulator had matched the recorder's
    # /joint_states reader, not yet its status writer, and started ungated (arm7_gripper's
    # recorded run then lost 5 states). Here the slow recorder above publishes no status until
    # 4 s after its /joint_states reader matched the simulator's writer: longer than the
    # simulator takes to start and to run ungated (it then ends thousands of messages ahead,
    # as the ungated run above), shorter than the 10 s it waits at most for a recorder.
    duration = 0.5
    steps = round(duration / 1e-3)
    late = ('--inject-delay-us', '1000', '--inject-status-delay', '4')
    bag, log = record_lockstep_run(tmp_path, duration, recorder_args=late, timeout=120.0)
    assert not _missing(bag, steps), (_missing(bag, steps), log)
    sim_log = (tmp_path / 'sim.log').read_text(encoding='utf-8')
    assert 'recorder_holds 0,' not in sim_log, sim_log  # gated
    assert 'starting anyway' not in sim_log, sim_log  # (the recorder was waited for)
