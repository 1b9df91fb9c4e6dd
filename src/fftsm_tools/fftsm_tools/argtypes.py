"""argparse value types shared by the ``fftsm`` subcommands."""

from __future__ import annotations

import argparse
from collections.abc import Callable


def int_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse ``type`` accepting integers >= ``minimum``, naming the text it refuses."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from err
        if value < minimum:
            raise argparse.ArgumentTypeError(f'{text!r} must be >= {minimum}')
        return value

    return parse
