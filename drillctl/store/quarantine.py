"""Quarantine: unreadable files of the run database are moved aside, never deleted.

A part that cannot be read (bad footer, truncated, wrong schema, a failing page checksum)
would otherwise stop every reader of the database.  The readers of
:class:`~drillctl.store.db.RunDatabase` move it instead to ``<db>/quarantine/``, under the
same relative path (``quarantine/runs/study_id=<id>/part-<part>.parquet``), with a
``.reason.txt`` beside it, and warn (:class:`QuarantineWarning`, naming the file).  A batch
is stored as two parts with one part id (time series, then the runs part that commits it),
so both go together: the batch's runs are then simply not stored, and the next ``drillctl
sweep`` of the study recomputes them.  A damaged study record or stability table is
rewritten by the next sweep.

Moving is safe without the study lock: every visible file was renamed into place whole, so
an unreadable one is damaged, not in the middle of being written.  Nothing is deleted: a
file quarantined by mistake (a transient I/O error) can be moved back by hand.
"""

from __future__ import annotations

import datetime as dt
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

from drillctl.errors import QuarantineWarning

from .parquet import PARQUET, PART_PREFIX, fsync_dir

__all__ = ["QUARANTINE_DIR", "QuarantineWarning", "Quarantined", "batch_files", "quarantine",
           "quarantined_files"]

#: Directory of the database (beside ``runs/``) that holds the quarantined files.
QUARANTINE_DIR = "quarantine"
_REASON_SUFFIX = ".reason.txt"
#: The datasets whose parts come in batches (same part id in both).
_BATCH_DATASETS = ("runs", "timeseries")


@dataclass(frozen=True)
class Quarantined:
    """One file moved to quarantine: where it was, where it is, and why."""

    source: Path
    target: Path
    reason: str


def batch_files(root: Path, path: Path) -> list[Path]:
    """The files of the batch ``path`` belongs to (its runs and timeseries parts), or just
    ``path`` for a file that is not a part."""
    name = path.name
    if not (name.startswith(PART_PREFIX) and name.endswith(PARQUET)):
        return [path]
    partition = path.parent.name
    return [root / ds / partition / name for ds in _BATCH_DATASETS]


def quarantine(root: Path, path: Path, reason: str, *, damaged: bool = True
               ) -> list[Quarantined]:
    """Move ``path`` (and the other part of its batch) to ``<root>/quarantine/`` and warn.

    Parameters
    ----------
    root : Path
        The database directory.
    path : Path
        The unreadable file, inside ``root``.
    reason : str
        Why it cannot be read (written beside it and into the warning).
    damaged : bool
        False for a readable part moved aside on purpose (an older drillctl's,
        :mod:`drillctl.store.heal`): the caller says so, no warning per file.

    Returns
    -------
    list of Quarantined
        The files moved (none when another reader moved them first).
    """
    moved: list[Quarantined] = []
    for src in batch_files(root, path):
        try:
            rel = src.relative_to(root)
        except ValueError:
            rel = Path(src.name)
        target = root / QUARANTINE_DIR / rel
        why = reason if src == path else (
            f"its batch's part {path} is {'unreadable' if damaged else 'moved aside'}: "
            f"{reason}")
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            if target.exists():  # quarantined before under the same name: keep both
                stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S%f")
                target = target.with_name(f"{target.name}.{stamp}")
            os.replace(src, target)
        except FileNotFoundError:
            continue  # another reader moved it first, or the batch had no such part
        except OSError as exc:
            warnings.warn(f"{src} is unreadable ({reason}) and could not be moved to "
                          f"quarantine: {exc}", QuarantineWarning, stacklevel=3)
            continue
        target.with_name(target.name + _REASON_SUFFIX).write_text(
            f"{dt.datetime.now(dt.UTC).isoformat(timespec='seconds')} {src}: {why}\n",
            encoding="utf-8")
        fsync_dir(src.parent)
        fsync_dir(target.parent)
        moved.append(Quarantined(src, target, why))
    for q in moved if damaged else ():
        warnings.warn(f"moved unreadable {q.source} to {q.target} ({q.reason}); "
                      "the next `drillctl sweep` of the study recomputes its runs",
                      QuarantineWarning, stacklevel=3)
    return moved


def quarantined_files(root: Path) -> list[Path]:
    """Files in the database's quarantine (without their reason notes)."""
    base = root / QUARANTINE_DIR
    if not base.is_dir():
        return []
    return sorted(p for p in base.rglob("*")
                  if p.is_file() and not p.name.endswith(_REASON_SUFFIX))
