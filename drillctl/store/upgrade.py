"""``drillctl db upgrade``: rewrite a study's files of an older format version in this
drillctl's, without simulating.

Every file of an older version (:mod:`drillctl.schema`, "Format versions") already reads as
this drillctl's layout (:func:`drillctl.store.formats.read_current`); upgrading writes that
reading back, so that readers other than drillctl (pandas, pyarrow.dataset, DuckDB, polars
over the whole ``runs/`` root) meet one layout in every part.  Per study, under its write
lock:

1. what interrupted writers left is removed (temporary files, timeseries parts without
   their runs part: :meth:`~drillctl.store.db.RunDatabase.open_for_writing`), so an upgrade
   killed half way leaves nothing behind once the next one (or a sweep) runs;
2. every file is classified from its footer; a file of a *newer* drillctl stops the study
   before anything is written (:class:`~drillctl.store.formats.NewerFormat`);
3. each batch's timeseries part, then its runs part, then the stability table are rewritten
   in place (temporary file, fsync, rename: :func:`~drillctl.store.parquet.atomic_write_table`),
   each with the same rows and today's columns;
4. the study record is rewritten last with its ``format_version``: a record of this
   drillctl's version says that every file of the study is of it.

A reader meets every file whole, either in its old version or in the new one, both of which
it reads the same way, so nothing is ever half upgraded for it; killed at any moment, an
upgrade loses nothing and the next ``drillctl db upgrade`` (or sweep of the study) finishes
it.  Runs parts in the layout before format version 1 cannot be rewritten without
simulating: they are left, and named (``drillctl db check --repair`` moves them to
quarantine, the next sweep recomputes their runs, :mod:`drillctl.store.heal`).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from . import formats
from .formats import FileFormat, NewerFormat, file_format, stamp
from .heal import StalePart, stale_parts
from .parquet import (
    PARTITION_KEY,
    UnreadableFile,
    atomic_write_table,
    open_parquet,
    part_files,
    part_id,
)
from .parts import add_counts

if TYPE_CHECKING:  # pragma: no cover
    from .db import Cleanup, RunDatabase

__all__ = ["Upgraded", "older_studies", "study_files", "upgrade_database", "upgrade_study"]


@dataclass(frozen=True)
class Upgraded:
    """What :func:`upgrade_study` did to one study.

    Attributes
    ----------
    study_id : str
    rewritten : tuple of (Path, int)
        Each file rewritten and the format version it had.
    left : tuple of StalePart
        Runs parts in the layout before format version 1, left as they are.
    cleaned : int
        Temporary files and orphan timeseries parts of interrupted writes removed.
    seconds : float
        Wall time of the rewrite.
    skipped : str
        Why the study was not upgraded ("" when it was: e.g. another process writes it).
    """

    study_id: str
    rewritten: tuple[tuple[Path, int], ...] = ()
    left: tuple[StalePart, ...] = ()
    cleaned: int = 0
    seconds: float = 0.0
    skipped: str = ""

    def __bool__(self) -> bool:
        return bool(self.rewritten)

    @property
    def done(self) -> bool:
        """Every file of the study is now of this drillctl's version."""
        return not self.left and not self.skipped

    def summary(self) -> str:
        """One line, e.g. ``v1-grid: 9 files upgraded from format version 1 to 2 in 0.04 s,
        no run recomputed``."""
        if self.skipped:
            return f"{self.study_id}: not upgraded: {self.skipped}"
        versions = sorted(Counter(v for _, v in self.rewritten))
        n = len(self.rewritten)
        head = (f"{self.study_id}: {n} file{'s' if n != 1 else ''} upgraded from format "
                f"version {', '.join(map(str, versions))} to {formats.CURRENT.version} in "
                f"{self.seconds:.2f} s, no run recomputed" if n else
                f"{self.study_id}: already in format version {formats.CURRENT.version}")
        if self.cleaned:
            head += (f"; {self.cleaned} leftover file(s) of an interrupted write removed")
        if self.left:
            head += (f"; {len(self.left)} runs part(s) in the layout before format version "
                     "1 left as they are (`drillctl db check --repair` moves them to "
                     "quarantine, the next `drillctl sweep` of the study recomputes their "
                     "runs)")
        return head


