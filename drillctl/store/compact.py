"""``drillctl db compact``: a study's runs parts and their time series rewritten into a few
large files, atomically, losing no row if killed at any moment.

A sweep writes one part per batch as the batches finish: a million-run campaign leaves a few
hundred parts, and every reader pays a footer per part.  Compaction rewrites the parts of a
study that are smaller than :data:`FILE_ROWS` rows, in their write order, into files of at
most that many rows, each made of whole row groups of :data:`ROW_GROUP_ROWS` rows (the last
group of a file shorter): a reader that prunes or splits by row group (pyarrow.dataset,
DuckDB, polars) gets groups of one size.  A part's rows never straddle two files, so that
each file commits whole parts.  The rows and their values are the same, in the same order;
a part of an older format version is rewritten in this drillctl's (as ``drillctl db
upgrade`` does); parts in the layout before format version 1 are left for a sweep to
supersede (:mod:`drillctl.store.heal`).

The commit record
-----------------
A batch is committed by its runs part (:mod:`drillctl.store.db`); a compacted file is a
batch of batches, committed the same way.  For each output file, under the study's lock:

1. a new part id, taking the write time of the first part it replaces, so parts keep their
   order (:func:`compacted_part_id`);
2. the time series of the parts it replaces (those that kept any) are written as the
   timeseries part of that id: temporary name, fsync, rename.  Without its runs part it is
   an orphan: readers skip it and the next writer deletes it;
3. the runs part of that id, whose footer lists the part ids it replaces (``replaces``,
   :mod:`drillctl.store.parts`), is written the same way.  Its rename is the commit: from
   then on every reader of drillctl reads it and skips the parts it lists (which hold the
   same rows);
4. the replaced parts are deleted, runs parts first (the commit records), then their time
   series.

Killed before step 3, nothing a reader reads has changed (a temporary file or an orphan is
left, which the next writer removes); after it, the replaced parts that are left are
skipped by every reader of drillctl and deleted by the next ``drillctl sweep``, ``db
compact`` or ``db upgrade`` of the study (:meth:`~drillctl.store.db.RunDatabase.
open_for_writing`) or ``db check --repair``.  Readers that list files themselves (pandas,
DuckDB, polars over the glob) see the rows of such leftovers twice until then, as they see
an interrupted batch's time series until its cleanup.
"""

from __future__ import annotations

import os
import secrets
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa
import pyarrow.parquet as pq

from drillctl.errors import StoreError

from .formats import FileFormat, as_current, current_schema, readable_format, stamp
from .parquet import (
    PARQUET,
    PART_PREFIX,
    PARTITION_KEY,
    UnreadableFile,
    atomic_write,
    decode_dictionaries,
    fsync_dir,
    open_parquet,
    write_options,
)
from .parts import COUNTED, REPLACES_KEY, Part, counts_metadata, sum_counts, table_counts

if TYPE_CHECKING:  # pragma: no cover
    from .db import Cleanup, RunDatabase

__all__ = ["FILE_ROWS", "ROW_GROUP_ROWS", "Compacted", "compact_database", "compact_study",
           "compacted_part_id"]

#: Rows of a runs row group in a compacted file (about 50 MB of values at a hundred columns:
#: the memory a reader of every column needs per group).
ROW_GROUP_ROWS = 65_536
#: Most rows of a compacted runs file (16 row groups); parts this large are not compacted.
FILE_ROWS = 16 * ROW_GROUP_ROWS
#: Rows of a timeseries row group in a compacted file (about 30 MB at fifteen signals).
TS_ROW_GROUP_ROWS = 262_144


def compacted_part_id(first: str) -> str:
    """A new part id with the write time of ``first`` (the first part replaced), this
    process's pid and a random tail: it sorts where ``first`` did, before the parts
    written after it."""
    return f"{first.split('-', 1)[0]}-{os.getpid()}-{secrets.token_hex(4)}"


@dataclass(frozen=True)
class CompactedFile:
    """One file written: its path, the part ids it replaced, its rows and row groups, and
    its timeseries part (None: none of its batches kept time series)."""

    path: Path
    replaced: tuple[str, ...]
    rows: int
    row_groups: int
    timeseries: Path | None = None


