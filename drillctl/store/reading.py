"""Reading the run database: paths, study ids, self-healing reads and the queries.

:class:`DatabaseReader` is the reading half of :class:`~drillctl.store.db.RunDatabase`
(layout in :mod:`drillctl.store.db`).  The runs of a study are its *live* runs parts
(:mod:`drillctl.store.parts`: parts a compacted part replaces are skipped), known from
their footers; queries over them are pushed down to the Parquet reader
(:mod:`drillctl.store.scan`).  Every read of a file goes through
:meth:`DatabaseReader.read_part` or a scan: a file of an older format version is read as this
drillctl's layout (:func:`drillctl.store.formats.read_current`: columns added since derived
or null, removed ones dropped, retyped ones cast), a file of a newer drillctl is refused
(:class:`~drillctl.store.formats.NewerFormat`, nothing moved), and a file that cannot be
read (bad footer, truncated, failing page checksum, wrong schema) is moved to quarantine
with a warning (:mod:`drillctl.store.quarantine`) and the read goes on without it.  Page
checksums are verified for the pages a read touches (``drillctl db check`` reads every
page).
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import pyarrow as pa
import pyarrow.compute as pc

from drillctl.errors import StoreError

from .formats import current_schema, read_current, readable_format
from .ids import check_study_id, is_valid_study_id
from .parquet import (
    PARTITION_KEY,
    UnreadableFile,
    combine,
    part_files,
    part_id,
    to_pandas,
    units_of,
)
from .parts import Part, Parts, read_parts
from .quarantine import Quarantined, quarantine
from .records import STUDY_FILE, decode_record
from .scan import DamagedPart, RunsScan, Source, parse_sort

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["REQUIRED_COLUMNS", "STABILITY_FILE", "DatabaseReader", "schema_problem"]

#: Columns a part must have (and their Arrow type test) to be readable: a part without them
#: has the wrong schema and is quarantined.
REQUIRED_COLUMNS = {
    "runs": {"run_id": pa.types.is_string},
    "timeseries": {"run_id": pa.types.is_string, "t_min": pa.types.is_floating},
}

#: File name of the stability results table in its partition.
STABILITY_FILE = "stability.parquet"
#: Reads of a query while other processes keep changing the study's parts under it.
_TRIES = 8

T = TypeVar("T")


def schema_problem(table: pa.Table | pa.Schema, dataset: str, *, whole: bool = False
                   ) -> str | None:
    """Why ``table`` (a part of ``dataset``, or its schema: all its columns if ``whole``,
    else perhaps only some) has the wrong schema, or None."""
    schema = table if isinstance(table, pa.Schema) else table.schema
    for name, is_type in REQUIRED_COLUMNS.get(dataset, {}).items():
        if name not in schema.names:
            if whole:
                return f"wrong schema: no {name} column"
            continue  # only some columns read: read_file(strict=True) checks presence
        typ = schema.field(name).type
        if not (is_type(typ) or pa.types.is_large_string(typ) and is_type(pa.string())):
            return f"wrong schema: column {name} is {typ}"
    return None


class DatabaseReader:
    """The reading half of a run database rooted at ``root`` (see
    :class:`~drillctl.store.db.RunDatabase`).

    Attributes
    ----------
    root : Path
    """

    def __init__(self, root: str | os.PathLike[str]):
        self.root = Path(root)
        self._moved: list[Quarantined] = []

    @property
    def quarantined(self) -> tuple[Quarantined, ...]:
        """Files this object moved to quarantine (each also warned with
        :class:`~drillctl.store.quarantine.QuarantineWarning` when damaged)."""
        return tuple(self._moved)

    def quarantine(self, path: Path, reason: str, *, damaged: bool = True
                   ) -> list[Quarantined]:
        """Move a file of this database (and the other part of its batch) to quarantine
        (:func:`drillctl.store.quarantine.quarantine`); returns what was moved."""
        moved = quarantine(self.root, path, reason, damaged=damaged)
        self._moved += moved
        return moved

    def _check_id(self, study_id: str) -> str:
        return check_study_id(study_id)

    def partition(self, dataset: str, study_id: str) -> Path:
        """The directory of a study's files in one dataset (``runs``, ``timeseries``,
        ``stability``, ``studies``), whether it exists or not."""
        return self.root / dataset / f"{PARTITION_KEY}={self._check_id(study_id)}"

    def record_path(self, study_id: str) -> Path:
        """The file of a study's record."""
        return self.partition("studies", study_id) / STUDY_FILE

    def stability_path(self, study_id: str) -> Path:
        """The file of a study's stability table."""
        return self.partition("stability", study_id) / STABILITY_FILE

    def study_ids(self) -> list[str]:
        """Ids of the studies in the database (with a study record or a runs partition)."""
        found: set[str] = set()
        for dataset in ("studies", "runs"):
            base = self.root / dataset
            if not base.is_dir():
                continue
            for entry in base.iterdir():
                name = entry.name
                if entry.is_dir() and name.startswith("study_id="):
                    sid = name[len("study_id=") :]
                    if is_valid_study_id(sid):
                        found.add(sid)
        return sorted(found)

    def require_study(self, study_id: str) -> str:
        """``study_id`` if the database holds that study.

        Raises
        ------
        StoreError
            Naming the database, the closest known study and the known ones.
        """
        known = self.study_ids()
        if study_id in known:
            return study_id
        close = difflib.get_close_matches(str(study_id), known, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        listing = ", ".join(known) if known else "(none)"
        raise StoreError(
            f"unknown study {study_id!r} in database {self.root}.{hint} Known studies: {listing}"
        )

    def read_part(self, path: Path, dataset: str, columns: list[str] | None = None, *,
                  strict: bool = False) -> pa.Table | None:
        """One file of ``dataset`` in this drillctl's layout (see
        :func:`~drillctl.store.formats.read_current`), or None if it is unreadable (then
        moved to quarantine with a warning: its batch's runs are no longer stored) or was
        moved away meanwhile.

        Raises
        ------
        NewerFormat
            A file of a newer drillctl (left as it is).
        """
        try:
            table, _ = read_current(path, dataset, columns, strict=strict)
            bad = schema_problem(table, dataset, whole=columns is None)
            if bad:
                raise UnreadableFile(path, bad)
        except FileNotFoundError:
            return None
        except UnreadableFile as exc:
            self.quarantine(path, exc.reason)
            return None
        return table

    def _schema(self, path: Path, dataset: str,
                file_schema: pa.Schema | None = None) -> pa.Schema | None:
        """The schema ``path`` reads with (this drillctl's layout), or None (moved away, or
        unreadable: then quarantined)."""
        try:
            return current_schema(path, dataset, file_schema=file_schema)[0]
        except FileNotFoundError:
            return None
        except UnreadableFile as exc:
            self.quarantine(path, exc.reason)
            return None

    def runs_parts(self, study_id: str) -> Parts:
        """A study's runs parts from their footers: the live ones (in write order), the
        ones a compacted part replaces (:mod:`drillctl.store.parts`); a part whose footer
        does not read, or says a wrong schema, is moved to quarantine (and left out)."""
        parts = read_parts(self.partition("runs", study_id))
        for path, reason in parts.unreadable:
            self.quarantine(path, reason)
        live = []
        for part in parts.live:  # the footer's schema, checked as a read would
            bad = None if _run_id_first(part) else schema_problem(part.schema, "runs",
                                                                  whole=True)
            if bad:
                self.quarantine(part.path, bad)
            else:
                live.append(part)
        return Parts(tuple(live), parts.replaced)

    def orphan_parts(self, study_id: str) -> list[Path]:
        """Timeseries parts of a study without their runs part (interrupted batches)."""
        committed = {part_id(p) for p in part_files(self.partition("runs", study_id))}
        return [p for p in part_files(self.partition("timeseries", study_id))
                if part_id(p) not in committed]

    def _run_ids(self, path: Path) -> list[str] | None:
        table = self.read_part(path, "runs", ["run_id"], strict=True)
        return None if table is None else table.column("run_id").to_pylist()

    def done_run_ids(self, study_id: str) -> frozenset[str]:
        """Run ids already committed in a study (reads only the run_id column).

        A study that does not exist yet has none; an unreadable part is quarantined and its
        runs are not done.
        """
        done: set[str] = set()
        for part in self.runs_parts(study_id).live:
            done.update(self._run_ids(part.path) or ())
        return frozenset(done)

    def runs_table(self, study_ids: list[str], columns: list[str] | None) -> pa.Table | None:
        """The live runs parts of some studies, concatenated (not deduplicated)."""
        def read() -> pa.Table | None:
            tables = []
            for sid in study_ids:
                for part in self.runs_parts(sid).live:
                    table = self.read_part(part.path, "runs", columns)
                    if table is not None:
                        tables.append(table)
            return combine(tables) if tables else None

        return self._steady(study_ids, read)

    def _sources(self, study_ids: list[str]) -> list[Source]:
        """The live runs parts of some studies as a scan reads them."""
        out = []
        for sid in study_ids:
            for part in self.runs_parts(sid).live:
                try:
                    fmt = readable_format(part.path, part.schema, "runs")
                except UnreadableFile as exc:
                    self.quarantine(part.path, exc.reason)
                    continue
                schema = self._schema(part.path, "runs", part.schema)
                if schema is not None:
                    out.append(Source(sid, part, fmt, schema))
        return out

    def scan_runs(
        self,
        study_id: str | None = None,
        where: str | None = None,
        columns: list[str] | None = None,
        sort: str | None = None,
        limit: int | None = None,
    ) -> RunsScan:
        """The runs of one study (or of all studies), filtered, projected, sorted and
        limited as the Parquet files are read (:mod:`drillctl.store.scan`).

        Parameters
        ----------
        study_id : str, optional
            The study; ``None`` reads every study.
        where : str, optional
            A condition in :meth:`pandas.DataFrame.query` syntax, e.g. ``"status == 'ok'
            and delay_min > 1"`` (the part of it the reader evaluates:
            :mod:`drillctl.store.where`); a design key is named by its stored column
            (``rop_ft_per_hr > 100``, not ``tool.rop``: an error says which), other odd
            names backquoted (`` `a b` ``).
        columns : list of str, optional
            Columns to return, in this order (default: all).
        sort : str, optional
            ``COLUMN`` or ``COLUMN:desc`` (stable; missing values last).
        limit : int, optional
            At most this many rows (None: all).

        Raises
        ------
        StoreError
            Unknown study, unknown column, bad ``where``, ``sort`` or ``limit``; the
            message lists the available columns.
        NewerFormat
            A part of a newer drillctl.
        """
        from .where import parse_where

        sids = [self.require_study(study_id)] if study_id is not None else self.study_ids()
        sources = self._sources(sids)
        schemas: list[pa.Schema] = []  # the distinct ones (the parts of a study share one)
        for s in sources:
            plain = s.schema.remove_metadata()
            if not any(plain.equals(o, check_metadata=True) for o in schemas):
                schemas.append(plain)
        units = units_of(schemas)
        fields: dict[str, pa.Field | None] = {PARTITION_KEY: pa.field(PARTITION_KEY,
                                                                      pa.string()),
                                              "run_id": None}
        for f in (f for schema in schemas for f in schema if f.name != PARTITION_KEY):
            if pa.types.is_dictionary(f.type):  # read decoded (older files)
                f = f.with_type(f.type.value_type)
            known = fields.get(f.name)
            fields[f.name] = f if known is None else (
                known if known.type == f.type else _promoted(known, f))
        schema = pa.schema([f or pa.field(name, pa.large_string())
                            for name, f in fields.items()])
        cond = None
        if where is not None and where.strip():
            cond = parse_where(where, schema)
        return RunsScan(self.quarantine, sources, schema, units, columns, cond,
                        None if sort is None else parse_sort(sort), limit)

    def read_runs(
        self,
        study_id: str | None = None,
        where: str | None = None,
        columns: list[str] | None = None,
        sort: str | None = None,
        limit: int | None = None,
    ) -> pd.DataFrame:
        """Runs of one study (or of all studies), one row per run id, as a frame.

        Parameters as :meth:`scan_runs`.

        Returns
        -------
        DataFrame
            Parts with different columns are unified (missing values are null); a run id
            stored twice in a study is returned once.  ``df.attrs["units"]`` maps columns
            to their units.

        Raises
        ------
        StoreError
            Unknown study, unknown column or bad ``where`` expression; the message lists the
            available columns.
        """
        for _ in range(_TRIES - 1):
            # a part found damaged is quarantined, one deleted by a compaction is in the
            # compacted part: read again from a new listing
            try:
                scan = self.scan_runs(study_id, where, columns, sort, limit)
                df = scan.to_pandas()
            except DamagedPart:
                continue
            if not scan.vanished:
                return df
        return self.scan_runs(study_id, where, columns, sort, limit).to_pandas()

    def _listing(self, study_ids: list[str]) -> list[list[str]]:
        """The runs part names of some studies (a commit of another process changes it)."""
        return [[p.name for p in part_files(self.partition("runs", sid))]
                for sid in study_ids]

    def _steady(self, study_ids: list[str], read: Callable[[], T]) -> T:
        """``read()`` again while the studies' runs parts changed during it (a compaction
        or a batch committed meanwhile: what it listed may be gone), a few times at most."""
        for _ in range(_TRIES - 1):
            before = self._listing(study_ids)
            out = read()
            if self._listing(study_ids) == before:
                return out
        return read()

    def read_timeseries(self, study_id: str, run_ids: list[str] | None = None) -> pd.DataFrame:
        """Time series of a study's committed runs (long format), optionally of some runs only.

        Rows of interrupted batches and of replaced parts are skipped, and a run stored
        twice contributes only the time series of the part that :meth:`read_runs` returns
        it from.  ``df.attrs["units"]`` maps columns to their units.
        """
        sid = self.require_study(study_id)
        return self._steady([sid], lambda: self._timeseries(sid, run_ids))

    def _timeseries(self, sid: str, run_ids: list[str] | None) -> pd.DataFrame:
        owner: dict[str, str] = {}
        committed: dict[str, set[str]] = {}
        for part in self.runs_parts(sid).live:
            ids = self._run_ids(part.path)
            if ids is None:
                continue
            committed[part.id] = set(ids)
            for r in ids:
                owner.setdefault(r, part.id)
        if isinstance(run_ids, str):
            run_ids = [run_ids]
        wanted = None if run_ids is None else set(run_ids)
        tables, schemas = [], []
        for path in part_files(self.partition("timeseries", sid)):
            part = part_id(path)
            if part not in committed:
                continue  # interrupted batch, or replaced: no live commit record
            keep = {r for r in committed[part] if owner[r] == part}
            if wanted is not None:
                keep &= wanted
            if not keep:
                continue
            table = self.read_part(path, "timeseries")
            if table is None:
                continue
            schemas.append(table.schema)
            if keep != committed[part]:
                mask = pc.is_in(table.column("run_id"), value_set=pa.array(sorted(keep)))
                table = table.filter(mask)
            tables.append(table)
        if not tables:
            import pandas as pd

            return pd.DataFrame(
                {c: pd.Series(dtype=object) for c in ("study_id", "run_id", "t_min")}
            )
        return to_pandas(combine(tables), units_of(schemas))

    def read_stability(self, study_id: str) -> pd.DataFrame:
        """The stability results table of a study (empty if none was written or it was
        unreadable: the next sweep writes it again)."""
        path = self.stability_path(self.require_study(study_id))
        table = self.read_part(path, "stability") if path.is_file() else None
        if table is None:
            import pandas as pd

            return pd.DataFrame({"study_id": pd.Series(dtype=object)})
        return to_pandas(table.replace_schema_metadata(None), units_of([table.schema]))

    def has_study_record(self, study_id: str) -> bool:
        return self.record_path(study_id).is_file()

    def read_study(self, study_id: str) -> dict[str, Any]:
        """The study record written by :meth:`~drillctl.store.db.RunDatabase.write_study`
        (JSON fields decoded)."""
        sid = self.require_study(study_id)
        path = self.record_path(sid)
        table = self.read_part(path, "studies") if path.is_file() else None
        if table is None:
            raise StoreError(f"study {sid!r} in database {self.root} has no study record")
        return decode_record(table)

    def column_units(self, study_id: str, dataset: str = "runs") -> dict[str, str]:
        """Column -> unit of a study's ``runs`` (default), ``timeseries`` or ``stability``."""
        sid = self.require_study(study_id)
        if dataset not in ("runs", "timeseries", "stability"):
            raise StoreError(
                f"unknown dataset {dataset!r}; expected one of runs, timeseries, stability"
            )
        if dataset == "runs":
            schemas = [self._schema(p.path, "runs", p.schema)
                       for p in self.runs_parts(sid).live]
            return units_of([s for s in schemas if s is not None])
        directory = self.partition(dataset, sid)
        paths = [directory / STABILITY_FILE] if dataset == "stability" else part_files(directory)
        schemas = [self._schema(p, dataset) for p in paths if p.is_file()]
        return units_of([s for s in schemas if s is not None])


def _run_id_first(part: Part) -> bool:
    """Whether a part's first column is a text ``run_id`` (as this drillctl writes every
    part), seen in the Parquet schema of its footer: what :func:`schema_problem` requires
    of a runs part, without converting the footer's whole Arrow schema (a tenth of
    ``runs list`` on a few hundred parts)."""
    col = part.metadata.schema.column(0)
    return (col.path == "run_id" and col.physical_type == "BYTE_ARRAY"
            and col.logical_type.type == "STRING")


def _promoted(a: pa.Field, b: pa.Field) -> pa.Field:
    """The field of a column two parts store with different types (string and large_string
    as large_string; else the type Arrow promotes both to), keeping the first's unit."""
    try:
        typ = pa.unify_schemas([pa.schema([a.remove_metadata()]),
                                pa.schema([b.remove_metadata().with_name(a.name)])],
                               promote_options="permissive").field(0).type
    except pa.ArrowException as exc:
        raise StoreError(f"parts of the dataset have incompatible column types: {a.name} is "
                         f"{a.type} and {b.type} ({exc})") from exc
    return a.with_type(typ)