def study_files(db: RunDatabase, study_id: str) -> list[tuple[Path, str, FileFormat]]:
    """Every file of a study with its dataset and format, from the footers (runs and
    timeseries parts by batch, timeseries first; the stability table; the study record
    last); unreadable footers are left out (the readers quarantine those).

    Raises
    ------
    NewerFormat
        For the first file of a newer drillctl.
    """
    runs = {part_id(p): p for p in part_files(db.partition("runs", study_id))}
    ts = {part_id(p): p for p in part_files(db.partition("timeseries", study_id))}
    paths: list[tuple[Path, str]] = []
    for part in sorted(set(runs) | set(ts)):
        paths += [(d[part], name) for name, d in (("timeseries", ts), ("runs", runs))
                  if part in d]
    for dataset, path in (("stability", db.stability_path(study_id)),
                          ("studies", db.record_path(study_id))):
        if path.is_file():
            paths.append((path, dataset))
    out = []
    for path, dataset in paths:
        try:
            fmt = file_format(open_parquet(path).schema_arrow, dataset)
        except (UnreadableFile, FileNotFoundError, ValueError):
            continue
        if fmt.newer():
            raise NewerFormat(path, fmt.version)
        out.append((path, dataset, fmt))
    return out


def upgrade_study(db: RunDatabase, study_id: str, cleanup: Cleanup | None = None) -> Upgraded:
    """Rewrite the older files of one study in this drillctl's format (module docstring);
    the caller holds the study's lock and has called ``open_for_writing`` (whose
    ``cleanup`` it passes, to be counted).

    Raises
    ------
    NewerFormat
        The study holds a file of a newer drillctl (nothing is rewritten).
    """
    t0 = time.perf_counter()
    files = study_files(db, study_id)
    old_layout = {part_id(p) for p, dataset, fmt in files
                  if dataset == "runs" and fmt.old_layout}
    rewritten: list[tuple[Path, int]] = []
    for path, dataset, fmt in files:
        if not fmt.older() or (dataset in ("runs", "timeseries")
                               and part_id(path) in old_layout):
            continue
        if dataset == "studies":
            db.write_study(study_id, db.read_study(study_id))  # stamps format_version
        else:
            table = db.read_part(path, dataset)  # today's columns; damaged: quarantined
            if table is None:
                continue
            if PARTITION_KEY in table.column_names:
                table = table.drop_columns([PARTITION_KEY])
            if dataset == "runs":  # its footer counts, for `runs list`
                table = add_counts(table)
            atomic_write_table(stamp(table), path)
        rewritten.append((path, fmt.version))
    left = stale_parts(db.root, study_id, None) if old_layout else []
    cleaned = 0 if cleanup is None else (len(cleanup.temp_files) + len(cleanup.orphan_parts)
                                         + len(cleanup.replaced_parts))
    return Upgraded(study_id, tuple(rewritten), tuple(left), cleaned,
                    time.perf_counter() - t0)


def upgrade_database(db: RunDatabase, study_ids: list[str] | None = None) -> list[Upgraded]:
    """Upgrade some studies (default: every study) of a database, each under its lock.

    A study another process is writing is skipped and said so (its sweep upgrades it).

    Raises
    ------
    NewerFormat
        A study holds a file of a newer drillctl (the studies before it are upgraded).
    StoreError
        An unknown study id.
    """
    return db.rewrite_studies(
        study_ids, lambda sid, cleanup: upgrade_study(db, sid, cleanup),
        lambda sid, exc: Upgraded(sid, skipped=f"{exc}; its sweep upgrades it"))


def older_studies(db: RunDatabase, but: str | None = None) -> list[str]:
    """The studies (other than ``but``) whose record is of an older format version: their
    last sweep or upgrade was by an older drillctl (reads the records' footers only)."""
    out = []
    for sid in db.study_ids():
        path = db.record_path(sid)
        if sid == but or not path.is_file():
            continue
        try:
            if file_format(open_parquet(path).schema_arrow, "studies").older():
                out.append(sid)
        except (UnreadableFile, FileNotFoundError, ValueError):
            continue
    return out
