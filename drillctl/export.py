"""Frames out of drillctl: CSV with units, JSON records at full precision, time-series files.

Units in CSV exports are carried by the column names, so that a CSV file stays one header
row that any reader (pandas, a spreadsheet, duckdb) takes as it is:

* stored columns are named with their unit already (``delay_min``, ``rop_ft_per_hr``,
  ``azi_settling_time_min``, ``md_ft``; ``u_inc`` and ``saturated_share`` are dimensionless)
  and keep their names;
* a column named by a dotted TOML key (the report's design values in the study's own unit,
  ``tool.rop``; the database stores them only in the fixed-unit columns) does not say the
  unit its values are in: it gets it in brackets, ``tool.rop [ft/hr]``.

JSON numbers are written with Python's shortest round-trip ``repr``: every float comes back
bit for bit (``1.2889689315898067e-13`` stays that, not ``0.0``); NaN and infinities (and
pandas' missing values) become ``null``.

:func:`write_csv` and :func:`write_json` stream the Arrow tables of a database query
(:class:`drillctl.store.scan.RunsScan`) one at a time, so an export of a million runs never
holds them all: the same text as :func:`to_csv` and :func:`records` of the whole frame,
except that an integer column with missing values keeps its integers (``3``, not ``3.0``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np
import pandas as pd

from .errors import SpecError

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

#: File suffixes of the time-series export and their format.
TIMESERIES_FORMATS = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}


def csv_column_name(column: str, unit: str | None) -> str:
    """The CSV header of a column: ``name [unit]`` for a dotted design key with a unit,
    else the name itself (stored column names carry their unit)."""
    if unit and "." in column and not column.endswith("]"):
        return f"{column} [{unit}]"
    return column


def to_csv(df: pd.DataFrame, units: Mapping[str, str] | None = None) -> str:
    """CSV text of a frame, units in the header (see the module docstring).

    Parameters
    ----------
    df : DataFrame
    units : mapping, optional
        Column -> unit; default ``df.attrs["units"]`` (what the run database's readers set).
    """
    units = df.attrs.get("units", {}) if units is None else units
    header = [csv_column_name(str(c), units.get(c)) for c in df.columns]
    return df.to_csv(index=False, header=header, float_format=None)


def _plain(v):
    if v is None or v is pd.NA or v is pd.NaT:
        return None
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, pd.Timestamp):
        return v.isoformat()
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def records(df: pd.DataFrame) -> list[dict]:
    """JSON-ready rows of a frame at full float precision (missing values as ``None``)."""
    return [{str(k): _plain(v) for k, v in row.items()} for row in df.to_dict(orient="records")]


def _frame(table: pa.Table) -> pd.DataFrame:
    """One streamed table as a frame: integers and booleans nullable (a chunk with a
    missing value then reads as the others do)."""
    import pyarrow as pa

    def mapper(t: pa.DataType):
        if pa.types.is_integer(t):
            return pd.Int64Dtype()
        if pa.types.is_boolean(t):
            return pd.BooleanDtype()
        return None

    return table.replace_schema_metadata(None).to_pandas(types_mapper=mapper)


#: Rows a streamed CSV formats at once (fewer, larger calls of the formatter).
CSV_CHUNK_ROWS = 16_384


def _chunks(tables: Iterable[pa.Table], rows: int) -> Iterable[pa.Table]:
    """``tables`` gathered into tables of at least ``rows`` rows (the last one shorter)."""
    import pyarrow as pa

    held: list[pa.Table] = []
    n = 0
    for table in tables:
        held.append(table)
        n += table.num_rows
        if n >= rows:
            yield pa.concat_tables(held)
            held, n = [], 0
    if held:
        yield pa.concat_tables(held)


def write_csv(tables: Iterable[pa.Table], columns: list[str], units: Mapping[str, str],
              out: IO[str]) -> int:
    """Stream tables as one CSV text to ``out`` (units in the header as :func:`to_csv`
    writes them); returns the rows written.  The header is written first, also without
    rows."""
    header = [csv_column_name(str(c), units.get(c)) for c in columns]
    out.write(pd.DataFrame(columns=header).to_csv(index=False))
    n = 0
    for table in _chunks(tables, CSV_CHUNK_ROWS):
        out.write(_frame(table).to_csv(index=False, header=False, float_format=None))
        n += table.num_rows
    return n


def write_json(tables: Iterable[pa.Table], out: IO[str]) -> int:
    """Stream tables as one JSON array of records to ``out``, the text of
    :func:`drillctl.terminal.print_json` of :func:`records` of the whole frame (two-space
    indents, one record after the other); returns the rows written."""
    import json

    n = 0
    for table in tables:
        for rec in records(_frame(table)):
            body = json.dumps(rec, indent=2, allow_nan=False, default=_json_default)
            out.write(("[\n" if n == 0 else ",\n") + "\n".join(
                "  " + line for line in body.splitlines()))
            n += 1
    out.write("[]\n" if n == 0 else "\n]\n")
    return n


def _json_default(v):
    return v.item() if isinstance(v, np.generic) else str(v)


def timeseries_format(path: str | Path) -> str:
    """``"parquet"`` or ``"csv"`` from a time-series file's suffix.

    Raises
    ------
    SpecError
        For any other suffix (nothing is written).
    """
    suffix = Path(path).suffix.lower()
    if suffix not in TIMESERIES_FORMATS:
        raise SpecError(f"cannot write a time series to {str(path)!r}: expected a file ending "
                        f"in {', '.join(TIMESERIES_FORMATS)}", key="--out")
    return TIMESERIES_FORMATS[suffix]
