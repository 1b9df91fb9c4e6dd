"""Matplotlib for the fftsm tools: always the non-interactive Agg backend (headless, files)."""

from __future__ import annotations

from types import ModuleType


def pyplot() -> ModuleType:
    """Select the Agg backend and return ``matplotlib.pyplot``.

    Call it inside a command's ``func`` (never at import time) so that ``fftsm --help`` does not
    load matplotlib, and so that no display is needed.
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt
