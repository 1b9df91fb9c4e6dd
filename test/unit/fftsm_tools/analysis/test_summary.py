"""``fftsm_tools.analysis.summary``: the line a run without a bag ends with, from the simulator's
diagnostics or its final log line, never a number it does not have."""

from __future__ import annotations

from pathlib import Path

from fftsm_tools.analysis.summary import unrecorded_summary

LOG = ('[INFO] [1.0] [sim_node]: consumers matched: stepping\n'
       '[INFO] [2.0] [sim_node]: duration reached at t = 5.000 s: steps 5000, '
       'missed_commands {missed}, rejected_commands 0, watchdog_trips 0\n')


def test_the_missed_steps_come_from_the_final_diagnostics_else_the_final_log_line(
        tmp_path: Path) -> None:
    log = tmp_path / 'sim.log'
    log.write_text(LOG.format(missed=17), encoding='utf-8')
    final = {'missed_commands': '4', 'finished': '1', 'sim_time_s': '5.0'}
    assert unrecorded_summary(final, log).endswith('; missed steps 4')
    during = {'missed_commands': '2', 'finished': '0', 'sim_time_s': '3.25'}
    assert unrecorded_summary(during, log).endswith('; missed steps 17')
    assert unrecorded_summary(None, log).endswith('; missed steps 17')


def test_without_a_final_count_the_missed_steps_are_unknown_and_say_how_many_at_least(
        tmp_path: Path) -> None:
    log = tmp_path / 'sim.log'
    log.write_text('[INFO] [1.0] [sim_node]: consumers matched: stepping\n', encoding='utf-8')
    during = {'missed_commands': '2', 'finished': '0', 'sim_time_s': '3.25'}
    line = unrecorded_summary(during, log)
    assert line.endswith('; missed steps unknown (at least 2, at sim t = 3.25 s)')
    assert unrecorded_summary(None, tmp_path / 'no.log').endswith('; missed steps unknown')
    for text in (line, unrecorded_summary(None, None)):
        assert text.startswith('settling time not computable, peak torque not computable')
        assert 'None' not in text
