"""The runs parts of a study as their footers say: rows, counts per status and controller,
and the parts a compacted part replaces.

A runs part is the commit record of its batch (:mod:`drillctl.store.db`).  Its footer (the
Parquet file metadata, read without touching a row) carries, besides the schema and the
format version:

``value_counts``
    JSON ``{"status": {"ok": 3990, "failed": 10}, "controller": {"qbpi": 4000}}``: how
    many rows hold each value of the :data:`COUNTED` columns (written by every writer of
    this drillctl: a sweep's workers, ``db compact``, ``db upgrade``).  ``drillctl runs
    list`` adds them up instead of reading rows; a part without them (an older drillctl's)
    has those two columns read instead.
``replaces``
    JSON list of part ids: the parts a compacted part holds the rows of
    (:mod:`drillctl.store.compact`).  The compacted part commits them all at once when it
    is renamed into place; from then on the parts it lists are *replaced*: every reader of
    this module skips them, and the next writer of the study (or ``drillctl db check
    --repair``) deletes them with their timeseries parts.  Until then, readers that list
    files themselves (pandas, DuckDB, polars over the glob) see their rows twice: a kill
    between the commit and the deletion leaves them so until the next writer.

:func:`read_parts` reads the footers of a partition's runs parts and tells the live ones
from the replaced ones; :func:`counts_metadata` makes the footer entry of a table's counts.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .parquet import UnreadableFile, part_files, part_id

__all__ = ["COUNTED", "COUNTS_KEY", "REPLACES_KEY", "Part", "Parts", "add_counts",
           "counts_metadata", "read_footer", "read_parts", "sum_counts"]

#: Footer key of the value counts of :data:`COUNTED`.
COUNTS_KEY = b"value_counts"
#: Footer key of the part ids a compacted part replaces.
REPLACES_KEY = b"replaces"
#: The runs columns whose values a footer counts (what ``drillctl runs list`` shows).
COUNTED = ("status", "controller")

Counts = Mapping[str, Mapping[str, int]]


@dataclass(frozen=True)
class Part:
    """One runs part as its footer says.

    Attributes
    ----------
    path : Path
    rows : int
    metadata : pyarrow.parquet.FileMetaData
        The footer (to open the file again without parsing it again).
    counts : mapping or None
        Column -> value -> rows of :data:`COUNTED` (None: the footer does not say).
    replaces : tuple of str
        Part ids this (compacted) part replaces.
    identity : tuple of int
        The file's inode, size and modification time when the footer was read: a file
        rewritten meanwhile (``db upgrade`` renames a new file into place) is told apart
        by :meth:`open`, so the footer is never applied to another file's pages.
    """

    path: Path
    rows: int
    metadata: pq.FileMetaData
    counts: Counts | None = None
    replaces: tuple[str, ...] = ()
    identity: tuple[int, ...] = ()

    @property
    def id(self) -> str:
        return part_id(self.path)

    @cached_property
    def schema(self) -> pa.Schema:
        """The Arrow schema as stored (with the file's key-value metadata)."""
        return self.metadata.schema.to_arrow_schema()

    def open(self) -> tuple[pq.ParquetFile, Part]:
        """The file opened for reading its pages (checksums verified), with this footer if
        it is still the file this footer was read from, else with its own (the part as
        it is now, returned beside it).  The caller closes it (``close(force=True)``).

        Raises
        ------
        UnreadableFile
            A footer that does not read.
        FileNotFoundError
            The file was moved away meanwhile.
        """
        fh = _open(self.path)
        try:
            ident = _identity(fh)
            part = self if ident == self.identity else _footer(self.path, fh, ident)
            try:
                pf = pq.ParquetFile(fh, metadata=part.metadata,
                                    page_checksum_verification=True)
            except (OSError, pa.ArrowException) as exc:
                raise UnreadableFile(self.path, str(exc)) from exc
        except BaseException:
            fh.close()
            raise
        return pf, part


@dataclass(frozen=True)
class Parts:
    """The runs parts of a partition: ``live`` (in write order), ``replaced`` (leftovers of
    a compaction, to delete) and ``unreadable`` (a footer that does not read: path,
    reason)."""

    live: tuple[Part, ...] = ()
    replaced: tuple[Part, ...] = ()
    unreadable: tuple[tuple[Path, str], ...] = ()

    @property
    def rows(self) -> int:
        return sum(p.rows for p in self.live)


def _json(meta: Mapping[bytes, bytes], key: bytes):
    raw = meta.get(key)
    if raw is None:
        return None
    try:
        return json.loads(raw)
    except ValueError:
        return None


def _open(path: Path) -> pa.NativeFile:
    try:
        return pa.OSFile(str(path))
    except FileNotFoundError:
        raise
    except (OSError, pa.ArrowException) as exc:
        raise UnreadableFile(path, str(exc)) from exc


def _identity(fh: pa.NativeFile) -> tuple[int, ...]:
    st = os.fstat(fh.fileno())
    return (st.st_ino, st.st_size, st.st_mtime_ns)


def read_footer(path: Path) -> Part:
    """The footer of one runs part.

    Raises
    ------
    UnreadableFile
        A footer that does not read (truncated, not Parquet).
    FileNotFoundError
        The file was moved away meanwhile.
    """
    with _open(path) as fh:
        return _footer(Path(path), fh, _identity(fh))


def _footer(path: Path, fh: pa.NativeFile, identity: tuple[int, ...]) -> Part:
    try:
        md = pq.read_metadata(fh)
    except (OSError, pa.ArrowException) as exc:
        raise UnreadableFile(path, str(exc)) from exc
    meta = md.metadata or {}
    counts = _json(meta, COUNTS_KEY)
    replaces = _json(meta, REPLACES_KEY)
    ok_counts = isinstance(counts, dict) and all(
        isinstance(v, dict) and all(isinstance(n, int) for n in v.values())
        for v in counts.values())
    return Part(Path(path), md.num_rows, md, counts if ok_counts else None,
                tuple(str(r) for r in replaces) if isinstance(replaces, list) else (),
                identity)


def read_parts(directory: Path) -> Parts:
    """The runs parts of one partition directory, from their footers (module docstring).

    A part that vanishes between the listing and its footer (deleted by a compaction that
    committed meanwhile, or quarantined by another reader) makes the directory be listed
    again, so the compacted part that holds its rows is found."""
    for _ in range(_RELIST):
        found, bad, vanished = _footers(directory)
        if not vanished:
            break
    gone = {r for p in found for r in p.replaces}
    return Parts(tuple(p for p in found if p.id not in gone),
                 tuple(p for p in found if p.id in gone), tuple(bad))


#: Listings of a partition tried while its parts keep vanishing (each a commit of
#: another process between a listing and a footer).
_RELIST = 8


def _footers(directory: Path) -> tuple[list[Part], list[tuple[Path, str]], bool]:
    found: list[Part] = []
    bad: list[tuple[Path, str]] = []
    vanished = False
    for path in part_files(directory):
        try:
            found.append(read_footer(path))
        except FileNotFoundError:
            vanished = True
        except UnreadableFile as exc:
            bad.append((path, exc.reason))
    return found, bad, vanished


def sum_counts(counts: Iterable[Counts]) -> dict[str, dict[str, int]]:
    """Counts added up column by column."""
    out: dict[str, Counter] = {}
    for c in counts:
        for col, values in c.items():
            out.setdefault(col, Counter()).update(values)
    return {col: dict(sorted(v.items())) for col, v in out.items()}


def table_counts(table: pa.Table) -> dict[str, dict[str, int]]:
    """Value counts of the :data:`COUNTED` columns a table has (nulls not counted)."""
    out: dict[str, dict[str, int]] = {}
    for col in COUNTED:
        if col not in table.column_names:
            continue
        vc = table.column(col).value_counts()
        out[col] = {str(v): int(n) for v, n in zip(vc.field("values").to_pylist(),
                                                  vc.field("counts").to_pylist(), strict=True)
                    if v is not None}
    return out


def counts_metadata(counts: Counts) -> dict[bytes, bytes]:
    """The footer entry of some counts."""
    return {COUNTS_KEY: json.dumps(counts, sort_keys=True).encode("utf-8")}


def add_counts(table: pa.Table) -> pa.Table:
    """A runs table with its :data:`COUNTED` value counts in its schema metadata (the
    Parquet writer puts them into the footer)."""
    meta = dict(table.schema.metadata or {})
    meta.update(counts_metadata(table_counts(table)))
    return table.replace_schema_metadata(meta)
