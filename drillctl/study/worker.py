"""The worker side of a study run: a slice of the design -> kernel -> rows -> encoded parts.

A worker receives a :class:`~drillctl.study.columns.RunBatch` (the design rows of the batch
as arrays, their run ids, and the few resolved groups they belong to) and a
:class:`BatchContext` (what the rows need of the study).  It packs the kernel arrays
straight from the columns (:func:`drillctl.study.columns.pack_rows`: no scenario per run,
no strings, no parsing),
runs the model's kernel once per model and solver (:mod:`drillctl.kernels.registry`),
computes metrics and loop margins over the batch, builds the runs rows by
:mod:`drillctl.schema` straight to Arrow and encodes both Parquet parts, so the parent only
writes bytes.  Kept light on purpose: a worker process imports this module and the kernels,
not the spec loader or the samplers.
"""

from __future__ import annotations

import time
import traceback
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import pyarrow as pa

from .. import schema
from ..acceptance import Criterion, acceptance_columns
from ..kernels.registry import kernel
from ..run_status import FAILED, OK
from ..scenario import Storage
from ..simulate import BatchResult, simulate_packed
from ..stability.design_margins import design_margins
from ..stability.run_margins import (
    attitude_margin_columns,
    attitude_margin_columns_of,
    batch_points,
)
from ..store.batch import EncodedBatch, encode_batch
from ..wellpath.positioning import Positioning
from .columns import Layout, RunBatch, margin_inputs, pack_rows, parameter_columns, run_scenario

_DIVERGED = "state non-finite or error beyond solver.error_bound"
_RUNS_NAMES = frozenset(c.name for c in schema.RUNS)
_RUN_ID = schema.TIMESERIES[0].arrow_type  # the runs table's run_id type


@dataclass(frozen=True)
class BatchContext:
    """What a worker needs of the study to turn a batch into rows.

    Attributes
    ----------
    study_id : str
    layout : Layout
        How the continuous design columns land in the kernel arrays.
    storage : Storage
        Which time series are kept.
    include_drop_rate : bool
        Linearised drop-rate pole in the inclination-loop margins.
    units : mapping
        Column -> unit, for the parts' field metadata.
    criteria : tuple of Criterion
        ``[criteria]``: every run's ``accepted`` and ``failed_criteria``.
    """

    study_id: str
    layout: Layout
    storage: Storage
    include_drop_rate: bool
    units: Mapping[str, str]
    criteria: tuple[Criterion, ...] = ()


def _table(ctx: BatchContext, b: RunBatch, cols: Mapping[str, object]) -> pa.Table:
    """The runs rows of a batch by the schema (the same columns in every study); a
    declared column the batch has no values for is null (a failed run has no metrics).
    NaN is stored as null.

    Raises
    ------
    ValueError
        For a column the schema does not declare (a misspelt name would otherwise store
        nulls under the declared one).
    """
    n = len(b)
    data = {"run_id": b.run_id, "point_index": b.rows.index, "grid_index": b.rows.grid_index,
            "sample_index": b.rows.sample_index, "seed": b.rows.seed, **cols}
    unknown = sorted(set(data) - _RUNS_NAMES)
    if unknown:
        raise ValueError(f"runs columns not declared in drillctl.schema.RUNS: "
                         f"{', '.join(unknown)}")
    fields, arrays = [], []
    for c in schema.RUNS:
        v = data.get(c.name)
        fields.append(pa.field(c.name, c.arrow_type))
        arrays.append(pa.nulls(n, c.arrow_type) if v is None
                      else pa.array(v, type=c.arrow_type, from_pandas=True))
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def _timeseries(ctx: BatchContext, b: RunBatch, res: BatchResult, status) -> pa.Table | None:
    """The time series to keep, as an Arrow table with a ``run_id`` column."""
    index = b.rows.index
    keep = [i for i in range(len(b)) if ctx.storage.keep(int(index[i]), status[i])]
    if not keep:
        return None
    run, cols = res.timeseries_arrays(keep)
    ids = pa.array(b.run_id.tolist(), _RUN_ID)
    run_id = pa.DictionaryArray.from_arrays(pa.array(run.astype(np.int32)), ids)
    return pa.table({"run_id": run_id.cast(_RUN_ID), **cols})


