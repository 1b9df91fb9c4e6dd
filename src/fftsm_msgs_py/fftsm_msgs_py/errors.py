"""The one error type of the interface package."""

from __future__ import annotations


class InterfaceError(ValueError):
    """A message, name or value that does not follow the interface contract."""