@dataclass(frozen=True)
class Compacted:
    """What :func:`compact_study` did to one study.

    Attributes
    ----------
    study_id : str
    parts_before, parts_after : int
        Live runs parts before and after.
    files : tuple of CompactedFile
    left : int
        Runs parts in the layout before format version 1, left as they are.
    cleaned : int
        Leftovers of interrupted writes removed first.
    seconds : float
    skipped : str
        Why the study was not compacted ("" when it was).
    notes : tuple of str
        Parts found damaged on the way (moved to quarantine; their group not written).
    """

    study_id: str
    parts_before: int = 0
    parts_after: int = 0
    files: tuple[CompactedFile, ...] = ()
    left: int = 0
    cleaned: int = 0
    seconds: float = 0.0
    skipped: str = ""
    notes: tuple[str, ...] = ()

    @property
    def done(self) -> bool:
        return not self.skipped and not self.notes

    def summary(self) -> str:
        """One line, e.g. ``campaign: 265 runs parts compacted into 1 file (1,000,000 runs,
        16 row groups) in 8.1 s``."""
        if self.skipped:
            return f"{self.study_id}: not compacted: {self.skipped}"
        if not self.files:
            head = (f"{self.study_id}: nothing to compact ({self.parts_before} runs "
                    f"part{'s' if self.parts_before != 1 else ''})")
        else:
            n = len(self.files)
            replaced = sum(len(f.replaced) for f in self.files)
            rows = sum(f.rows for f in self.files)
            groups = sum(f.row_groups for f in self.files)
            head = (f"{self.study_id}: {replaced} runs parts compacted into {n} "
                    f"file{'s' if n != 1 else ''} ({rows:,} runs, {groups} row groups) in "
                    f"{self.seconds:.1f} s; {self.parts_after} runs "
                    f"part{'s' if self.parts_after != 1 else ''} now")
        if self.cleaned:
            head += f"; {self.cleaned} leftover file(s) of an interrupted write removed"
        if self.left:
            head += (f"; {self.left} runs part(s) in the layout before format version 1 "
                     "left (the next `drillctl sweep` of the study supersedes them)")
        for note in self.notes:
            head += f"; {note}"
        return head


@dataclass(frozen=True)
class _Input:
    """A part to compact: its footer and format."""

    part: Part
    fmt: FileFormat


