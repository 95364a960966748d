"""Reading the run database: paths, study ids, self-healing reads and the queries.

:class:`DatabaseReader` is the reading half of :class:`~drillctl.store.db.RunDatabase`
(layout in :mod:`drillctl.store.db`).  Every read of a file goes through
:meth:`DatabaseReader.read_part`: a file of an older format version is read as this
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
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.compute as pc

from drillctl.errors import StoreError

from .formats import current_schema, read_current
from .ids import check_study_id, is_valid_study_id
from .parquet import (
    UnreadableFile,
    combine,
    part_files,
    part_id,
    to_pandas,
    units_of,
)
from .quarantine import Quarantined, quarantine
from .query import quote_columns, stored_as
from .records import STUDY_FILE, decode_record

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


def schema_problem(table: pa.Table, dataset: str, *, whole: bool = False) -> str | None:
    """Why ``table`` (a part of ``dataset``: all its columns if ``whole``, else perhaps only
    some) has the wrong schema, or None."""
    for name, is_type in REQUIRED_COLUMNS.get(dataset, {}).items():
        if name not in table.column_names:
            if whole:
                return f"wrong schema: no {name} column"
            continue  # only some columns read: read_file(strict=True) checks presence
        typ = table.schema.field(name).type
        if not (is_type(typ) or pa.types.is_large_string(typ) and is_type(pa.string())):
            return f"wrong schema: column {name} is {typ}"
    return None


class DatabaseReader:
    """The reading half of a run database rooted at ``root`` (see
    :class:`~drillctl.store.db.RunDatabase`).

    Attributes
    ----------
    root : Path
    quarantined : list of Quarantined
        Files this object moved to quarantine (each also warned with
        :class:`~drillctl.store.quarantine.QuarantineWarning`).
    """

    def __init__(self, root: str | os.PathLike[str]):
        self.root = Path(root)
        self.quarantined: list[Quarantined] = []

    def _check_id(self, study_id: str) -> str:
        return check_study_id(study_id)

    def _dir(self, dataset: str, study_id: str) -> Path:
        return self.root / dataset / f"study_id={study_id}"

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

    def _require_study(self, study_id: str) -> str:
        known = self.study_ids()
        if study_id in known:
            return study_id
        close = difflib.get_close_matches(str(study_id), known, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        listing = ", ".join(known) if known else "(none)"
        raise StoreError(
            f"unknown study {study_id!r} in database {self.root}.{hint} Known studies: {listing}"
        )

    def _quarantine(self, path: Path, reason: str) -> None:
        self.quarantined += quarantine(self.root, path, reason)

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
            self._quarantine(path, exc.reason)
            return None
        return table

    def _schema(self, path: Path, dataset: str) -> pa.Schema | None:
        """The schema ``path`` reads with (this drillctl's layout), or None (moved away, or
        unreadable: then quarantined)."""
        try:
            return current_schema(path, dataset)[0]
        except FileNotFoundError:
            return None
        except UnreadableFile as exc:
            self._quarantine(path, exc.reason)
            return None

    def orphan_parts(self, study_id: str) -> list[Path]:
        """Timeseries parts of a study without their runs part (interrupted batches)."""
        sid = self._check_id(study_id)
        committed = {part_id(p) for p in part_files(self._dir("runs", sid))}
        return [p for p in part_files(self._dir("timeseries", sid))
                if part_id(p) not in committed]

    def _run_ids(self, path: Path) -> list[str] | None:
        table = self.read_part(path, "runs", ["run_id"], strict=True)
        return None if table is None else table.column("run_id").to_pylist()

    def done_run_ids(self, study_id: str) -> frozenset[str]:
        """Run ids already committed in a study (reads only the run_id column).

        A study that does not exist yet has none; an unreadable part is quarantined and its
        runs are not done.
        """
        sid = self._check_id(study_id)
        done: set[str] = set()
        for path in part_files(self._dir("runs", sid)):
            done.update(self._run_ids(path) or ())
        return frozenset(done)

    def runs_table(self, study_ids: list[str], columns: list[str] | None) -> pa.Table | None:
        """The committed runs parts of some studies, concatenated (not deduplicated)."""
        tables = []
        for sid in study_ids:
            for path in part_files(self._dir("runs", sid)):
                table = self.read_part(path, "runs", columns)
                if table is not None:
                    tables.append(table)
        return combine(tables) if tables else None

    def _runs_schemas(self, study_ids: list[str]) -> list[pa.Schema]:
        schemas = [self._schema(path, "runs") for sid in study_ids
                   for path in part_files(self._dir("runs", sid))]
        return [s for s in schemas if s is not None]

    def read_runs(
        self,
        study_id: str | None = None,
        where: str | None = None,
        columns: list[str] | None = None,
    ) -> pd.DataFrame:
        """Runs of one study (or of all studies), one row per run id.

        Parameters
        ----------
        study_id : str, optional
            The study; ``None`` reads every study.
        where : str, optional
            A :meth:`pandas.DataFrame.query` expression, e.g.
            ``"status == 'ok' and delay_min > 1"``; a design key is named by its stored
            column (``rop_ft_per_hr > 100``, not ``tool.rop``: an error says which), other
            odd names backquoted (`` `a b` ``).
        columns : list of str, optional
            Columns to return, in this order (default: all).

        Returns
        -------
        DataFrame
            Parts with different columns are unified (missing values are null); a run id
            stored twice in a study is returned once (its first write).  ``df.attrs["units"]``
            maps columns to their units.

        Raises
        ------
        StoreError
            Unknown study, unknown column or bad ``where`` expression; the message lists the
            available columns.
        """
        sids = [self._require_study(study_id)] if study_id is not None else self.study_ids()
        schemas = self._runs_schemas(sids)
        units = units_of(schemas)
        available: list[str] = ["study_id", "run_id"]
        for schema in schemas:
            available += [n for n in schema.names if n not in available]
        if columns is not None:
            columns = list(columns)
            unknown = [c for c in columns if c not in available]
            if unknown:
                raise StoreError(
                    f"unknown column(s) {', '.join(map(repr, unknown))}; available columns: "
                    + ", ".join(available)
                )
        where = quote_columns(where.strip(), available) if where else None
        hint = stored_as(where) if where else ""
        if hint:  # a design key: its values are in a fixed-unit schema column
            raise StoreError(f"bad where expression {where!r}: {hint}; write the column "
                             "(its values in that unit)")
        needed = (
            None
            if (columns is None or where)
            else list(dict.fromkeys(["study_id", "run_id", *columns]))
        )
        import pandas as pd  # here: the commands that only list or write need none

        table = self.runs_table(sids, needed)
        if table is None:
            df = pd.DataFrame({c: pd.Series(dtype=object) for c in (needed or available)})
        else:
            df = table.to_pandas()
            df = df.drop_duplicates(subset=["study_id", "run_id"], keep="first")
            df = df.reset_index(drop=True)
        if where:
            try:
                df = df.query(where).reset_index(drop=True)
            except Exception as exc:  # a user expression may fail in any way
                raise StoreError(
                    f"bad where expression {where!r}: {type(exc).__name__}: {exc}; "
                    "available columns: " + ", ".join(available)
                ) from exc
        if columns is not None:
            df = df[columns]
        df.attrs["units"] = {c: u for c, u in units.items() if c in df.columns}
        return df

    def read_timeseries(self, study_id: str, run_ids: list[str] | None = None) -> pd.DataFrame:
        """Time series of a study's committed runs (long format), optionally of some runs only.

        Rows of interrupted batches are skipped, and a run stored twice contributes only the
        time series of the part that :meth:`read_runs` returns it from.
        ``df.attrs["units"]`` maps columns to their units.
        """
        sid = self._require_study(study_id)
        owner: dict[str, str] = {}
        committed: dict[str, set[str]] = {}
        for path in part_files(self._dir("runs", sid)):
            ids = self._run_ids(path)
            if ids is None:
                continue
            part = part_id(path)
            committed[part] = set(ids)
            for r in ids:
                owner.setdefault(r, part)
        if isinstance(run_ids, str):
            run_ids = [run_ids]
        wanted = None if run_ids is None else set(run_ids)
        tables, schemas = [], []
        for path in part_files(self._dir("timeseries", sid)):
            part = part_id(path)
            if part not in committed:
                continue  # interrupted batch: no commit record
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
        sid = self._require_study(study_id)
        path = self._dir("stability", sid) / STABILITY_FILE
        table = self.read_part(path, "stability") if path.is_file() else None
        if table is None:
            import pandas as pd

            return pd.DataFrame({"study_id": pd.Series(dtype=object)})
        return to_pandas(table.replace_schema_metadata(None), units_of([table.schema]))

    def has_study_record(self, study_id: str) -> bool:
        return (self._dir("studies", self._check_id(study_id)) / STUDY_FILE).is_file()

    def read_study(self, study_id: str) -> dict[str, Any]:
        """The study record written by :meth:`write_study` (JSON fields decoded)."""
        sid = self._require_study(study_id)
        path = self._dir("studies", sid) / STUDY_FILE
        table = self.read_part(path, "studies") if path.is_file() else None
        if table is None:
            raise StoreError(f"study {sid!r} in database {self.root} has no study record")
        return decode_record(table)

    def column_units(self, study_id: str, dataset: str = "runs") -> dict[str, str]:
        """Column -> unit of a study's ``runs`` (default), ``timeseries`` or ``stability``."""
        sid = self._require_study(study_id)
        if dataset not in ("runs", "timeseries", "stability"):
            raise StoreError(
                f"unknown dataset {dataset!r}; expected one of runs, timeseries, stability"
            )
        directory = self._dir(dataset, sid)
        paths = [directory / STABILITY_FILE] if dataset == "stability" else part_files(directory)
        schemas = [self._schema(p, dataset) for p in paths if p.is_file()]
        return units_of([s for s in schemas if s is not None])

    def list_studies(self) -> pd.DataFrame:
        """One row per study with its planned, stored and per-status run counts and whether
        it is complete (:func:`drillctl.store.status.list_studies`)."""
        from .status import list_studies

        return list_studies(self)