def _simulate_part(ctx: BatchContext, b: RunBatch, solver, steps: np.ndarray
                   ) -> tuple[pa.Table, pa.Table | None]:
    """Simulate runs that share model and solver but for their steps ``steps`` [min] (one
    kernel call per step).  A batch that raises is retried run by run; a run that still
    raises is a ``failed`` row."""
    t0 = time.perf_counter()
    try:
        pk, drop, turn = pack_rows(ctx.layout, list(b.groups), b.group_of, b.values,
                                   b.rows.seed)
        first = b.groups[b.group_of[0]].scenario
        plans = [g.scenario.plan for g in b.groups]
        located = [Positioning.of(g.scenario) for g in b.groups]
        of = b.group_of.tolist()
        res = _simulate(ctx, first.model, solver, pk, [plans[g] for g in of], steps,
                        [located[g] for g in of])
    except Exception:  # noqa: BLE001 - isolate the failing run(s), record, go on
        if len(b) == 1:
            msg = traceback.format_exc(limit=3).strip().splitlines()[-1]
            cols = {**_parameters(ctx, b), "status": [FAILED], "message": [msg],
                    "wall_time_s": [time.perf_counter() - t0],
                    **acceptance_columns(ctx.criteria, {}, [FAILED])}
            return _table(ctx, b, cols), None
        parts = [_simulate_part(ctx, b.take(np.array([i])), solver, steps[i:i + 1])
                 for i in range(len(b))]
        ts = [p[1] for p in parts if p[1] is not None]
        return pa.concat_tables([p[0] for p in parts]), (pa.concat_tables(ts) if ts else None)
    margins = _margins(ctx, b, pk, drop, turn)
    wall = time.perf_counter() - t0
    status = [str(s) for s in res.status]
    cols = {
        **stored_parameters(ctx, b, pk, drop, turn),
        "step_min": steps,
        "status": status,
        "message": ["" if s == OK else _DIVERGED for s in status],
        "wall_time_s": np.full(len(b), wall / len(b)),
        "kernel_time_s": np.full(len(b), res.kernel_s / len(b)),
        **res.metrics,
        **margins,
    }
    cols.update(acceptance_columns(ctx.criteria, cols, status))
    return _table(ctx, b, cols), _timeseries(ctx, b, res, status)


@dataclass(frozen=True)
class _Reduced:
    """What a part's rows need of its simulation: each run's status and metrics, and the
    kernel time (:class:`~drillctl.simulate.BatchResult` without the records)."""

    status: np.ndarray
    metrics: dict
    kernel_s: float


def _simulate(ctx: BatchContext, model: str, solver, pk, plans, steps: np.ndarray,
              positioning):
    """:func:`~drillctl.simulate.simulate_packed` of a part (``positioning``: each run's
    survey, target zone and offset wells).  With several steps and no time
    series to keep, one call per step, each step's records reduced to metrics before the
    next step runs: the part's records are never held whole in run order (half the memory
    of a batch), and each run's metrics are the same (computed run by run)."""
    distinct = np.unique(steps)
    if len(distinct) == 1 or ctx.storage.timeseries != "none":
        return simulate_packed(model, solver, pk, plans, steps_min=steps,
                               positioning=positioning)
    status = np.empty(len(pk), dtype=object)
    metrics: dict[str, np.ndarray] = {}
    kernel_s = 0.0
    for h in distinct.tolist():
        rows = np.flatnonzero(steps == h)
        res = simulate_packed(model, solver, pk.take(rows), [plans[i] for i in rows],
                              steps_min=steps[rows],
                              positioning=[positioning[i] for i in rows])
        status[rows] = res.status
        for k, v in res.metrics.items():
            v = np.asarray(v)
            metrics.setdefault(k, np.empty(len(pk), dtype=v.dtype))[rows] = v
        kernel_s += res.kernel_s
    return _Reduced(status, metrics, kernel_s)


def stored_parameters(ctx: BatchContext, b: RunBatch, pk, drop, turn) -> dict:
    """The parameter columns a batch stores (:func:`~drillctl.study.columns.
    parameter_columns` of its kernel arrays ``pk`` and base formation rates), the design
    values in their columns' units from the values as drawn or written (a value in its
    column's own unit is stored exactly)."""
    lay = ctx.layout
    design = {p.key: np.asarray(b.rows.values[p.key], dtype=np.float64) * f
              for p, f in zip(lay.continuous, lay.stored_factors, strict=True)}
    return parameter_columns(pk, list(b.groups), b.group_of, drop, turn, design)


def _parameters(ctx: BatchContext, b: RunBatch) -> dict:
    """The parameter columns of a failed run (none when even its arrays cannot be packed):
    the row says which design point failed."""
    try:
        pk, drop, turn = pack_rows(ctx.layout, list(b.groups), b.group_of, b.values,
                                   b.rows.seed)
        return stored_parameters(ctx, b, pk, drop, turn)
    except Exception:  # noqa: BLE001 - the run is recorded as failed either way
        return {}


def _margins(ctx: BatchContext, b: RunBatch, pk, drop, turn) -> dict:
    """Loop margins of a batch from its arrays; runs of depth-domain or Smith-predictor
    groups (their own loops) through :func:`margin_columns` on their scenarios."""
    groups = list(b.groups)
    cols = attitude_margin_columns(**margin_inputs(pk, groups, b.group_of, drop),
                                   include_drop_rate=ctx.include_drop_rate)
    special = np.array([g.scenario.controller.domain != "time"
                        or g.scenario.controller.predictor != "none" for g in groups])
    rows = np.flatnonzero(special[b.group_of])
    if len(rows):
        scens = [run_scenario(groups[b.group_of[i]].scenario, ctx.layout, pk, int(i),
                              float(drop[i]), float(turn[i]), int(b.rows.seed[i]))
                 for i in rows]
        for k, v in attitude_margin_columns_of(scens, ctx.include_drop_rate).items():
            cols[k] = np.array(cols[k], copy=True)
            cols[k][rows] = v
    # the loops as they run (surveys, guidance, along the ROP schedule and the inclination)
    points = batch_points(pk, [g.scenario for g in groups], b.group_of, drop,
                          ctx.include_drop_rate)
    cols.update(design_margins(points).columns())
    return cols


