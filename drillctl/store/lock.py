"""The write lock of a study: ``flock(2)`` on ``<database>/locks/<study_id>.lock``.

One writer per study and database at a time (:meth:`drillctl.store.RunDatabase.lock` takes
it through :func:`study_lock`); readers take no lock, every file of the database appears
atomically.  While the lock is held its file holds one JSON line naming the holder (pid,
host, start time, database), emptied on release, so that a writer that finds the study
locked can say who holds it.  The kernel releases an ``flock`` when its holder dies, also on
``kill -9``, so a crashed writer never leaves a stale lock.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

from drillctl.errors import LockedError, StoreError

__all__ = ["lock_path", "study_lock"]


def lock_path(root: Path, study_id: str) -> Path:
    """The lock file of a study: ``<root>/locks/<study_id>.lock``."""
    return root / "locks" / f"{study_id}.lock"


@contextlib.contextmanager
def study_lock(root: Path, study_id: str, wait: float = 0) -> Iterator[None]:
    """Hold the ``flock`` of one study of the database at ``root``.

    Parameters
    ----------
    root : Path
        The database directory; ``locks/`` is created in it if missing.
    study_id : str
        A valid study id (checked by the caller).
    wait : float
        Seconds to wait for another holder to release the lock; 0 fails at once.

    Raises
    ------
    LockedError
        If another holder has it after ``wait`` seconds; the message names the study, the
        database and the holder's pid, host and start time.
    StoreError
        If the lock file cannot be created or locked.
    """
    path = lock_path(root, study_id)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise StoreError(f"cannot create the lock file {path}: {exc}") from exc
    try:
        deadline = time.monotonic() + max(float(wait), 0.0)
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise LockedError(_locked_message(root, study_id, path, wait)) from None
                time.sleep(min(0.05, remaining))
            except OSError as exc:
                raise StoreError(f"cannot lock {path}: {exc}") from exc
        holder = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "since": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "database": str(root),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode("utf-8"), 0)
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _locked_message(root: Path, study_id: str, path: Path, wait: float) -> str:
    try:
        holder = json.loads(path.read_text("utf-8"))
        who = (
            f"held by pid {holder.get('pid')} on host {holder.get('host')} "
            f"since {holder.get('since')}"
        )
    except (OSError, ValueError, AttributeError):
        who = "held by another process (holder details unavailable)"
    waited = f" after waiting {wait:g} s" if wait and wait > 0 else ""
    return (
        f"study {study_id!r} in database {root} is locked{waited}: {who} "
        f"(lock file {path}). Wait for that run to finish, or use another database (--db)."
    )
