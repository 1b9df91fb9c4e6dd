"""The recorder gate's watched topics do not hold back the others (fftsm_msgs_py.recorder_link).

A watched topic whose writer has no matched reader yet is not counted; every other topic is
counted from its first message, whether or not a watched one is still waiting, and its
publications never ask a watched topic's reader count. config/mutation/watchdogs.toml runs it.
"""

from __future__ import annotations

from fftsm_msgs_py.recorder_link import RecorderGate, TopicProgress

A, B = '/joint_states', '/clock'


def test_an_unwatched_topic_counts_while_a_watched_one_waits_for_its_reader() -> None:
    asked: list[str] = []

    def nobody() -> int:
        asked.append(A)
        return 0

    gate = RecorderGate((A, B), window=3)
    gate.watch(A, nobody)
    gate.on_status({A: TopicProgress(0, 1), B: TopicProgress(0, 1)}, 0.0)
    for _ in range(2):
        gate.published(B)
    assert asked == []  # B's messages never ask A's reader count
    gate.published(A)
    assert asked == [A]
    assert gate.lag() == {A: 0, B: 2}
