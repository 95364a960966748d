"""Parquet files of the run database: atomic writes, encoding, reading and merging parts.

Every file is written to a hidden temporary name in its directory (``.<name>.<random>.tmp``),
fsync'd and renamed into place, so a reader never sees half a file (:func:`atomic_write_table`,
:func:`atomic_write_bytes`).  Tables carry the unit of each column in the Arrow field
metadata (key ``b"unit"``).  Reading unifies the
schemas of parts written at different times (missing columns become null).

The study id is the Hive partition key (``study_id=<id>`` directories) and is *not* stored
inside the files, so that every engine (pyarrow.dataset, pandas, DuckDB, polars) reads one
``study_id`` column of one type, taken from the directory; :func:`read_file` adds it back
from the path (files of older databases that hold a dictionary-encoded copy still read).
Every page carries a CRC32 checksum (Parquet ``write_page_checksum``), verified on read, so
a flipped bit is an error instead of a wrong number.
"""

from __future__ import annotations

import errno
import os
import secrets
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import pyarrow as pa
import pyarrow.parquet as pq

from drillctl.errors import StoreError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

COMPRESSION = "zstd"
UNIT_KEY = b"unit"
#: Key of a file's format version in its Parquet key-value metadata (an ASCII integer;
#: :mod:`drillctl.store.formats`).
FORMAT_KEY = b"format_version"
TMP_SUFFIX = ".tmp"
PART_PREFIX = "part-"
PARQUET = ".parquet"
#: The Hive partition key of every dataset of the database.
PARTITION_KEY = "study_id"


def new_part_id() -> str:
    """A fresh part id: nanosecond wall time (so names sort in write order), pid, random."""
    return f"{time.time_ns():020d}-{os.getpid()}-{secrets.token_hex(4)}"


def fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def stamp(table: pa.Table, version: int) -> pa.Table:
    """``table`` with a format version in its schema metadata, which
    :func:`pyarrow.parquet.write_table` writes into the file's key-value metadata (the
    version of this drillctl: :func:`drillctl.store.formats.stamp`)."""
    meta = dict(table.schema.metadata or {})
    meta[FORMAT_KEY] = str(version).encode("ascii")
    return table.replace_schema_metadata(meta)


def write_options(table: pa.Table) -> dict:
    """Parquet writer options: zstd, and dictionary encoding only for string columns (run
    ids, names, statuses).  Float columns of unique values gain nothing from a dictionary,
    and building one before falling back to plain encoding costs write time."""
    strings = [f.name for f in table.schema
               if pa.types.is_string(f.type) or pa.types.is_large_string(f.type)
               or pa.types.is_dictionary(f.type)]
    return {"compression": COMPRESSION, "use_dictionary": strings, "write_page_checksum": True}


def encode_table(table: pa.Table) -> bytes:
    """A table as the bytes of a Parquet file (zstd, page checksums; its format version as
    :func:`stamp` put it into its metadata)."""
    sink = pa.BufferOutputStream()
    write_parquet(table, sink)
    return sink.getvalue().to_pybytes()


def write_parquet(table: pa.Table, where) -> None:
    """Write a table to a path or file object as a Parquet file (see :func:`encode_table`)."""
    pq.write_table(table, where, **write_options(table))


def atomic_write_table(table: pa.Table, path: Path) -> None:
    """Write ``table`` to ``path`` (zstd Parquet) so that no reader ever sees a partial file.

    The table goes to a hidden temporary name in the same directory, is fsync'd, and is
    renamed into place; the directory is fsync'd after the rename.

    Raises
    ------
    StoreError
        If the file cannot be written (disk full, permissions ...); nothing is left behind.
    """
    atomic_write(path, lambda fh: write_parquet(table, fh))


def atomic_write_bytes(data: bytes, path: Path) -> None:
    """Write ``data`` to ``path`` atomically (temporary name, fsync, rename, fsync dir)."""
    atomic_write(path, lambda fh: fh.write(data))


