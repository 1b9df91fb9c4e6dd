"""A ROS domain id no other fftsm process on this machine holds, for as long as this process
lives (docs/testing.md, "A domain of its own").

Two test processes, or a test and a run, that share a domain see each other's nodes: a
lifecycle client then talks to the other stack's ``/controller_node``, and a recorder records
both. A domain id from the process id (``1 + pid % 100``) collides once a few processes run at
once. Here each process takes an exclusive ``flock`` on one file per domain, in a folder of
this user's, trying the ids from a pid-dependent start; the lock goes with the process (even
killed), so a crashed run never leaves a domain taken.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO

#: The domain ids handed out: 1-101, those whose Fast DDS ports (7400 + 250 d + ...) stay
#: below Linux's ephemeral range (domain 0, the default, is left to everyone else).
DOMAINS = range(1, 102)

#: This process's locks, by lock file: a lease is one id in one folder, so an id held in the
#: user's folder does not hide the same id in another (a test's own folder).
_held: dict[Path, IO[bytes]] = {}


def lease_folder() -> Path:
    """Where the lock files are: one folder per user, in the temporary directory."""
    return Path(tempfile.gettempdir()) / f'fftsm-domains-{os.getuid()}'


def lease_domain_id(folder: Path | None = None, start: int | None = None) -> int:
    """A domain id of :data:`DOMAINS` that no other process holds, held until this process
    ends (or :func:`release`).

    Raises:
        RuntimeError: every id is held.
    """
    folder = lease_folder() if folder is None else folder
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    ids = list(DOMAINS)
    first = (os.getpid() if start is None else start) % len(ids)
    for domain in ids[first:] + ids[:first]:
        lock = _lock_file(folder, domain)
        if lock in _held:
            continue
        handle = lock.open('ab')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        _held[lock] = handle
        return domain
    raise RuntimeError(f'every ROS domain id {DOMAINS.start}-{DOMAINS.stop - 1} is held by '
                       f'another fftsm process (lock files in {folder})')


def held(folder: Path | None = None) -> list[int]:
    """The domain ids this process holds in ``folder`` (default :func:`lease_folder`), sorted."""
    folder = lease_folder() if folder is None else folder
    return sorted(domain for domain in DOMAINS if _lock_file(folder, domain) in _held)


def release(domain: int, folder: Path | None = None) -> None:
    """Give back a domain id this process holds in ``folder`` (default :func:`lease_folder`)."""
    handle = _held.pop(_lock_file(lease_folder() if folder is None else folder, domain), None)
    if handle is not None:
        handle.close()


def _lock_file(folder: Path, domain: int) -> Path:
    return folder.absolute() / f'{domain}.lock'
