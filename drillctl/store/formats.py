"""Format versions of the database's files: what a file says it is, and an older file read
as today's layout.

Every file this drillctl writes carries :data:`drillctl.schema.FORMAT_VERSION` under the key
``format_version`` of its Parquet key-value metadata (:func:`stamp`); the versions and the
rules of their evolution are in :mod:`drillctl.schema` ("Format versions").
:func:`file_format` reads a file's version from its footer: a file without the key was
written before versions were recorded, version 1, or (a runs part holding ``study_id`` or
dotted design copies such as ``tool.rop``) version 0, the layout before the one runs
schema, which is not read as today's columns (:mod:`drillctl.store.heal` supersedes it).

:func:`as_current` turns a table read from a part of an older version into today's layout by
the changes declared since that version, and only those: a column added since is derived
from the stored columns (:attr:`drillctl.schema.Column.derive`) or null, a column removed
since is dropped, a column retyped since is cast, and the declared columns come in their
declared order.  Nothing is simulated, and the other columns pass through as stored.
:func:`read_current` reads a file that way; every reader of the database goes through it
(:mod:`drillctl.store.reading`), and ``drillctl db upgrade`` (:mod:`drillctl.store.upgrade`)
writes its result back.

A file of a *newer* version (a newer drillctl wrote it) is refused with
:class:`NewerFormat`: this drillctl does not know what changed, and the file is not
damaged, so it is neither read nor moved.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from drillctl import __version__, schema
from drillctl.errors import StoreError
from drillctl.schema import Column, Removed, Retyped

from .parquet import (
    FORMAT_KEY,
    PARTITION_KEY,
    UNIT_KEY,
    UnreadableFile,
    open_parquet,
    read_file,
)
from .parquet import stamp as stamp_version

__all__ = ["CURRENT", "FORMAT_KEY", "FileFormat", "Layout", "NewerFormat", "as_current",
           "current_layout", "current_schema", "file_columns", "file_format", "read_current",
           "readable_format", "stamp"]

#: The version of a file without :data:`FORMAT_KEY` (written up to commit f761749).
UNSTATED = 1


@dataclass(frozen=True)
class Layout:
    """A database layout: its version, its tables and the changes declared up to it.

    :data:`CURRENT` is this drillctl's (:mod:`drillctl.schema`); tests build others to
    exercise changes this release does not make.
    """

    version: int
    tables: Mapping[str, tuple[Column, ...]]
    removed: tuple[Removed, ...] = ()
    retyped: tuple[Retyped, ...] = ()

    def columns(self, dataset: str) -> tuple[Column, ...]:
        """The declared columns of a dataset (none for the study records)."""
        return tuple(self.tables.get(dataset, ()))

    def column(self, dataset: str, name: str) -> Column | None:
        return next((c for c in self.columns(dataset) if c.name == name), None)


#: This drillctl's layout (:mod:`drillctl.schema`); every function here reads it when called
#: without a ``layout``.
CURRENT = Layout(schema.FORMAT_VERSION, schema.TABLES, schema.REMOVED, schema.RETYPED)


def stamp(table: pa.Table, version: int | None = None) -> pa.Table:
    """``table`` with a format version in its schema metadata (default: this drillctl's,
    :data:`CURRENT`), which the Parquet writer puts into the file's key-value metadata.
    Every file of the database is written stamped."""
    return stamp_version(table, CURRENT.version if version is None else version)


def current_layout(layout: Layout | None = None) -> Layout:
    """``layout``, or :data:`CURRENT` when None."""
    return CURRENT if layout is None else layout


class NewerFormat(StoreError):
    """A file written by a newer drillctl (a format version above this one's)."""

    def __init__(self, path: Path, version: int, layout: Layout | None = None):
        layout = current_layout(layout)
        self.path = Path(path)
        self.version = version
        super().__init__(
            f"{path} is in format version {version}, written by a newer drillctl; this "
            f"drillctl ({__version__}) reads format versions up to {layout.version}: read "
            "this database with the newer drillctl (nothing was changed)")


@dataclass(frozen=True)
class FileFormat:
    """What a file's footer says of its layout.

    Attributes
    ----------
    version : int
        Its format version (0: the layout before the one runs schema).
    stated : bool
        The file carries :data:`FORMAT_KEY` (False: written before versions were recorded).
    """

    version: int
    stated: bool

    def older(self, layout: Layout | None = None) -> bool:
        """Readable, but not in ``layout``'s version: ``db upgrade`` rewrites it."""
        return 1 <= self.version < current_layout(layout).version

    def newer(self, layout: Layout | None = None) -> bool:
        return self.version > current_layout(layout).version

    @property
    def old_layout(self) -> bool:
        """Version 0: superseded, not readable as today's columns."""
        return self.version == 0


def file_format(file_schema: pa.Schema, dataset: str) -> FileFormat:
    """The format of a file of ``dataset`` from its Arrow schema (its footer).

    Raises
    ------
    ValueError
        For a :data:`FORMAT_KEY` that is not a positive integer.
    """
    meta = file_schema.metadata or {}
    if FORMAT_KEY in meta:
        text = meta[FORMAT_KEY].decode("ascii", "replace")
        if not text.isdigit() or int(text) < 1:
            raise ValueError(f"format_version {text!r} is not a positive integer")
        return FileFormat(int(text), True)
    names = file_schema.names
    if dataset == "runs" and (PARTITION_KEY in names or any("." in n for n in names)):
        return FileFormat(0, False)
    return FileFormat(UNSTATED, False)


def _field(col: Column) -> pa.Field:
    return pa.field(col.name, col.arrow_type, metadata={UNIT_KEY: col.unit.encode("utf-8")})


def _derived(table: pa.Table, col: Column) -> pa.Array:
    """The values of a column an older part lacks: derived from its stored columns where
    the declaration says how and they are there, else null."""
    d = col.derive
    if d is not None and all(n in table.column_names for n in d.inputs):
        try:
            values = d.compute(*(table.column(n) for n in d.inputs))
            return pa.chunked_array([values]) if isinstance(values, pa.Array) else values
        except (pa.ArrowException, TypeError, ValueError) as exc:
            raise StoreError(f"cannot derive {col.name} ({d.note}): {exc}") from exc
    return pa.nulls(table.num_rows, col.arrow_type)


def as_current(table: pa.Table, version: int, dataset: str,
               layout: Layout | None = None) -> pa.Table:
    """A table read from a part of format ``version`` in ``layout`` (module docstring).

    Parameters
    ----------
    table : pyarrow.Table
        Columns of the part (some or all; a ``study_id`` column is kept first).
    version : int
        The part's format version (1 up to ``layout.version``).
    dataset : str
        ``runs``, ``timeseries`` or ``stability`` (a study record passes through).
    layout : Layout

    Returns
    -------
    pyarrow.Table
        For an older part: the declared columns added since ``version`` (derived or null,
        with their unit metadata), those removed since dropped, those retyped since cast,
        the declared columns in their declared order (the order this drillctl writes), then
        any others as stored.  A part of ``layout``'s version is returned as it is.
    """
    layout = current_layout(layout)
    if version >= layout.version:
        return table
    declared = [c.name for c in layout.columns(dataset)]
    for col in layout.columns(dataset):
        if col.since > version and col.name not in table.column_names:
            table = table.append_column(_field(col), _derived(table, col).cast(col.arrow_type))
    for r in layout.removed:
        if r.table == dataset and r.version > version and r.name in table.column_names:
            table = table.drop_columns([r.name])
    for r in layout.retyped:
        if r.table != dataset or r.version <= version or r.name not in table.column_names:
            continue
        col = layout.column(dataset, r.name)
        i = table.column_names.index(r.name)
        old = table.schema.field(i)
        if col is not None and old.type != col.arrow_type:
            try:
                values = table.column(i).cast(col.arrow_type)
            except pa.ArrowException as exc:
                raise StoreError(f"cannot cast {r.name} to {col.arrow_type} ({r.note}): "
                                 f"{exc}") from exc
            table = table.set_column(i, old.with_type(col.arrow_type), values)
    present = set(table.column_names)
    order = [n for n in (PARTITION_KEY, *declared) if n in present]
    return table.select(order + [n for n in table.column_names if n not in order])


def file_columns(names: Sequence[str], columns: Sequence[str] | None, version: int,
                 dataset: str, layout: Layout | None = None) -> list[str] | None:
    """The file's columns to read for ``columns`` of today's layout (None: all): those it
    has, and the inputs of the ones derived for it (``names``: the file's columns)."""
    if columns is None:
        return None
    layout = current_layout(layout)
    have = set(names)
    out = [c for c in columns if c in have]
    for c in columns:
        col = layout.column(dataset, c)
        if (c not in have and col is not None and col.since > version
                and col.derive is not None):
            out += [n for n in col.derive.inputs if n in have and n not in out]
    return out


def readable_format(path: Path, file_schema: pa.Schema, dataset: str,
                    layout: Layout | None = None) -> FileFormat:
    """The format of a file this drillctl reads (UnreadableFile for a bad key, NewerFormat
    for a newer drillctl's)."""
    layout = current_layout(layout)
    try:
        fmt = file_format(file_schema, dataset)
    except ValueError as exc:
        raise UnreadableFile(path, str(exc)) from exc
    if fmt.newer(layout):
        raise NewerFormat(path, fmt.version, layout)
    return fmt


def read_current(path: Path, dataset: str, columns: list[str] | None = None, *,
                 strict: bool = False, layout: Layout | None = None
                 ) -> tuple[pa.Table, FileFormat]:
    """Read a file of ``dataset`` as ``layout``'s columns (some of them with ``columns``).

    Returns
    -------
    table : pyarrow.Table
        Starting with the ``study_id`` of the partition (:func:`~drillctl.store.parquet.
        read_file`); a version-0 runs part as it is stored.
    format : FileFormat

    Raises
    ------
    NewerFormat
        A file of a newer drillctl (not read, not moved).
    UnreadableFile
        A damaged file (bad footer, truncated, failing page checksum, a bad format key),
        or (``strict``) one without some of ``columns``.
    FileNotFoundError
        The file was moved away meanwhile.
    """
    layout = current_layout(layout)
    pf = open_parquet(path)
    fmt = readable_format(path, pf.schema_arrow, dataset, layout)
    if fmt.old_layout or fmt.version >= layout.version:
        return read_file(path, columns, strict=strict, pf=pf), fmt
    wanted = file_columns(pf.schema_arrow.names, columns, fmt.version, dataset, layout)
    table = as_current(read_file(path, wanted, pf=pf), fmt.version, dataset, layout)
    if columns is not None:
        keep = [PARTITION_KEY, *columns]
        if strict and not set(columns) <= set(table.column_names):
            missing = sorted(set(columns) - set(table.column_names))
            raise UnreadableFile(path, f"lacks the column(s) {', '.join(missing)}")
        table = table.select([c for c in dict.fromkeys(keep) if c in table.column_names])
    return table, fmt


def current_schema(path: Path, dataset: str, layout: Layout | None = None,
                   file_schema: pa.Schema | None = None) -> tuple[pa.Schema, FileFormat]:
    """The Arrow schema a file reads with (:func:`read_current`), from its footer alone
    (``file_schema``: the Arrow schema it stores, read already).

    Raises as :func:`read_current`.
    """
    layout = current_layout(layout)
    if file_schema is None:
        file_schema = open_parquet(path).schema_arrow
    fmt = readable_format(path, file_schema, dataset, layout)
    if fmt.old_layout or fmt.version >= layout.version:
        return file_schema, fmt
    return as_current(file_schema.empty_table(), fmt.version, dataset, layout).schema, fmt

