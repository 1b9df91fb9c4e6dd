"""The one error type of the tools package."""

from __future__ import annotations


class ToolsError(ValueError):
    """A bad argument, path or environment for one of the fftsm tools."""
