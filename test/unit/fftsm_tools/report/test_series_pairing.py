"""The report pairs each recorded command with the state it answered (report.series._answers).

The oracle is a lockstep exchange played out here, which knows which command answered which
state: the simulator re-sends some states, the controller answers some re-sends once more (the
same values, bit for bit) and publishes the reference stamped with the state after each
command, other publishers' commands the simulator rejects come in between, and the recording
may stop before the last answer. The pairing read back from the bag's arrays must be that one,
with the reference recorded and (where the order alone can tell) without it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fftsm_tools.report.reading import Collected, States
from fftsm_tools.report.series import _answers, _unique_states

N = 3


def _collected(stamps: list[int], commands: list[list[float]],
               reference: list[int] | None = None) -> Collected:
    k = len(stamps)
    rows = np.asarray(stamps, dtype=float)[:, None] * np.ones(N)  # (a state's values: its time)
    states = States(stamp_ns=np.asarray(stamps, dtype=np.int64),
                    log_ns=np.arange(k, dtype=np.int64), q=rows, qdot=-rows,
                    effort=np.full((k, N), np.nan), has_effort=np.zeros(k, bool))
    data = np.array([c if len(c) == N else [np.nan] * N for c in commands]).reshape(-1, N)
    valid = np.array([len(c) == N for c in commands], dtype=bool)
    return Collected(joints=tuple(f'j{i}' for i in range(N)), states=states, counts={},
                     command_log_ns=np.arange(len(commands), dtype=np.int64), commands=data,
                     command_valid=valid,
                     reference_stamps=np.asarray(reference or [], dtype=np.int64))


def _lockstep(rng: np.random.Generator, k: int, *, repeated_answers: bool = False,
              rejected: bool = True) -> tuple[list[int], list[list[float]], list[int], list[int]]:
    """A recorded lockstep exchange: the states as recorded (re-sends included), the commands
    as recorded, for each distinct state the index of the command that answered it, and the
    reference's stamps as recorded."""
    answers = [list(rng.normal(size=N)) for _ in range(k)]
    if repeated_answers:  # (a saturated law gives the same answer to different states)
        for i in range(1, k, 4):
            answers[i] = list(answers[i - 1])
    stamps: list[int] = []
    commands: list[list[float]] = []
    truth: list[int] = []
    reference: list[int] = []
    for i in range(k):
        stamps.append(i)
        if rejected and rng.random() < 0.1:
            commands.append([])  # (another publisher's command: not N values)
        resends = int(rng.integers(1, 4)) if rng.random() < 0.3 else 0
        stamps.extend([i] * resends)
        truth.append(len(commands))
        commands.append(answers[i])
        reference.append(i)
        for _ in range(resends):  # (the controller answered this re-send once more, or not)
            if rng.random() < 0.6:
                commands.append(list(answers[i]))
                reference.append(i)
    return stamps, commands, truth, reference


@pytest.mark.parametrize('seed', range(30))
def test_each_state_takes_its_own_answer_past_re_sends_repeats_and_rejected_commands(
        seed: int) -> None:
    rng = np.random.default_rng(seed)
    stamps, commands, truth, _ = _lockstep(rng, int(rng.integers(2, 60)))
    c = _collected(stamps, commands)  # (no reference: the order alone)
    assert _pairs(c) == truth


@pytest.mark.parametrize('seed', range(30))
def test_with_the_reference_a_saturated_answer_equal_to_the_last_is_no_repeat(
        seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    stamps, commands, truth, reference = _lockstep(rng, int(rng.integers(2, 60)),
                                                   repeated_answers=True, rejected=False)
    assert _pairs(_collected(stamps, commands, reference)) == truth
    # Stopped between the last command and its reference: every state keeps its answer but
    # the last, which keeps it only when that command was a repeat (tau's last row is then the
    # last command, as the applied torque's).
    got = _pairs(_collected(stamps, commands, reference[:-1]))
    last_is_repeat = truth[-1] < len(commands) - 1
    assert got == (truth if last_is_repeat else [*truth[:-1], -1])


@pytest.mark.parametrize('seed', range(10))
def test_a_bag_that_stopped_before_the_last_answer_still_pairs_every_other_state(
        seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    stamps, commands, truth, reference = _lockstep(rng, int(rng.integers(2, 40)),
                                                   rejected=False)
    cut = truth[-1]  # (the last answer, and anything after it, not recorded)
    want = [*truth[:-1], -1]
    assert _pairs(_collected(stamps, commands[:cut])) == want
    assert _pairs(_collected(stamps, commands[:cut], reference[:cut])) == want


def test_a_real_time_bag_pairs_only_with_one_command_a_state() -> None:
    stamps = list(range(6))
    rng = np.random.default_rng(7)
    one_each = [list(rng.normal(size=N)) for _ in stamps]
    assert _pairs(_collected(stamps, one_each)) == list(range(6))
    for commands in (one_each[:4], [*one_each, one_each[0]]):  # (missed steps; one too many)
        assert _pairs(_collected(stamps, commands)) is None


def test_more_commands_than_the_re_sends_explain_do_not_pair() -> None:
    rng = np.random.default_rng(3)
    stamps, commands, _, _ = _lockstep(rng, 20)
    commands.insert(5, list(rng.normal(size=N)))  # (an answer to no state of this bag)
    assert _pairs(_collected(stamps, commands)) is None


def _pairs(c: Collected) -> list[int] | None:
    answer = _answers(c, _unique_states(Path('test.mcap'), c))
    return None if answer is None else answer.tolist()


def test_in_real_time_the_reference_pairs_the_answered_states_and_leaves_the_missed_ones() -> None:
    rng = np.random.default_rng(11)
    k = 50
    missed = {3, 4, 17, 30}  # (the controller answered no command to these states)
    lost = 41  # (a state the recorder lost: its answer pairs with no row)
    stamps = [i for i in range(k) if i != lost]
    answered = [i for i in range(k) if i not in missed]
    commands = [list(rng.normal(size=N)) for _ in answered]
    got = _pairs(_collected(stamps, commands, answered))
    want = [answered.index(i) if i not in missed else -1 for i in stamps]
    assert got == want
    # Without the reference the order alone cannot tell which states were missed.
    assert _pairs(_collected(stamps, commands)) is None