def atomic_write(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """Call ``write(fh)`` on a hidden temporary file beside ``path``, fsync it, rename it
    into place and fsync the directory; on any failure the temporary file is removed and an
    OSError (disk full, ...) becomes a :class:`StoreError` naming the file."""
    tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}{TMP_SUFFIX}"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        fsync_dir(path.parent)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise StoreError(write_error_message(path, exc)) from exc
        raise


def write_error_message(path: Path, exc: OSError) -> str:
    """What failed when writing ``path``: disk full is said as such."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return (f"no space left on the device holding {path.parent} (disk full or quota "
                "exceeded); nothing partial was kept")
    return f"cannot write {path}: {exc.strerror or exc}"


def is_temp(path: Path) -> bool:
    return path.name.startswith(".") and path.name.endswith(TMP_SUFFIX)


def part_files(directory: Path) -> list[Path]:
    """Committed part files of one partition, in write order; temp files are skipped."""
    if not directory.is_dir():
        return []
    return sorted(
        p
        for p in directory.iterdir()
        if p.name.startswith(PART_PREFIX) and p.name.endswith(PARQUET) and p.is_file()
    )


def part_id(path: Path) -> str:
    return path.name[len(PART_PREFIX) : -len(PARQUET)]


class UnreadableFile(StoreError):
    """A file of the database cannot be read (bad footer, truncated, failing page checksum,
    wrong schema); ``path`` names it."""

    def __init__(self, path: Path, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"cannot read {path}: {reason}")


def open_parquet(path: Path, metadata: pq.FileMetaData | None = None) -> pq.ParquetFile:
    """Open a Parquet file with page checksum verification (``metadata``: its footer, read
    already); :class:`UnreadableFile` if its footer cannot be read (FileNotFoundError passes
    through: a file moved away meanwhile)."""
    try:
        return pq.ParquetFile(path, metadata=metadata, page_checksum_verification=True)
    except FileNotFoundError:
        raise
    except (OSError, pa.ArrowException) as exc:
        raise UnreadableFile(path, str(exc)) from exc


def study_of(path: Path) -> str | None:
    """The study id of a file from its Hive partition directory (``study_id=<id>``)."""
    name = Path(path).parent.name
    prefix = f"{PARTITION_KEY}="
    return name[len(prefix):] if name.startswith(prefix) else None


def read_file(path: Path, columns: list[str] | None = None, *, strict: bool = False,
              pf: pq.ParquetFile | None = None) -> pa.Table:
    """Read one file as it is stored; with ``columns`` only those it has (all of them if
    ``strict``); ``pf`` is the file opened already (:func:`open_parquet`).

    The table starts with a plain string ``study_id`` column, from the partition directory
    (the files do not store it) when the file has none.

    Raises
    ------
    UnreadableFile
        Bad footer, truncated file, failing page checksum, or (``strict``) missing columns.
    FileNotFoundError
        The file was moved away (quarantined by another reader) meanwhile.
    """
    pf = open_parquet(path) if pf is None else pf
    names = set(pf.schema_arrow.names)
    if columns is not None:
        wanted = [c for c in columns if c != PARTITION_KEY]
        if strict and not set(wanted) <= names:
            missing = sorted(set(wanted) - names)
            raise UnreadableFile(path, f"lacks the column(s) {', '.join(missing)}")
        columns = [c for c in columns if c in names]
    try:
        table = pf.read(columns=columns)
    except FileNotFoundError:
        raise
    except (OSError, pa.ArrowException) as exc:
        raise UnreadableFile(path, str(exc)) from exc
    table = decode_dictionaries(table)
    sid = study_of(path)
    if PARTITION_KEY not in table.column_names and sid is not None:
        col = constant_strings(sid, table.num_rows)
        table = table.add_column(0, pa.field(PARTITION_KEY, pa.string()), col)
    return table


def constant_strings(value: str, n: int) -> pa.Array:
    """A string array of ``n`` times ``value``, built from its buffers (``pa.array`` of
    Python objects imports pandas, which a command that lists studies does without)."""
    import array

    data = value.encode("utf-8")
    large = n * len(data) >= 2**31  # beyond 32-bit offsets
    ends = range(0, (n + 1) * len(data), len(data)) if data else [0] * (n + 1)
    offsets = array.array("q" if large else "i", ends)
    out = pa.Array.from_buffers(pa.large_string() if large else pa.string(), n,
                                [None, pa.py_buffer(offsets.tobytes()),
                                 pa.py_buffer(data * n)])
    return out


def decode_dictionaries(table: pa.Table) -> pa.Table:
    """``table`` with dictionary-encoded columns decoded (older files hold a
    dictionary-encoded ``study_id``)."""
    for i, field in enumerate(table.schema):
        if pa.types.is_dictionary(field.type):
            plain = pa.field(field.name, field.type.value_type, field.nullable, field.metadata)
            table = table.set_column(i, plain, table.column(i).cast(plain.type))
    return table


def units_of(schemas: list[pa.Schema]) -> dict[str, str]:
    """Column -> unit from the fields' metadata; the first file that gives one wins."""
    units: dict[str, str] = {}
    for schema in schemas:
        for field in schema:
            if field.metadata and UNIT_KEY in field.metadata and field.name not in units:
                units[field.name] = field.metadata[UNIT_KEY].decode("utf-8")
    return units