def _groups(inputs: list[_Input], file_rows: int, full: set[str]) -> list[list[_Input]]:
    """Consecutive parts smaller than ``file_rows`` (not in ``full``) gathered into groups
    of at most ``file_rows`` rows, whole parts each; groups of one part in this layout gain
    nothing and are dropped."""
    groups: list[list[_Input]] = []
    current: list[_Input] = []
    rows = 0
    for inp in inputs:
        if inp.part.id in full or inp.fmt.old_layout:
            groups.append(current)
            current, rows = [], 0
            continue
        if current and rows + inp.part.rows > file_rows:
            groups.append(current)
            current, rows = [], 0
        current.append(inp)
        rows += inp.part.rows
    groups.append(current)
    return [g for g in groups if len(g) > 1 or (len(g) == 1 and g[0].fmt.older())]


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` with exactly the columns of ``schema``, in its order and types (a column
    it lacks as nulls)."""
    arrays = []
    index = {n: i for i, n in enumerate(table.column_names)}  # by name is a linear search
    for f in schema:
        if f.name in index:
            col = table.column(index[f.name])
            arrays.append(col if col.type == f.type else col.cast(f.type))
        else:
            arrays.append(pa.nulls(table.num_rows, f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def _union(schemas: list[pa.Schema]) -> pa.Schema:
    """Every column of some schemas, in first-seen order, each with its first type and unit
    (string and large_string, or int and float, unified as Arrow promotes them)."""
    fields: dict[str, pa.Field] = {}
    for s in schemas:
        for f in s:
            known = fields.get(f.name)
            if known is None:
                fields[f.name] = f
            elif known.type != f.type:
                typ = pa.unify_schemas([pa.schema([known.remove_metadata()]),
                                        pa.schema([f.remove_metadata()])],
                                       promote_options="permissive").field(0).type
                fields[f.name] = known.with_type(typ)
    return pa.schema([f for n, f in fields.items() if n != PARTITION_KEY])


def _row_groups(path: Path, metadata: pq.FileMetaData | None, dataset: str,
                fmt: FileFormat) -> Iterator[pa.Table]:
    """A file's row groups in this drillctl's layout (without ``study_id``)."""
    pf = open_parquet(path, metadata)
    for g in range(pf.metadata.num_row_groups):
        try:
            table = decode_dictionaries(pf.read_row_group(g))
        except FileNotFoundError:
            raise
        except (OSError, pa.ArrowException) as exc:
            raise UnreadableFile(path, str(exc)) from exc
        if fmt.older():
            table = as_current(table, fmt.version, dataset)
        if PARTITION_KEY in table.column_names:
            table = table.drop_columns([PARTITION_KEY])
        yield table


def _write(path: Path, schema: pa.Schema, tables: Iterator[pa.Table], group_rows: int
           ) -> tuple[int, int]:
    """Stream ``tables`` into one Parquet file at ``path`` (atomically: temporary name,
    fsync, rename) in row groups of ``group_rows`` rows; returns (rows, row groups)."""
    written = {"rows": 0, "groups": 0}

    def flush(writer: pq.ParquetWriter, table: pa.Table) -> None:
        writer.write_table(table, row_group_size=group_rows)
        written["rows"] += table.num_rows
        written["groups"] += 1

    def write(fh) -> None:
        with pq.ParquetWriter(fh, schema, **write_options(schema.empty_table())) as writer:
            pending: list[pa.Table] = []
            held = 0
            for table in tables:
                pending.append(_conform(table, schema))
                held += table.num_rows
                while held >= group_rows:
                    whole = pa.concat_tables(pending)
                    flush(writer, whole.slice(0, group_rows))
                    pending, held = [whole.slice(group_rows)], held - group_rows
            if held:
                flush(writer, pa.concat_tables(pending))

    atomic_write(path, write)
    return written["rows"], written["groups"]


def compact_study(db: RunDatabase, study_id: str, cleanup: Cleanup | None = None, *,
                  file_rows: int = FILE_ROWS, row_group_rows: int = ROW_GROUP_ROWS,
                  after_commit: Callable[[Path], None] | None = None) -> Compacted:
    """Compact one study (module docstring); the caller holds the study's lock and has
    called ``open_for_writing`` (whose ``cleanup`` it passes, to be counted).

    Parameters
    ----------
    db : RunDatabase
    study_id : str
    cleanup : Cleanup, optional
    file_rows : int
        Most rows of a compacted file.
    row_group_rows : int
        Rows of its row groups (at most ``file_rows``).
    after_commit : callable, optional
        Called with each compacted runs part once it is committed, before the parts it
        replaces are deleted.

    Raises
    ------
    NewerFormat
        A part of a newer drillctl (nothing is written).
    StoreError
        A bad ``file_rows``, or a write that fails (disk full: nothing partial is kept).
    """
    for what, n in (("rows per file", file_rows), ("rows per row group", row_group_rows)):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise StoreError(f"expected a number of {what} >= 1; got {n!r}")
    t0 = time.perf_counter()
    group_rows = min(row_group_rows, file_rows)
    sid = db.require_study(study_id)
    parts = db.runs_parts(sid).live
    inputs = [_Input(p, readable_format(p.path, p.schema, "runs")) for p in parts]
    full = {p.id for p in parts if p.rows >= file_rows}
    runs_dir, ts_dir = db.partition("runs", sid), db.partition("timeseries", sid)
    files: list[CompactedFile] = []
    notes: list[str] = []
    for group in _groups(inputs, file_rows, full):
        try:
            files.append(_compact_group(db, sid, group, runs_dir, ts_dir, group_rows,
                                        after_commit))
        except UnreadableFile as exc:  # a damaged part: moved aside, its group left
            db.quarantine(exc.path, exc.reason)
            notes.append(f"{exc.path.name} is unreadable ({exc.reason}): moved to "
                         "quarantine, its group not compacted (the next `drillctl sweep` "
                         "recomputes its runs)")
    left = sum(1 for i in inputs if i.fmt.old_layout)
    cleaned = 0 if cleanup is None else (len(cleanup.temp_files) + len(cleanup.orphan_parts)
                                         + len(cleanup.replaced_parts))
    return Compacted(sid, len(parts), len(db.runs_parts(sid).live), tuple(files), left,
                     cleaned, time.perf_counter() - t0, notes=tuple(notes))


def _ts_inputs(group: list[_Input], ts_dir: Path) -> list[tuple[Path, FileFormat, pa.Schema]]:
    """The timeseries parts of a group's batches (those that kept any)."""
    out = []
    for inp in group:
        path = ts_dir / inp.part.path.name
        if not path.is_file():
            continue
        try:
            file_schema = open_parquet(path).schema_arrow
            fmt = readable_format(path, file_schema, "timeseries")
        except FileNotFoundError:
            continue
        out.append((path, fmt, current_schema(path, "timeseries", file_schema=file_schema)[0]))
    return out


def _counts(db: RunDatabase, inp: _Input) -> dict[str, dict[str, int]]:
    if inp.part.counts is not None:
        return {k: dict(v) for k, v in inp.part.counts.items()}
    table = db.read_part(inp.part.path, "runs", list(COUNTED))
    if table is None:
        raise UnreadableFile(inp.part.path, "moved to quarantine while compacting")
    return table_counts(table)


def _compact_group(db: RunDatabase, sid: str, group: list[_Input], runs_dir: Path,
                   ts_dir: Path, group_rows: int,
                   after_commit: Callable[[Path], None] | None) -> CompactedFile:
    """Write one compacted batch and delete what it replaces (the commit protocol of the
    module docstring)."""
    import json

    new_id = compacted_part_id(group[0].part.id)
    name = f"{PART_PREFIX}{new_id}{PARQUET}"
    replaced = tuple(inp.part.id for inp in group)
    ts_inputs = _ts_inputs(group, ts_dir)
    ts_path = None
    if ts_inputs:
        ts_schema = _union([s for _, _, s in ts_inputs])
        ts_path = ts_dir / name

        def ts_tables() -> Iterator[pa.Table]:
            for path, fmt, _ in ts_inputs:
                yield from _row_groups(path, None, "timeseries", fmt)

        _write(ts_path, stamp(ts_schema.empty_table()).schema, ts_tables(),
               TS_ROW_GROUP_ROWS)
    try:
        schema = _union([current_schema(i.part.path, "runs", file_schema=i.part.schema)[0]
                         for i in group])
        meta = {**counts_metadata(sum_counts(_counts(db, i) for i in group)),
                REPLACES_KEY: json.dumps(list(replaced)).encode("utf-8")}
        schema = stamp(schema.empty_table().replace_schema_metadata(meta)).schema

        def runs_tables() -> Iterator[pa.Table]:
            for inp in group:
                yield from _row_groups(inp.part.path, inp.part.metadata, "runs", inp.fmt)

        rows, n_groups = _write(runs_dir / name, schema, runs_tables(), group_rows)
    except BaseException:
        if ts_path is not None:  # not committed: its time series go too
            ts_path.unlink(missing_ok=True)
        raise
    if after_commit is not None:
        after_commit(runs_dir / name)
    for inp in group:  # the commit records first: a kill leaves replaced parts or orphans
        inp.part.path.unlink(missing_ok=True)
    fsync_dir(runs_dir)
    for path, _, _ in ts_inputs:
        path.unlink(missing_ok=True)
    if ts_inputs:
        fsync_dir(ts_dir)
    return CompactedFile(runs_dir / name, replaced, rows, n_groups, ts_path)


def compact_database(db: RunDatabase, study_ids: list[str] | None = None, *,
                     file_rows: int = FILE_ROWS) -> list[Compacted]:
    """Compact some studies (default: every study) of a database, each under its lock; a
    study another process is writing is skipped and said so.

    Raises
    ------
    NewerFormat
        A study holds a part of a newer drillctl (the studies before it are compacted).
    StoreError
        An unknown study id, a bad ``file_rows``.
    """
    return db.rewrite_studies(
        study_ids, lambda sid, cleanup: compact_study(db, sid, cleanup, file_rows=file_rows),
        lambda sid, exc: Compacted(sid, skipped=f"{exc}; compact it once its sweep is done"))
