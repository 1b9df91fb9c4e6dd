"""What a command leaves in its ``--out`` directory describes one invocation (docs/faults.md).

Every command that writes checks first that its ``--out`` can be written at all
(:func:`check_writable`), so that an impossible place is refused before any computation.
A command that writes a directory (``simulate``, ``reproduce``, ``compare``, ``fixed-time``,
``report``) first claims it: a new or empty directory, or one that the same command wrote
before, whose contents are then removed; a directory something else wrote is refused, so that
no old plot or foreign file sits beside new results. A command that succeeds seals its
directory with ``.fftsm-output.json`` (``complete: true``); one that fails leaves
``complete: false`` beside what it wrote, or no directory at all if it wrote nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

from fftsm_tools.errors import ToolsError

MARKER = '.fftsm-output.json'


def check_writable(out: Path | str) -> None:
    """Raise ToolsError (one line) unless ``out`` is a directory this process may write in, or
    a path it may create one at: its nearest existing ancestor is a writable directory.
    Nothing is created."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ToolsError(f'--out {str(out)!r} is a file, not a directory')
    ancestor = out
    while not ancestor.exists() and not ancestor.is_symlink() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ToolsError(f'cannot create --out {str(out)!r}: {str(ancestor)!r} is not a '
                         'directory')
    if not os.access(ancestor, os.W_OK | os.X_OK):
        verb = 'write in' if ancestor == out else 'create'
        raise ToolsError(f'cannot {verb} --out {str(out)!r}: {str(ancestor)!r} is not '
                         'writable')


def claim(out: Path, command: str) -> None:
    """Make ``out`` an empty directory for ``command``, or raise ToolsError saying why not."""
    check_writable(out)
    if out.is_dir():
        entries = sorted(out.iterdir())
        if entries:
            owner = _owner(out)
            if owner is None:
                raise ToolsError(f'--out {str(out)!r} is not empty and was not written by '
                                 f'fftsm {command} (it holds {entries[0].name!r}, ...): '
                                 'choose a new or empty directory')
            if owner != command:
                raise ToolsError(f'--out {str(out)!r} holds the output of fftsm {owner}: '
                                 'choose another directory')
            for entry in entries:
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
            _write(out, command, complete=False)  # ours while the command writes


def seal(out: Path, command: str) -> None:
    """Mark the output of ``command`` in ``out`` complete."""
    out.mkdir(parents=True, exist_ok=True)
    _write(out, command, complete=True)


def abandon(out: Path, command: str, existed: bool) -> None:
    """After a failed ``command``: an empty directory it made goes, anything it wrote is
    marked incomplete (a re-run of the same command may reuse the directory)."""
    if not out.is_dir():
        return
    if not existed and not any(out.iterdir()):
        out.rmdir()
    elif any(p.name != MARKER for p in out.iterdir()):
        _write(out, command, complete=False)


def _owner(out: Path) -> str | None:
    try:
        doc = json.loads((out / MARKER).read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return None
    command = doc.get('command') if isinstance(doc, dict) else None
    return command if isinstance(command, str) else None


def _write(out: Path, command: str, complete: bool) -> None:
    doc = {'command': command, 'argv': sys.argv[1:], 'complete': complete}
    (out / MARKER).write_text(json.dumps(doc, indent=2) + '\n', encoding='utf-8')
