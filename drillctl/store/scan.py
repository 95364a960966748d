"""Reading the runs at scale: a condition, a projection, a sort and a limit pushed down to
the Parquet files, the rows streamed.

:class:`RunsScan` is what :meth:`~drillctl.store.reading.DatabaseReader.scan_runs` returns
(and :meth:`~drillctl.store.reading.DatabaseReader.read_runs` collects into a frame).  It
starts from the footers of the live runs parts (:mod:`drillctl.store.parts`: no row is
read to know the columns, their units and the number of rows), and then reads each part
row group by row group:

1. the columns the condition names (:mod:`drillctl.store.where`), as this drillctl's
   layout: a part of an older format version is read through the changes declared since
   (:func:`drillctl.store.formats.as_current`), the inputs of a derived column read in its
   place, so the condition sees what every reader sees;
2. the other columns asked for, of the matching rows only, and only in row groups that have
   one.

So memory is bounded by a row group, not by the study.  Without a sort the matching rows
come in stored order (parts in write order) and a limit stops the reading once it is
reached; with a sort (stable: ties keep their stored order; missing values last, as in
pandas) and a limit, the best rows are kept as the parts go by; a sort without a limit
holds the matching rows of the asked columns.

A run id stored twice (a part copied by hand: drillctl writes every run once, and ``drillctl
db check`` reports copies) is returned once, its first copy among the matching rows (the
copies of a run hold the same results).  :meth:`RunsScan.matched` counts the matching
rows; once a limit stopped the reading, it counts the rest from the condition's columns
alone (or the footers, without a condition), copies included.

A part deleted between the listing and its reading (by a compaction that committed
meanwhile, :mod:`drillctl.store.compact`) is skipped and said so (:attr:`RunsScan.vanished`).

A part that turns out to be damaged while it is read (a page failing its checksum) is moved
to quarantine with its batch, with a warning, and the scan goes on without it, as every
reader does, unless some of its rows were handed out already (a compacted part of several
row groups damaged past its first): rows handed out cannot be taken back, so the scan
raises :class:`DamagedPart`, a streaming caller says its output is incomplete, and a
collecting one (:meth:`~drillctl.store.reading.DatabaseReader.read_runs`) reads again
without the part.  A sorted scan hands nothing out before it has read every part, and
sorts again without a damaged one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from drillctl.errors import StoreError

from .formats import FileFormat, as_current, current_schema, file_columns, readable_format
from .parquet import (
    PARTITION_KEY,
    UnreadableFile,
    constant_strings,
    decode_dictionaries,
)
from .parts import Part
from .query import stored_as
from .where import Where

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["DamagedPart", "RunsScan", "Sort", "Source", "parse_sort"]

#: Name of the row index column used to find the matching rows of a row group.
_ROW = "__drillctl_row__"


@dataclass(frozen=True)
class Sort:
    """``--sort COLUMN[:desc]``: a column and its direction."""

    column: str
    descending: bool = False

    def __str__(self) -> str:
        return f"{self.column}:{'desc' if self.descending else 'asc'}"


def parse_sort(text: str) -> Sort:
    """``"delay_min"``, ``"delay_min:asc"`` or ``"delay_min:desc"``.

    Raises
    ------
    StoreError
        For another direction or an empty column.
    """
    column, _, direction = str(text).strip().rpartition(":") if ":" in str(text) else (
        str(text).strip(), "", "asc")
    column, direction = column.strip(), direction.strip().lower()
    if not column or direction not in ("asc", "desc"):
        raise StoreError(f"bad sort {text!r}: expected COLUMN or COLUMN:desc (or :asc)")
    return Sort(column, direction == "desc")


class DamagedPart(StoreError):
    """A part found damaged while it was read (moved to quarantine with its batch)."""

    def __init__(self, path: Path, reason: str):
        self.path = Path(path)
        super().__init__(f"cannot read {path}: {reason}; moved to quarantine (the next "
                         "`drillctl sweep` of the study recomputes its runs)")


@dataclass(frozen=True)
class Source:
    """One live runs part to read: its study, footer, format and the schema it reads with
    (this drillctl's layout, without ``study_id``)."""

    study_id: str
    part: Part
    fmt: FileFormat
    schema: pa.Schema


def _opened(src: Source) -> tuple[pq.ParquetFile, Source]:
    """``src``'s file opened for its pages, and the source as the file is now: a file
    rewritten since its footer was read (``db upgrade`` renames a new file into place,
    holding the same rows) is read with its own footer and format."""
    pf, part = src.part.open()
    if part is src.part:
        return pf, src
    try:
        fmt = readable_format(part.path, part.schema, "runs")
        schema = current_schema(part.path, "runs", file_schema=part.schema)[0]
    except BaseException:
        pf.close(force=True)
        raise
    return pf, Source(src.study_id, part, fmt, schema)


@dataclass
class _Progress:
    """Where a scan stands: rows matched so far, the row groups read, complete or not."""

    matched: int = 0
    next_source: int = 0
    next_group: int = 0
    complete: bool = False
    vanished: bool = False
    seen: set[str] = field(default_factory=set)


class RunsScan:
    """The runs of some studies, filtered, projected, sorted and limited as the Parquet files
    are read (module docstring).

    Parameters
    ----------
    quarantine : callable
        ``quarantine(path, reason)`` moves a part found damaged to quarantine (the
        database's :meth:`~drillctl.store.reading.DatabaseReader.quarantine`).
    sources : list of Source
        The live runs parts to read, in order.
    schema : pyarrow.Schema
        Every column of them (``study_id``, ``run_id`` first), each of one type.
    units : dict
    columns, where, sort, limit
        What to return (:meth:`~drillctl.store.reading.DatabaseReader.scan_runs`).

    Attributes
    ----------
    available : list of str
        Every column of the runs read (``study_id``, ``run_id``, then the rest in stored
        order).
    columns : list of str
        The columns returned.
    schema : pyarrow.Schema
        Of the returned tables.
    units : dict
        Column -> unit, for the returned columns.
    """

    def __init__(self, quarantine: Callable[[Path, str], object], sources: list[Source],
                 schema: pa.Schema,
                 units: dict[str, str], columns: list[str] | None = None,
                 where: Where | None = None, sort: Sort | None = None,
                 limit: int | None = None):
        self._quarantine = quarantine
        self._sources = sources
        self._all = schema
        self.available = list(schema.names)
        if columns is not None:
            columns = list(columns)
            unknown = [c for c in columns if c not in self.available]
            if unknown:
                raise StoreError(
                    f"unknown column(s) {', '.join(map(repr, unknown))}; available columns: "
                    + ", ".join(self.available))
        if sort is not None and sort.column not in self.available:
            hint = stored_as(sort.column)
            raise StoreError(f"bad sort {sort.column!r}: " + (
                f"{hint}; sort by the column" if hint else
                "unknown column; available columns: " + ", ".join(self.available)))
        if limit is not None and (isinstance(limit, bool) or int(limit) != limit or limit < 0):
            raise StoreError(f"bad limit {limit!r}: expected a number of rows >= 0")
        self.columns = list(dict.fromkeys(columns if columns is not None else self.available))
        self.where = where
        self.sort = sort
        self.limit = None if limit is None else int(limit)
        self.schema = pa.schema([schema.field(c) for c in self.columns])
        self._units = dict(units)
        self.units = {c: u for c, u in units.items() if c in self.columns}
        self._progress: _Progress | None = None

    def replace(self, **changes) -> RunsScan:
        """The same scan (its footers read once) with some of ``columns`` (None: all),
        ``where``, ``sort`` and ``limit`` changed."""
        args = {"columns": self.columns, "where": self.where, "sort": self.sort,
                "limit": self.limit, **changes}
        return RunsScan(self._quarantine, self._sources, self._all, self._units, **args)

    @property
    def stored_rows(self) -> int:
        """Rows of the live parts read (from their footers; a copied run counted twice)."""
        return sum(s.part.rows for s in self._sources)

    # ---------------------------------------------------------------- reading one part

    def _read(self, src: Source, pf, group: int, columns: list[str]) -> pa.Table:
        """Some columns of one row group, in this drillctl's layout and the scan's types."""
        names = src.part.schema.names
        wanted = [c for c in columns if c != PARTITION_KEY]
        from_file = (file_columns(names, wanted, src.fmt.version, "runs")
                     if not src.fmt.old_layout else [c for c in wanted if c in names])
        md = src.part.metadata.row_group(group)
        # threads decode columns in parallel: worth it for a large row group only
        threads = md.num_rows * len(from_file or names) > 1_000_000
        try:
            table = decode_dictionaries(pf.read_row_group(group, columns=from_file,
                                                          use_threads=threads))
        except FileNotFoundError:
            raise
        except (OSError, pa.ArrowException) as exc:
            raise UnreadableFile(src.part.path, str(exc)) from exc
        if not src.fmt.old_layout and src.fmt.older():
            table = as_current(table, src.fmt.version, "runs")
        arrays = []
        index = {n: i for i, n in enumerate(table.column_names)}  # by name is a linear search
        fields = [self._all.field(c) for c in columns]
        for name, f in zip(columns, fields, strict=True):
            typ = f.type
            if name == PARTITION_KEY:
                arrays.append(constant_strings(src.study_id, table.num_rows).cast(typ))
            elif name in index:
                col = table.column(index[name])
                arrays.append(col if col.type == typ else col.cast(typ))
            else:  # a column other parts have
                arrays.append(pa.nulls(table.num_rows, typ))
        return pa.Table.from_arrays(arrays, schema=pa.schema(fields))

    def _needed(self) -> list[str]:
        extra = [self.sort.column] if self.sort is not None else []
        return list(dict.fromkeys([*self.columns, *extra, "run_id"]))

    def _group(self, src: Source, pf, group: int, needed: list[str]) -> pa.Table | None:
        """The matching rows of one row group (``needed`` columns), or None."""
        if self.where is None:
            return self._read(src, pf, group, needed)
        cond = list(self.where.columns)
        first = self._read(src, pf, group, cond)
        import numpy as np

        first = first.append_column(_ROW, pa.array(np.arange(first.num_rows)))
        rows = first.filter(self.where.expression).column(_ROW)
        if not len(rows):
            return None
        rest = [c for c in needed if c not in cond]
        picked = first.take(rows)
        more = self._read(src, pf, group, rest).take(rows) if rest else None
        at_cond = {c: i for i, c in enumerate(cond)}  # columns by position: fast
        at_rest = {c: i for i, c in enumerate(rest)}
        return pa.Table.from_arrays(
            [picked.column(at_cond[c]) if c in at_cond else more.column(at_rest[c])
             for c in needed],
            schema=pa.schema([self._all.field(c) for c in needed]))

    def _once(self, table: pa.Table, progress: _Progress, first_source: bool) -> pa.Table:
        """``table`` without the run ids returned already (a run stored twice)."""
        if len(self._sources) == 1:  # a part holds every run once
            return table
        ids = table.column("run_id").to_pylist()
        seen = progress.seen
        if first_source:
            seen.update(ids)
            return table
        keep = [i for i, r in enumerate(ids) if r not in seen and not seen.add(r)]
        return table if len(keep) == len(ids) else table.take(pa.array(keep, pa.int64()))

    def _groups(self, progress: _Progress) -> Iterator[pa.Table]:
        """The matching rows, row group by row group, from where ``progress`` stands."""
        needed = self._needed()
        while progress.next_source < len(self._sources):
            k = progress.next_source
            src = self._sources[k]
            handed = False  # rows of this part handed out already
            pf = None
            try:
                pf, src = _opened(src)
                n_groups = pf.metadata.num_row_groups
                while progress.next_group < n_groups:
                    group = progress.next_group
                    table = self._group(src, pf, group, needed)
                    progress.next_group += 1
                    if table is not None and table.num_rows:
                        table = self._once(table, progress, k == 0)
                        progress.matched += table.num_rows
                        handed = True
                        yield table
            except FileNotFoundError:  # deleted by a compaction, or quarantined, meanwhile
                progress.vanished = True
            except UnreadableFile as exc:
                self._quarantine(exc.path, exc.reason)
                if handed:  # some of its rows are out: the rest cannot be left out quietly
                    raise DamagedPart(exc.path, exc.reason) from exc
                # none of its rows out: read on without it, as every reader does
            finally:
                if pf is not None:
                    pf.close(force=True)
            progress.next_source += 1
            progress.next_group = 0
        progress.complete = True

    # ---------------------------------------------------------------- the results

    def tables(self) -> Iterator[pa.Table]:
        """The rows, as tables of :attr:`schema` (one or more per row group read; none when
        nothing matches).  A scan may be read again (from the start)."""
        if self.sort is None:
            yield from self._in_order(self._start())
            return
        for _ in range(len(self._sources)):  # a damaged part met: sorted again without it
            try:
                tables = list(self._sorted(self._start()))
                break
            except DamagedPart:
                continue
        else:
            tables = list(self._sorted(self._start()))
        yield from tables

    def _start(self) -> _Progress:
        self._progress = _Progress()
        return self._progress

    def _in_order(self, progress: _Progress) -> Iterator[pa.Table]:
        left = self.limit
        if left == 0:
            return
        for table in self._groups(progress):
            if left is not None:
                table = table.slice(0, left)
                left -= table.num_rows
            yield table.select(self.columns)
            if left == 0:
                return

    def _sort_keys(self) -> list[tuple[str, str]]:
        return [(self.sort.column, "descending" if self.sort.descending else "ascending")]

    def _sorted(self, progress: _Progress) -> Iterator[pa.Table]:
        keys = self._sort_keys()
        kept: list[pa.Table] = []
        best: pa.Table | None = None
        for table in self._groups(progress):
            if self.limit is None:
                kept.append(table)
                continue
            best = table if best is None else pa.concat_tables([best, table])
            best = best.take(pc.sort_indices(best, sort_keys=keys)[: self.limit])
        if self.limit is not None:
            if best is not None and best.num_rows:
                yield best.select(self.columns)
            return
        if not kept:
            return
        whole = pa.concat_tables(kept)
        whole = whole.take(pc.sort_indices(whole, sort_keys=keys))
        step = 65_536
        for start in range(0, whole.num_rows, step):
            yield whole.slice(start, step).select(self.columns)

    @property
    def vanished(self) -> bool:
        """Whether a part listed when the scan began was gone when it came to be read: a
        compaction committed meanwhile (its rows are in the compacted part, which this
        scan did not list) or another reader quarantined it.  A collecting reader reads
        again (:meth:`~drillctl.store.reading.DatabaseReader.read_runs`); a streaming one
        says its output may lack rows."""
        return self._progress is not None and self._progress.vanished

    def matched(self) -> int:
        """Rows matching the condition (all of them, not only those a limit lets through).

        After :meth:`tables` ran to its end this is the number of rows it went through;
        after a limit stopped it, the rest is counted from the condition's columns (the
        footers without a condition).  Before :meth:`tables`, everything is counted so.
        """
        progress = self._progress or _Progress()
        if progress.complete:
            return progress.matched
        count = progress.matched
        pending: list[pa.Table] = []  # filtered together: one evaluation per million rows
        for k in range(progress.next_source, len(self._sources)):
            src = self._sources[k]
            first = progress.next_group if k == progress.next_source else 0
            md = src.part.metadata
            if self.where is None:
                count += sum(md.row_group(g).num_rows for g in range(first, md.num_row_groups))
                continue
            try:
                pf, src = _opened(src)
                try:
                    tables = [self._read(src, pf, g, list(self.where.columns))
                              for g in range(first, pf.metadata.num_row_groups)]
                finally:
                    pf.close(force=True)
                pending += tables
                if sum(t.num_rows for t in pending) >= 1_000_000 or k == len(self._sources) - 1:
                    count += pa.concat_tables(pending).filter(self.where.expression).num_rows
                    pending = []
            except FileNotFoundError:
                progress.vanished = True
                continue
            except UnreadableFile as exc:  # counted without it, as it is read without it
                self._quarantine(exc.path, exc.reason)
        if pending:
            count += pa.concat_tables(pending).filter(self.where.expression).num_rows
        return count

    def to_table(self) -> pa.Table:
        """Every row at once (what :meth:`tables` streams)."""
        tables = list(self.tables())
        if not tables:
            return self.schema.empty_table()
        return pa.concat_tables(tables)

    def to_pandas(self) -> pd.DataFrame:
        """:meth:`to_table` as a frame; ``df.attrs["units"]`` maps columns to units."""
        table = self.to_table()
        df = table.replace_schema_metadata(None).to_pandas()
        df.attrs["units"] = dict(self.units)
        return df
