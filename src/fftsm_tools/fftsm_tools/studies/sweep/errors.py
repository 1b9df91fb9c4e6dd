"""The one error type of the studies (docs/sweeps.md): a spec, a factor or a run that cannot be
used, the message naming the key path and the offending value.
"""

from __future__ import annotations

from fftsm_tools.errors import ToolsError


class SweepError(ToolsError):
    """A study spec that cannot run: the message names the key path and the offending value."""
