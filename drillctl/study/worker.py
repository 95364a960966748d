"""The worker side of a study run: simulate a batch, reduce it to rows, encode its series.

Kept light on purpose: a worker process imports this module (and the kernels) only, not the
spec loader or the design samplers, and receives a :class:`BatchContext` (what the rows need
of the study) with each batch instead of the whole study.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pyarrow as pa

from ..scenario import Scenario, Storage
from ..simulate import BatchResult, simulate_batch
from ..stability.run_margins import margin_columns
from ..store.parquet import encode_timeseries


@dataclass(frozen=True)
class RunPoint:
    """The design point of a run, as plain data (a worker needs no design machinery).

    Fields as :class:`drillctl.study.points.DesignPoint`: ``index = grid_index * n_samples +
    sample_index``, the run's seed, and ``values`` ((dotted key, value) in the parameter's
    unit).
    """

    index: int
    grid_index: int
    sample_index: int
    seed: int
    values: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class PlannedRun:
    """One run of a study: its design point, resolved scenario and content id."""

    point: RunPoint
    scenario: Scenario
    run_id: str


@dataclass(frozen=True)
class BatchContext:
    """What a worker needs of the study to turn a batch into rows.

    Attributes
    ----------
    study_id : str
    param_keys : tuple of str
        Design parameters, one column each (dotted keys), in design order.
    storage : Storage
        Which time series are kept.
    include_drop_rate : bool
        Linearised drop-rate pole in the inclination-loop margins.
    units : mapping
        Column -> unit, for the timeseries part's field metadata.
    """

    study_id: str
    param_keys: tuple[str, ...]
    storage: Storage
    include_drop_rate: bool
    units: Mapping[str, str]


def _param_columns(ctx: BatchContext, runs: Sequence[PlannedRun]) -> dict[str, list]:
    cols: dict[str, list] = {k: [] for k in ctx.param_keys}
    for r in runs:
        vals = dict(r.point.values)
        for k in cols:
            cols[k].append(vals.get(k))
    return cols


def _rows(ctx: BatchContext, runs: Sequence[PlannedRun], res: BatchResult | None,
          status: Sequence[str], message: Sequence[str], wall_s: float) -> pd.DataFrame:
    n = len(runs)
    df = pd.DataFrame(
        {
            "run_id": [r.run_id for r in runs],
            "point_index": np.array([r.point.index for r in runs], dtype=np.int64),
            "grid_index": np.array([r.point.grid_index for r in runs], dtype=np.int64),
            "sample_index": np.array([r.point.sample_index for r in runs], dtype=np.int64),
            **_param_columns(ctx, runs),
            "model": [r.scenario.model for r in runs],
            "controller": [r.scenario.controller.kind for r in runs],
            "compensator": [r.scenario.controller.compensator for r in runs],
            "gain_basis": [r.scenario.controller.gain_basis for r in runs],
            "delay_min": [r.scenario.tool.delay0_min for r in runs],
            "rop_ft_per_hr": [r.scenario.tool.rop_ft_per_min * 60.0 for r in runs],
            "inc0_deg": [np.degrees(r.scenario.initial.inc_rad) for r in runs],
            "seed": np.array([r.point.seed for r in runs], dtype=np.int64),
            "status": list(status),
            "message": list(message),
            "wall_time_s": np.full(n, wall_s / max(n, 1)),
        }
    )
    if res is not None:
        for k, v in res.metrics.items():
            df[k] = v
    return df


def _timeseries(ctx: BatchContext, runs: Sequence[PlannedRun], res: BatchResult,
                status: Sequence[str]):
    """The time series to keep, as an Arrow table with a ``run_id`` column (no pandas: this
    is the bulk of what a batch stores)."""
    keep = [i for i, r in enumerate(runs) if ctx.storage.keep(r.point.index, status[i])]
    if not keep:
        return None
    run, cols = res.timeseries_arrays(keep)
    ids = pa.array([r.run_id for r in runs], pa.string())
    run_id = pa.DictionaryArray.from_arrays(pa.array(run.astype(np.int32)), ids)
    return pa.table({"run_id": run_id.cast(pa.string()), **cols})


def _simulate_rows(
    ctx: BatchContext, runs: Sequence[PlannedRun]
) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """Simulate a batch: the runs rows and the time-series frame to store.  A batch whose
    kernel raises is retried run by run; a run that still raises is a ``failed`` row."""
    t0 = time.perf_counter()
    try:
        res = simulate_batch([r.scenario for r in runs])
    except Exception:  # noqa: BLE001 - isolate the failing run(s), record, go on
        if len(runs) == 1:
            msg = traceback.format_exc(limit=3).strip().splitlines()[-1]
            return _rows(ctx, runs, None, ["failed"], [msg], time.perf_counter() - t0), None
        parts = [_simulate_rows(ctx, [r]) for r in runs]
        rows = pd.concat([p[0] for p in parts], ignore_index=True)
        ts = [p[1] for p in parts if p[1] is not None]
        return rows, (pa.concat_tables(ts) if ts else None)
    margins = margin_columns([r.scenario for r in runs], ctx.include_drop_rate)
    wall = time.perf_counter() - t0
    status = [str(s) for s in res.status]
    message = ["" if s == "ok" else "state non-finite or error beyond solver.error_bound"
               for s in status]
    rows = _rows(ctx, runs, res, status, message, wall)
    rows["kernel_time_s"] = res.kernel_s / len(runs)
    for k, v in margins.items():
        rows[k] = v
    return rows, _timeseries(ctx, runs, res, status)


def run_batch(ctx: BatchContext, runs: Sequence[PlannedRun]):
    """Worker side: simulate a batch and encode its time series as Parquet bytes (the
    expensive part of storing them), so the parent only writes files.

    Returns
    -------
    rows : DataFrame
    timeseries : EncodedTimeseries or None
    """
    rows, ts = _simulate_rows(ctx, runs)
    if ts is not None:
        ts = encode_timeseries(ctx.study_id, ts, ctx.units)
    return rows, ts
