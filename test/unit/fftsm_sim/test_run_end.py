"""How a simulation run ends (RunEnd), driven at fixed times and step indices (no ROS).

The node asks ``due`` before each step and tells ``finish`` or ``diverge`` what happened; the test
checks the step the run ends at, the lines logged, the exit code and the wall time reported.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from fftsm_sim.run_end import RunEnd, end_step


@pytest.mark.parametrize(('duration', 'dt', 'steps'), [
    (5.0, 0.001, 5000), (0.0104, 0.001, 10), (0.0116, 0.001, 12), (2.0, 0.0025, 800),
    (0.0, 0.001, None), (-1.0, 0.001, None)])
def test_the_end_step_is_the_duration_in_whole_steps_and_none_for_an_unbounded_run(
        duration: float, dt: float, steps: int | None) -> None:
    assert end_step(duration, dt) == steps


def test_no_step_is_taken_from_the_end_steps_state_and_an_unbounded_run_never_ends() -> None:
    run = RunEnd(end_step=3, exit_at_end=True)
    assert [run.due(k) for k in range(6)] == [False, False, False, True, True, True]
    assert not any(RunEnd(None, True).due(k) for k in (0, 1, 10**9))


def test_the_duration_reached_says_the_counters_and_exits_0() -> None:
    run = RunEnd(end_step=5000, exit_at_end=True)
    run.began(100.0)
    assert run.wall_time(101.5) == 1.5 and not run.finished
    line, code = run.finish(103.25, 5.0, {'steps': 5000, 'missed_commands': 0})
    assert line == 'duration reached at t = 5.000 s: steps 5000, missed_commands 0'
    assert code == 0 and run.exit_code == 0 and run.finished
    assert run.wall_time(200.0) == 3.25  # (until the end, once reached)
    assert run.failure == ''


def test_without_exit_at_end_the_node_goes_on_and_a_later_divergence_exits_1() -> None:
    run = RunEnd(end_step=10, exit_at_end=False)
    run.began(0.0)
    line, code = run.finish(1.0, 0.01, {})
    assert line == 'duration reached at t = 0.010 s: ' and code is None
    line, code = run.diverge(0.0123, 'joint state position[2] is not finite', [1.0, -2.5])
    assert code == 1 and run.failure == 'diverged at t = 0.012 s'
    assert line == ('the simulation diverged: the plant state at t = 0.012 s is not finite '
                    '(joint state position[2] is not finite) after the torque [1.0, -2.5] N*m; '
                    'stopping')


def test_the_first_exit_code_decided_is_the_nodes() -> None:
    run = RunEnd(end_step=10, exit_at_end=True)
    assert run.finish(1.0, 0.01, {})[1] == 0
    assert run.diverge(0.02, 'nan', [0.0])[1] is None  # (already decided: 0)
    assert run.finish(2.0, 0.01, {})[1] is None and run.exit_code == 0
    diverged = RunEnd(end_step=None, exit_at_end=True)
    assert diverged.diverge(0.5, 'nan', [0.0])[1] == 1
    assert diverged.finish(1.0, 1.0, {})[1] is None and diverged.exit_code == 1


def test_the_wall_time_runs_from_the_start_to_the_latest_end_after_a_reset() -> None:
    run = RunEnd(end_step=10, exit_at_end=False)
    assert run.wall_time(5.0) is None and not run.finished  # (not started)
    run.began(10.0)
    assert run.wall_time(12.0) == 2.0
    run.finish(13.0, 0.01, {})
    run.finish(17.0, 0.01, {})  # (~/reset ran it again to its end)
    assert run.stepping_wall == [10.0, 13.0, 17.0] and run.wall_time(30.0) == 7.0


def test_the_run_end_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_sim.run_end; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'


def test_the_node_exits_only_once_its_last_status_is_acknowledged_or_the_wait_is_over() -> None:
    """The simulator node's exit (``SimNode._exit``): the status that says how the run ended
    is waited for, acknowledged by its reliable readers (at most FINAL_STATUS_WAIT_S), before
    the node is done; a run that goes on (no exit code) does not wait."""
    from types import SimpleNamespace

    from rclpy.task import Future

    from fftsm_sim.sim_node import FINAL_STATUS_WAIT_S, SimNode

    waits: list[tuple[float, bool]] = []
    node = SimpleNamespace(done=Future())
    node._diag_pub = SimpleNamespace(wait_for_all_acked=lambda timeout: waits.append(
        (timeout.nanoseconds / 1e9, node.done.done())) or True)
    SimNode._exit(node, None)  # type: ignore[arg-type]
    assert waits == [] and not node.done.done()
    SimNode._exit(node, 0)  # type: ignore[arg-type]
    assert waits == [(FINAL_STATUS_WAIT_S, False)] and node.done.result() == 0
    assert 0 < FINAL_STATUS_WAIT_S <= 5.0