def _steps(ctx: BatchContext, b: RunBatch) -> np.ndarray:
    """Each run's step [min]: its group's, or with ``step = "auto"`` the step chosen for the
    run's own values (:func:`drillctl.stepsize.steps_for_rows` over the batch's kernel
    arrays: loop bandwidth, delay, ...)."""
    solvers = [g.scenario.solver for g in b.groups]
    steps = np.array([sv.step_min for sv in solvers])[b.group_of]
    auto = dict.fromkeys(sv for sv in solvers if sv.tolerance_rad is not None)
    if auto:
        from ..stepsize import steps_for_rows

        pk, _, _ = pack_rows(ctx.layout, list(b.groups), b.group_of, b.values, b.rows.seed)
        for sv in auto:
            rows = np.flatnonzero(np.array([s == sv for s in solvers])[b.group_of])
            steps[rows] = steps_for_rows(pk if len(rows) == len(b) else pk.take(rows),
                                         sv.duration_min, sv.record_every_min, sv.tolerance_rad)
    return steps


def _simulate_rows(ctx: BatchContext, b: RunBatch) -> tuple[pa.Table, pa.Table | None]:
    """The batch's rows and time series: one part per model, solver settings but for the
    step, and record count (one kernel call per step in a part)."""
    steps = _steps(ctx, b)
    # the distinct (group, step) pairs, from the arrays (a solver hashed per pair, not per
    # run), in order of first appearance
    step_values, step_of = np.unique(steps, return_inverse=True)
    pairs, first, pair_of = np.unique(b.group_of.astype(np.int64) * len(step_values) + step_of,
                                      return_index=True, return_inverse=True)
    part_ids: dict = {}
    part_of_pair = np.empty(len(pairs), dtype=np.int64)
    for p in np.argsort(first).tolist():
        code = int(pairs[p])
        g, j = divmod(code, len(step_values))
        sc = b.groups[g].scenario
        h = float(step_values[j])
        key = (sc.model, replace(sc.solver, step_min=0.0),
               kernel(sc.model).n_records(replace(sc.solver, step_min=h)))
        part_of_pair[p] = part_ids.setdefault(key, len(part_ids))
    if len(part_ids) == 1:
        return _simulate_part(ctx, b, b.groups[0].scenario.solver, steps)
    kid = part_of_pair[pair_of]
    parts = []
    for k in range(len(part_ids)):
        sel = np.flatnonzero(kid == k)
        sub = b.take(sel)
        parts.append(_simulate_part(ctx, sub, sub.groups[sub.group_of[0]].scenario.solver,
                                    steps[sel]))
    ts = [p[1] for p in parts if p[1] is not None]
    return pa.concat_tables([p[0] for p in parts]), (pa.concat_tables(ts) if ts else None)


@dataclass(frozen=True)
class BatchOutcome:
    """What a worker sends back for a batch.

    Attributes
    ----------
    counts : mapping
        Runs per status (:data:`drillctl.run_status.STATUSES`).
    kernel_s : float
        Kernel time of the batch [s].
    encoded : EncodedBatch
        The batch's runs and time series, encoded for the database.
    """

    counts: Mapping[str, int]
    kernel_s: float
    encoded: EncodedBatch

    def __len__(self) -> int:
        return len(self.encoded)


def batch_rows(ctx: BatchContext, batch: RunBatch) -> pa.Table:
    """Worker side, in memory: the runs rows of a batch as :func:`run_batch` stores them (its
    time series as ``ctx.storage`` keeps them, not returned); what ``drillctl tune``
    evaluates a candidate with."""
    return _simulate_rows(ctx, batch)[0]


def run_batch(ctx: BatchContext, batch: RunBatch) -> BatchOutcome:
    """Worker side: simulate a batch and encode it for the database (the expensive part of
    storing it: Arrow conversion and compression), so the parent only writes files."""
    rows, ts = _simulate_rows(ctx, batch)
    columns = set(rows.column_names) | (set(ts.column_names) if ts is not None else set())
    units = {k: v for k, v in ctx.units.items() if k in columns}
    kernel_s = float(np.nansum(rows.column("kernel_time_s").to_numpy(zero_copy_only=False)))
    return BatchOutcome(dict(Counter(rows.column("status").to_pylist())), kernel_s,
                        encode_batch(ctx.study_id, rows, ts, units))
