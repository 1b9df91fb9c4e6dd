"""The tests' own reading of lockstep bags: a re-sent state counts once, only if it repeats
the state bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from bag_helpers import once_per_stamp


def test_a_repeat_counts_once_and_the_rows_come_in_stamp_order() -> None:
    states = [(0, [0.1, 0.2], [0.0, 0.0]), (0, [0.1, 0.2], [0.0, 0.0]),
              (2_000_000, [0.3, 0.4], [1.0, 1.0]), (1_000_000, [0.2, 0.3], [0.5, 0.5])]
    stamps, q, repeats = once_per_stamp(states)
    assert stamps.tolist() == [0, 1_000_000, 2_000_000] and repeats == 1
    assert q.tolist() == [[0.1, 0.2], [0.2, 0.3], [0.3, 0.4]]


@pytest.mark.parametrize('other', [([0.1, np.nextafter(0.2, 1.0)], [0.0, 0.0]),  # one ulp
                                   ([0.1, 0.2], [0.0, 1.0])])
def test_a_different_state_under_a_stamp_seen_already_fails(other: tuple[list[float], ...]
                                                            ) -> None:
    with pytest.raises(AssertionError):
        once_per_stamp([(0, [0.1, 0.2], [0.0, 0.0]), (0, *other)])


def test_a_disagreement_of_the_two_readers_says_where() -> None:
    from bag_helpers import _readers_differ

    a = [('/x', 1, b'ab', {'v': 1}), ('/x', 2, b'cd', {'v': 2})]
    assert _readers_differ(a, a[:1]) == (
        "2 messages read by rosbags, 1 by mcap; only rosbags: [('/x', 2, 2)]; only mcap: []")
    b = [a[0], ('/x', 2, b'cd', {'v': 3})]
    assert _readers_differ(a, b) == "decoded differently: /x at 2: {'v': 2} != {'v': 3}"
