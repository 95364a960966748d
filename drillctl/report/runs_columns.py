"""The runs table of one study, read column by column: what a report of a million runs holds.

A report's tables and figures are aggregates over a few columns of the runs table (the
metrics, the sampled keys, controller and status), never the whole 118-column table at
once.  :class:`StudyRuns` reads the study's runs parts once for the run ids (to find runs
stored twice, and the rows of each part), then each column the first time a section asks
for it, projected (``columns=`` of :meth:`~drillctl.store.reading.DatabaseReader.read_part`,
so a part of an older format reads as this drillctl's layout), and keeps it: memory is
8 bytes per run for each numeric column asked for (8 MB per column at 10^6 runs), a string
column of few values (status, controller) about 10 bytes per run (pandas' Arrow-backed
strings), and the run ids are not kept: those of the rows a section asks for are read from
the parts that hold them.

The rows are those of :meth:`~drillctl.store.reading.DatabaseReader.read_runs`: every
committed part in write order, a run id stored twice kept at its first write, in that
order, labelled 0 .. n-1; each column has the dtype ``read_runs`` gives it.  A design key
is served under its dotted key in the study's unit (:func:`~drillctl.report.definition.
with_design_columns`).

:meth:`StudyRuns.write_csv` writes the whole table (design keys included) to
``metrics.csv`` one part at a time (polars' CSV writer; a float is written as the shortest
text that reads back to the same double).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

from ..errors import StoreError
from ..schema import RUNS
from ..store.db import RunDatabase
from ..store.parquet import PARTITION_KEY, combine, part_files

__all__ = ["StudyRuns"]


class StudyRuns:
    """One study's runs table, column by column (see the module docstring).

    Parameters
    ----------
    db : RunDatabase
    study_id : str
        A study that exists (the caller checked).

    Attributes
    ----------
    n : int
        Runs (a run id stored twice counted once).
    units : dict
        Column -> unit (design keys: the study's unit, once :meth:`set_design` was called).
    """

    def __init__(self, db: RunDatabase, study_id: str):
        self.db = db
        self.study_id = study_id
        self._parts = part_files(Path(db.root) / "runs" / f"{PARTITION_KEY}={study_id}")
        ids, sizes, parts = [], [], []
        for path in self._parts:
            t = db.read_part(path, "runs", ["run_id"])
            if t is not None:  # unreadable: quarantined (read_runs skips it too)
                parts.append(path)
                sizes.append(t.num_rows)
                ids.append(t.column("run_id"))
        self._parts, self._sizes = parts, np.asarray(sizes, dtype=np.int64)
        run_ids = (pa.chunked_array([c for i in ids for c in i.chunks], type=pa.large_string())
                   if ids else pa.chunked_array([], type=pa.large_string()))
        self._keep: np.ndarray | None = None
        if len(run_ids) and pc.count_distinct(run_ids).as_py() < len(run_ids):
            self._keep = ~pd.Series(run_ids.to_numpy(zero_copy_only=False)).duplicated(
                keep="first").to_numpy()
        self._id_dtype = ids[0].to_pandas().dtype if ids else object  # as read_runs
        del run_ids, ids  # read again for the rows asked for (run_ids)
        #: the position of each run among the stored rows (all parts in order)
        self._stored_at = (np.arange(int(self._sizes.sum())) if self._keep is None
                           else np.flatnonzero(self._keep))
        self.n = len(self._stored_at)
        self.index = pd.RangeIndex(self.n)
        self.units = dict(db.column_units(study_id, "runs"))
        self.stored = [PARTITION_KEY, *(c.name for c in RUNS)]
        self._design: dict[str, tuple[str, float]] = {}
        self._cache: dict[str, pd.Series] = {}

    # ------------------------------------------------------------------ columns

    def set_design(self, parameters) -> None:
        """Serve each design parameter (``key``, ``unit``, ``stored``) under its dotted key
        in the study's unit, as :func:`~drillctl.report.definition.with_design_columns`."""
        from ..schema import column
        from ..units import unit_factor

        for p in parameters:
            if p.stored not in self.stored or p.key in self.stored or p.key in self._design:
                continue
            # applied to a float column only, as with_design_columns does
            self._design[p.key] = (p.stored, unit_factor(column(p.stored).unit, p.unit))
            self.units[p.key] = p.unit

    @property
    def columns(self) -> list[str]:
        """Every column, in the order of ``read_runs`` with the design keys after
        ``sample_index``."""
        cols = list(self.stored)
        at = cols.index("sample_index") + 1 if "sample_index" in cols else min(4, len(cols))
        return cols[:at] + list(self._design) + cols[at:]

    def has(self, column: str) -> bool:
        return column in self._design or column in self.stored

    def prefetch(self, columns: Sequence[str]) -> None:
        """Read ``columns`` (those present) in one pass over the parts: each pass opens
        every part, so the columns a report will ask for are best read together."""
        self._load([self._design[c][0] if c in self._design else c for c in columns])

    def _load(self, columns: Sequence[str]) -> None:
        """Read the stored columns among ``columns`` not yet kept, in one pass over the
        parts."""
        wanted = [c for c in dict.fromkeys(columns) if c not in self._cache
                  and c != "run_id" and c in self.stored]
        if not wanted:
            return
        fills = {c: _Fill(c, self.n) for c in wanted}
        start = at = 0
        for path, size in zip(self._parts, self._sizes, strict=True):
            t = self.db.read_part(path, "runs", wanted)
            if t is None or t.num_rows != size:
                raise StoreError(f"study {self.study_id!r} changed while its report was read "
                                 f"({path.name}); run the report again")
            keep = None if self._keep is None else pa.array(self._keep[start:start + size])
            start += size
            kept = size if keep is None else int(self._keep[start - size:start].sum())
            for c in wanted:  # part by part: no more than one part's Arrow data at once
                values = t.column(c) if c in t.column_names else None
                fills[c].add(at, kept, values if keep is None or values is None
                             else values.filter(keep))
            at += kept
        for c in wanted:
            self._cache[c] = fills.pop(c).series(self.index)

    def run_ids(self, rows: np.ndarray | None) -> pd.Series:
        """The run ids of the row labels ``rows`` (all when None), read from the parts
        that hold them (a million ids are 70 MB of Arrow strings: not kept)."""
        index = self.index if rows is None else pd.Index(np.asarray(rows, dtype=np.int64))
        rows = np.arange(self.n) if rows is None else np.asarray(rows, dtype=np.int64)
        at = self._stored_at[rows]
        bounds = np.r_[0, np.cumsum(self._sizes)]
        part = np.searchsorted(bounds, at, side="right") - 1
        out = np.empty(len(rows), dtype=object)
        for p in np.unique(part):
            sel = np.flatnonzero(part == p)
            t = self.db.read_part(self._parts[p], "runs", ["run_id"])
            if t is None or t.num_rows != self._sizes[p]:
                raise StoreError(f"study {self.study_id!r} changed while its report was read "
                                 f"({self._parts[p].name}); run the report again")
            ids = t.column("run_id").take(pa.array(at[sel] - bounds[p]))
            out[sel] = ids.to_numpy(zero_copy_only=False)
        return pd.Series(pd.array(out, dtype=self._id_dtype), index=index, name="run_id")

    def column(self, name: str) -> pd.Series:
        """One column over every run (kept after the first read)."""
        if name == "run_id":
            return self.run_ids(None)
        if name in self._design:
            if name not in self._cache:
                src, factor = self._design[name]
                self._load([src])
                v = self._cache[src]
                scaled = factor != 1.0 and pd.api.types.is_float_dtype(v)
                self._cache[name] = (v * factor if scaled else v).rename(name)
            return self._cache[name]
        self._load([name])
        return self._cache[name]

    def frame(self, columns: Sequence[str] | None = None, rows: np.ndarray | None = None
              ) -> pd.DataFrame:
        """The runs' ``columns`` (those present, in that order; all when None), of the row
        labels ``rows`` (all when None); ``attrs["units"]`` holds their units."""
        cols = self.columns if columns is None else [c for c in dict.fromkeys(columns)
                                                     if self.has(c)]
        self._load([self._design[c][0] if c in self._design else c for c in cols])
        if rows is not None and len(rows) == self.n and (
                np.asarray(rows) == np.arange(self.n)).all():
            rows = None  # every run: the kept columns themselves (copy-on-write)
        data = {}
        for c in cols:
            if c == "run_id":  # not kept: read for those rows from their parts
                data[c] = self.run_ids(rows)
                continue
            v = self.column(c)
            data[c] = v if rows is None else v.iloc[np.asarray(rows, dtype=np.int64)]
        index = self.index if rows is None else pd.Index(np.asarray(rows, dtype=np.int64))
        out = pd.DataFrame(data, index=index, columns=cols, copy=False) if data else \
            pd.DataFrame(index=index)
        out.attrs["units"] = {c: u for c, u in self.units.items() if c in out.columns}
        return out

    def _write_batch(self, pl, f, batch: list[pa.Table], cols: list[str]) -> None:
        batch = [t for t in batch if t.num_rows]
        if batch:
            _batch_frame(pl, combine(batch), cols, self._design).write_csv(
                f, include_header=False, null_value="")

    def forget(self, columns: Sequence[str] | None = None) -> None:
        """Let go of the kept ``columns`` (all when None); they are read again if asked
        for."""
        for c in list(self._cache) if columns is None else columns:
            self._cache.pop(c, None)

    def has_timeseries(self) -> bool:
        """Whether the study stored any time series part."""
        return bool(part_files(Path(self.db.root) / "timeseries"
                               / f"{PARTITION_KEY}={self.study_id}"))

    # ------------------------------------------------------------------ metrics.csv

    def write_csv(self, path: Path) -> None:
        """Write every column of every run to ``path`` as CSV, one part at a time (header:
        :func:`~drillctl.export.csv_column_name`; booleans ``True``/``False``, missing
        values and NaN empty), atomically (temp file + rename)."""
        import polars as pl

        from ..export import csv_column_name

        self.forget()  # the whole table goes through part by part: nothing else is needed
        cols = self.columns
        header = ",".join(_csv_field(csv_column_name(c, self.units.get(c))) for c in cols)
        path = Path(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # the mode of a file written in place (not mkstemp's 0600)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write((header + "\n").encode())
                batch: list[pa.Table] = []
                start = 0
                for part, size in zip(self._parts, self._sizes, strict=True):
                    t = self.db.read_part(part, "runs")
                    if t is None or t.num_rows != size:
                        raise StoreError(f"study {self.study_id!r} changed while its report "
                                         f"was read ({part.name}); run the report again")
                    if self._keep is not None:
                        t = t.filter(pa.array(self._keep[start:start + size]))
                    start += size
                    batch.append(t)
                    if sum(b.num_rows for b in batch) >= CSV_BATCH_ROWS:
                        self._write_batch(pl, f, batch, cols)
                        batch = []
                self._write_batch(pl, f, batch, cols)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


class _Fill:
    """One column filled part by part into a preallocated array (numbers, booleans) or
    collected as Arrow chunks (strings), then served as the pandas column
    ``Table.to_pandas`` gives the whole column: an integer or boolean column with a missing
    value becomes float64 with NaN or object with None, strings pandas' string dtype."""

    def __init__(self, name: str, n: int):
        self.name, self.n = name, n
        self.values: np.ndarray | None = None
        self.valid = np.ones(n, dtype=bool)
        self.chunks: list[pa.Array] = []
        self.type: pa.DataType | None = None

    def add(self, at: int, k: int, values: pa.ChunkedArray | None) -> None:
        if values is None:  # a part without the column: missing there
            self.valid[at:at + k] = False
            if self.type is not None and not self._numeric(self.type):
                self.chunks.append(pa.nulls(k, self.type))
            return
        if self.type is None:
            self.type = values.type
        if self._numeric(values.type) and self.chunks == []:
            if self.values is None:
                dtype = (np.float64 if pa.types.is_floating(values.type) else
                         np.bool_ if pa.types.is_boolean(values.type) else np.int64)
                self.values = np.zeros(self.n, dtype=dtype)
            arr = values.combine_chunks() if values.num_chunks != 1 else values.chunk(0)
            if arr.null_count:
                self.valid[at:at + k] = ~arr.is_null().to_numpy(zero_copy_only=False)
                arr = arr.fill_null(False if pa.types.is_boolean(arr.type) else 0)
            self.values[at:at + k] = arr.to_numpy(zero_copy_only=False)
            if pa.types.is_floating(values.type) and not self.valid[at:at + k].all():
                self.values[at:at + k][~self.valid[at:at + k]] = np.nan
        else:
            self.chunks.extend(values.chunks)

    @staticmethod
    def _numeric(t: pa.DataType) -> bool:
        return pa.types.is_floating(t) or pa.types.is_integer(t) or pa.types.is_boolean(t)

    def series(self, index: pd.RangeIndex) -> pd.Series:
        if self.values is not None and not self.chunks:
            v = self.values
            if not self.valid.all():
                if v.dtype == np.float64:
                    v[~self.valid] = np.nan
                elif v.dtype == np.int64:
                    v = v.astype(np.float64)
                    v[~self.valid] = np.nan
                elif v.dtype == np.bool_:
                    v = v.astype(object)
                    v[~self.valid] = None
            return pd.Series(v, index=index, name=self.name)
        if not self.chunks:
            return pd.Series(np.full(self.n, None, dtype=object), index=index, name=self.name)
        return pa.chunked_array(self.chunks, type=self.type).to_pandas().set_axis(
            index).rename(self.name)


#: Runs parts are written to ``metrics.csv`` in batches of at least this many rows (about
#: 30 MB of a batch's columns in memory; fewer, larger batches amortise the writer's
#: per-call cost).
CSV_BATCH_ROWS = 32_768


def _csv_field(text: str) -> str:
    return '"' + text.replace('"', '""') + '"' if any(ch in text for ch in ',"\n') else text


def _batch_frame(pl, table: pa.Table, cols: list[str], design: dict):
    """A polars frame of one part in the CSV's column order: design keys computed, booleans
    as the words pandas writes, NaN as missing (pandas writes both as empty fields)."""
    exprs = []
    names = set(table.column_names)
    frame = pl.from_arrow(table.select([c for c in table.column_names]), rechunk=False)
    for c in cols:
        if c in design:
            src, factor = design[c]
            scaled = factor != 1.0 and src in names and pa.types.is_floating(
                table.schema.field(src).type)
            e = pl.col(src) * factor if scaled else pl.col(src) if src in names else pl.lit(None)
        elif c in names:
            e = pl.col(c)
        else:
            e = pl.lit(None)
        dtype = frame.schema[design[c][0] if c in design else c] if (
            c in names or c in design and design[c][0] in names) else pl.Null
        if dtype == pl.Boolean:
            e = pl.when(e).then(pl.lit("True")).when(e.not_()).then(pl.lit("False"))
        elif dtype in (pl.Float64, pl.Float32):
            e = e.fill_nan(None)
        exprs.append(e.alias(c))
    return frame.select(exprs)
