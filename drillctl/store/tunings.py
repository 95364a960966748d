"""The tunings dataset of a run database: what a ``drillctl tune`` leaves behind.

One file per study, replaced atomically by each tuning of it (as the study record and the
stability table are)::

    data/db/tunings/study_id=<id>/tuning.parquet

Its rows are the candidates the tuning evaluated, the columns of
:data:`drillctl.schema.TUNING` (values of the tuned keys in fixed units, the margins over the
whole design, the objective of the simulated ones), units in the field metadata (the
objective's is the metric's).  The tuning's record (the study's spec text and seed, the
problem, the result as ``drillctl tune --json`` prints it, times and provenance) is JSON
in the file's schema metadata under ``b"drillctl.tuning"``, so rows and record are one
atomic write.  pandas, pyarrow, DuckDB and polars read the rows as any other dataset of
the database (``pd.read_parquet("data/db/tunings")``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa

from .. import schema
from ..errors import StoreError
from .formats import read_current
from .parquet import UnreadableFile, arrow_with_study_and_units, atomic_write_table, open_parquet

__all__ = ["DATASET", "RECORD_KEY", "TUNING_FILE", "has_tuning", "read_tuning", "tuning_path",
           "tuning_table", "write_tuning"]

DATASET = "tunings"
TUNING_FILE = "tuning.parquet"
RECORD_KEY = b"drillctl.tuning"


def tuning_path(root: str | Path, study_id: str) -> Path:
    """Where the tuning of a study is stored."""
    return Path(root) / DATASET / f"study_id={study_id}" / TUNING_FILE


def has_tuning(root: str | Path, study_id: str) -> bool:
    return tuning_path(root, study_id).is_file()


def tuning_table(columns: Mapping[str, Any], units: Mapping[str, str]
                 ) -> tuple[pa.Table, dict[str, str]]:
    """The candidates as an Arrow table of exactly :data:`drillctl.schema.TUNING` (a column
    not given is null; NaN stored as null), and the units of its columns (``units``
    overrides the declared ones: the objective's)."""
    n = len(next(iter(columns.values())))
    arrays, fields = [], []
    for c in schema.TUNING:
        v = columns.get(c.name)
        arrays.append(pa.nulls(n, c.arrow_type) if v is None
                      else pa.array(v, type=c.arrow_type, from_pandas=True))
        fields.append(pa.field(c.name, c.arrow_type))
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields))
    declared = {c.name: c.unit for c in schema.TUNING if c.unit}
    return table, {**declared, **units}


def write_tuning(root: str | Path, study_id: str, columns: Mapping[str, Any],
                 units: Mapping[str, str], record: Mapping[str, Any]) -> Path:
    """Write (replace, atomically) the tuning of a study; returns its path.

    Raises
    ------
    StoreError
        If it cannot be written (nothing partial is left).
    """
    table, all_units = tuning_table(columns, units)
    table = arrow_with_study_and_units(table, study_id, all_units)
    text = json.dumps(record, default=_plain, allow_nan=False)
    table = table.replace_schema_metadata({RECORD_KEY: text.encode("utf-8")})
    path = tuning_path(root, study_id)
    atomic_write_table(table, path)
    return path


def read_tuning(root: str | Path, study_id: str) -> tuple[pd.DataFrame, dict]:
    """The candidates of a study's tuning (units in ``.attrs["units"]``) and its record.

    Raises
    ------
    StoreError
        No tuning of the study, an unreadable file, or one of a newer drillctl
        (:class:`~drillctl.store.formats.NewerFormat`).
    """
    path = tuning_path(root, study_id)
    if not path.is_file():
        raise StoreError(f"no tuning of study {study_id!r} in {Path(root)} (`drillctl tune "
                         "FILE` makes one)")
    try:
        meta = open_parquet(path).schema_arrow.metadata or {}
        table, _ = read_current(path, DATASET)  # a newer drillctl's file: NewerFormat
    except (UnreadableFile, OSError, pa.ArrowException) as exc:
        raise StoreError(f"cannot read {path}: {exc}") from exc
    table = table.drop_columns(["study_id"]) if "study_id" in table.column_names else table
    try:
        record = json.loads(meta[RECORD_KEY].decode("utf-8"))
    except (KeyError, ValueError) as exc:
        raise StoreError(f"{path} holds no tuning record") from exc
    units = {f.name: f.metadata[b"unit"].decode("utf-8") for f in table.schema
             if f.metadata and b"unit" in f.metadata}
    df = table.replace_schema_metadata(None).to_pandas()
    df.attrs["units"] = units
    return df, record


def _plain(v: Any) -> Any:
    """JSON for numpy scalars (and nothing else unexpected)."""
    import numpy as np

    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")
