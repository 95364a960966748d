"""A batch of runs encoded for the run database: validated and written to Parquet bytes.

Storing a batch is mostly encoding: converting the runs rows and the time series to Arrow
and compressing them (zstd).  :func:`encode_batch` does all of it, with every check
:meth:`~drillctl.store.db.RunDatabase.write_batch` makes, so that a study's workers (threads,
processes or dask workers) encode their own batches in parallel and the parent only writes
bytes (:meth:`~drillctl.store.db.RunDatabase.write_encoded`): no pandas or Arrow work on the
parent's side, and compressed parts instead of frames sent back from remote workers.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Mapping
from typing import TYPE_CHECKING

import pyarrow as pa
import pyarrow.compute as pc

from drillctl.errors import StoreError
from drillctl.schema import RUNS

from .formats import stamp
from .ids import check_study_id
from .parquet import (
    arrow_with_study_and_units,
    check_run_ids,
    encode_table,
    with_study_and_units,
)
from .parts import add_counts

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


@dataclasses.dataclass(frozen=True)
class EncodedBatch:
    """The two Parquet parts of a batch, as bytes (see :func:`encode_batch`).

    Attributes
    ----------
    study_id : str
    run_ids : tuple of str
        The batch's runs, in row order.
    runs : bytes
        The runs part (the commit record of the batch).
    timeseries : bytes or None
        The timeseries part (None: no time series kept for this batch).
    """

    study_id: str
    run_ids: tuple[str, ...]
    runs: bytes
    timeseries: bytes | None

    def __len__(self) -> int:
        return len(self.run_ids)


def _timeseries_table(study_id: str, timeseries: pd.DataFrame | pa.Table,
                      units: Mapping[str, str]) -> tuple[pa.Table, set[str], set[str]]:
    """The timeseries part's table, its run ids and its columns (checked)."""
    if isinstance(timeseries, pa.Table):
        names = timeseries.column_names
        if "run_id" not in names or "t_min" not in names or "study_id" in names:
            raise StoreError("timeseries: run_id and t_min columns are required, no study_id")
        if timeseries.column("run_id").null_count:
            raise StoreError("timeseries: run_id has missing values")
        ids = set(pc.unique(timeseries.column("run_id")).to_pylist())
        return arrow_with_study_and_units(timeseries, study_id, units), ids, set(names)
    check_run_ids(timeseries, "timeseries")
    if "t_min" not in timeseries.columns:
        raise StoreError("timeseries: a t_min column is required")
    table = with_study_and_units(timeseries, study_id, units, "timeseries")
    return table, set(timeseries["run_id"].unique()), set(timeseries.columns)


def _runs_table(study_id: str, runs: pd.DataFrame | pa.Table,
                units: Mapping[str, str]) -> tuple[pa.Table, tuple[str, ...], set[str]]:
    """The runs part's table, its run ids (in row order) and its columns (checked)."""
    if isinstance(runs, pa.Table):
        names = runs.column_names
        if "run_id" not in names or "study_id" in names:
            raise StoreError("runs: a run_id column is required, no study_id")
        if runs.column("run_id").null_count:
            raise StoreError("runs: run_id has missing values")
        _check_declared(runs)
        run_ids = tuple(runs.column("run_id").to_pylist())
    else:
        check_run_ids(runs, "runs")
        names = list(runs.columns)
        run_ids = tuple(runs["run_id"])
    if len(set(run_ids)) != len(run_ids):
        dup = sorted(r for r, k in Counter(run_ids).items() if k > 1)[:5]
        raise StoreError(f"runs: run_id must be unique within a batch, repeated: {dup}")
    table = (arrow_with_study_and_units(runs, study_id, units) if isinstance(runs, pa.Table)
             else with_study_and_units(runs, study_id, units, "runs"))
    return table, run_ids, set(names) | {"study_id"}


def _check_declared(table: pa.Table) -> None:
    """Every column :mod:`drillctl.schema` declares has its declared type (so parts of any
    study read together without type conflicts)."""
    for field in table.schema:
        col = _DECLARED.get(field.name)
        if col is not None and _logical(field.type) != _logical(col.arrow_type):
            raise StoreError(f"runs: column {field.name!r} is {field.type}, the schema "
                             f"declares {col.arrow_type} (drillctl.schema)")


_DECLARED = {c.name: c for c in RUNS}


def _logical(t: pa.DataType) -> pa.DataType:
    """string and large_string are one logical type (every reader unifies them)."""
    return pa.string() if pa.types.is_large_string(t) else t


def encode_batch(
    study_id: str,
    runs: pd.DataFrame,
    timeseries: pd.DataFrame | pa.Table | None,
    units: Mapping[str, str],
) -> EncodedBatch:
    """Check and encode a batch of runs and their time series.

    Parameters
    ----------
    study_id : str
    runs : DataFrame or Arrow table
        One row per run; a ``run_id`` column (unique in the batch) is required.  A
        frame's ``study_id`` column is optional (it must then equal ``study_id``); an Arrow
        table (what a study's workers build) has none, and its columns declared in
        :data:`drillctl.schema.RUNS` must have the declared types.
    timeseries : DataFrame, Arrow table or None
        Long format with ``run_id`` and ``t_min`` columns; its run ids must be in ``runs``.
        An Arrow table needs a string ``run_id`` column and no ``study_id``.
    units : mapping
        Column -> unit for columns of ``runs`` and ``timeseries``; stored in the Arrow field
        metadata (key ``b"unit"``).

    Returns
    -------
    EncodedBatch

    Raises
    ------
    StoreError
        For an invalid study id, missing or repeated run ids, time series of runs not in the
        batch, or units of columns that are not there.
    """
    sid = check_study_id(study_id)
    runs_table, run_ids, known_cols = _runs_table(sid, runs, units)
    ts_table = None
    if timeseries is not None:
        ts_table, ts_ids, ts_cols = _timeseries_table(sid, timeseries, units)
        extra = ts_ids - set(run_ids)
        if extra:
            raise StoreError(
                f"timeseries: run_id(s) not in this batch's runs: {sorted(extra)[:5]}"
            )
        known_cols |= ts_cols
    stray = sorted(set(units) - known_cols)
    if stray:
        raise StoreError(f"units given for unknown column(s): {', '.join(stray)}")
    # the footer counts its runs per status and controller (what `runs list` adds up)
    return EncodedBatch(sid, run_ids, encode_table(stamp(add_counts(runs_table))),
                        None if ts_table is None else encode_table(stamp(ts_table)))