def combine(tables: list[pa.Table]) -> pa.Table:
    """Concatenate parts with different columns: missing columns become null."""
    try:
        return pa.concat_tables(
            [t.replace_schema_metadata(None) for t in tables], promote_options="permissive"
        )
    except pa.ArrowException as exc:
        raise StoreError(f"parts of the dataset have incompatible column types: {exc}") from exc


def to_pandas(table: pa.Table, units: Mapping[str, str]) -> pd.DataFrame:
    df = table.to_pandas()
    df.attrs["units"] = {c: u for c, u in units.items() if c in df.columns}
    return df


def with_study_and_units(
    df: pd.DataFrame, study_id: str, units: Mapping[str, str], what: str
) -> pa.Table:
    """Arrow table of ``df`` with unit metadata, for a file of study ``study_id`` (a
    ``study_id`` column of ``df`` must hold that id; it is dropped: the partition key is not
    stored in the files)."""
    if not all(isinstance(c, str) for c in df.columns):
        raise StoreError(f"{what}: column names must be strings, got {list(df.columns)!r}")
    if df.columns.duplicated().any():
        dup = sorted(set(df.columns[df.columns.duplicated()]))
        raise StoreError(f"{what}: duplicated column(s) {', '.join(dup)}")
    if "study_id" in df.columns:
        other = set(df["study_id"].dropna().unique()) - {study_id}
        if other or df["study_id"].isna().any():
            raise StoreError(
                f"{what}: column study_id must be {study_id!r} on every row, found {sorted(other)}"
            )
        df = df.drop(columns="study_id")
    try:
        table = pa.Table.from_pandas(df, preserve_index=False)
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise StoreError(f"{what}: cannot convert to Arrow: {exc}") from exc
    return arrow_with_study_and_units(table, study_id, units)


def arrow_with_study_and_units(
    table: pa.Table, study_id: str, units: Mapping[str, str]
) -> pa.Table:
    """Arrow-level part of :func:`with_study_and_units` (``study_id`` names the partition the
    table is written to; it is not added as a column)."""
    if PARTITION_KEY in table.column_names:
        raise StoreError(f"{PARTITION_KEY} is the partition key; a part must not hold it")
    fields = []
    for field in table.schema:
        field = field.remove_metadata()
        if field.name in units:
            field = field.with_metadata({UNIT_KEY: str(units[field.name]).encode("utf-8")})
        fields.append(field)
    return pa.Table.from_arrays(table.columns, schema=pa.schema(fields))


def check_run_ids(df: pd.DataFrame, what: str) -> None:
    if "run_id" not in df.columns:
        raise StoreError(f"{what}: a run_id column is required")
    if df["run_id"].isna().any():
        raise StoreError(f"{what}: run_id has missing values")
