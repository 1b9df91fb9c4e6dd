"""The places of the repository the tests read, wherever a test file sits under test/."""

from __future__ import annotations

from pathlib import Path

#: test/: the helpers, the data and the two trees of tests (unit/, features/).
TESTS = Path(__file__).resolve().parent
#: The repository's root (src/, config/, docs/, scripts/).
ROOT = TESTS.parent
#: test/data: the reference series and the test robots.
DATA = TESTS / 'data'
