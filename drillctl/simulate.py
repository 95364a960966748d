"""Front door for a batch of scenarios: pack into arrays, run the kernel, reduce to metrics.

:func:`simulate_batch` takes scenarios that share model and solver settings (the study
runner groups them so), packs them into the arrays of :mod:`drillctl.kernels.layout`
(:func:`drillctl.packing.pack`), calls the model's compiled kernel once for the whole batch
(:func:`simulate_packed`, which the study workers call with arrays packed from design
columns) and returns a :class:`BatchResult`.
A run whose state goes non-finite or whose error exceeds ``solver.error_bound_rad`` is a
*diverged* result, not an exception.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from . import metrics as M
from .constants import factor
from .errors import SimulationError
from .kernels import layout as L
from .kernels.registry import kernel
from .packing import Packed, pack
from .run_status import DIVERGED, OK
from .scenario import Scenario
from .schema import TIMESERIES

STATUS_NAMES = {L.STATUS_OK: OK, L.STATUS_DIVERGED: DIVERGED}

@dataclass(frozen=True)
class BatchResult:
    """Results of one batch.

    Attributes
    ----------
    t_min : ndarray [m]
        Record times [min].
    rec : ndarray [n, m, layout.N_SIGNALS]
        Recorded signals (layout.S_*; NaN after divergence).
    status : ndarray of str [n]
        "ok" | "diverged".
    saturated_share : ndarray [n]
        Share of steps (LFM) or cycles (HFM) whose curvature demand exceeded K_dls.
    metrics : dict of ndarray [n]
        :func:`drillctl.metrics.batch_metrics` plus ``saturated_share`` and ``max_duty``.
    kernel_s : float
        Wall time of the kernel call [s].
    target_rad : ndarray [n, 2] or [n, m, 2] or None
        Inclination and azimuth references [rad] (time-series columns ``*_target_rad`` and
        ``*_error_rad``): the targets, or for plan-following runs the plan's attitude at the
        bit's depth plus the look-ahead at every record.
    plan_distance_ft : ndarray [n, m] or None
        3-D distance from the bit to the plan at every record (NaN without a plan).
    surveyed_ft : ndarray [n, m, 3] or None
        The bit's known position (TVD, north, east) at every record: the surveyed path
        projected to the bit (:mod:`drillctl.wellpath.surveyed`; NaN without survey).
    separation_factor : ndarray [n, m] or None
        The separation factor against the offset wells at every record (NaN without).
    """

    t_min: np.ndarray
    rec: np.ndarray
    status: np.ndarray
    saturated_share: np.ndarray
    metrics: dict
    kernel_s: float
    target_rad: np.ndarray | None = None
    plan_distance_ft: np.ndarray | None = None
    surveyed_ft: np.ndarray | None = None
    separation_factor: np.ndarray | None = None

    def __len__(self) -> int:
        return self.rec.shape[0]

    def timeseries_frame(self, i: int) -> pd.DataFrame:
        """Time series of run ``i`` with the documented column names and units."""
        return self.timeseries_long([i]).drop(columns="run")

    def timeseries_long(self, runs) -> pd.DataFrame:
        """Time series of several runs in long format (column ``run``: index in the batch),
        rows after a divergence dropped; columns and units of :data:`TIMESERIES_UNITS`."""
        run, cols = self.timeseries_arrays(runs)
        return pd.DataFrame({"run": run, **cols})

    def timeseries_arrays(self, runs) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """As :meth:`timeseries_long`, as plain arrays: (run index per row, columns in the
        order of :data:`drillctl.schema.TIMESERIES`)."""
        idx = np.asarray(runs, dtype=np.int64)
        every = len(idx) == len(self) and np.array_equal(idx, np.arange(len(self)))
        m = self.rec.shape[1]
        r = (self.rec if every else self.rec[idx]).reshape(-1, self.rec.shape[2])
        run = np.repeat(idx, m)
        keep = np.isfinite(r[:, L.S_T])
        kept = keep.all()
        if not kept:
            r, run = r[keep], run[keep]
        c = np.ascontiguousarray(r.T)  # one copy; each signal a contiguous row
        cols = {col.name: _recorded(col, c[col.signal[0]]) for col in _RECORDED}

        def per_row(per_run_grid: np.ndarray) -> np.ndarray:
            """[runs, m] values on the record grid -> one value per kept row."""
            flat = per_run_grid.reshape(-1)
            return flat if kept else flat[keep]

        if self.target_rad is not None:
            for ch, name in ((0, "inc"), (1, "azi")):
                if self.target_rad.ndim == 3:  # a reference per record (plan following)
                    tgt = per_row(self.target_rad[idx, :, ch])
                else:
                    tgt = per_row(np.repeat(self.target_rad[idx, ch], m))
                cols[f"{name}_target_rad"] = tgt
                cols[f"{name}_error_rad"] = tgt - cols[f"{name}_rad"]
        def grid(values, per_record=()):
            """[n, m, ...] values of the batch -> the kept rows (NaN without values)."""
            if values is None:
                values = np.full(self.rec.shape[:2] + per_record, np.nan)
            v = (values if every else values[idx]).reshape((-1,) + per_record)
            return v if kept else v[keep]

        cols["plan_distance_ft"] = grid(self.plan_distance_ft)
        known = grid(self.surveyed_ft, (3,))
        for j, name in enumerate(("surveyed_tvd_ft", "surveyed_north_ft", "surveyed_east_ft")):
            cols[name] = np.ascontiguousarray(known[:, j])
        cols["separation_factor"] = grid(self.separation_factor)
        return run, {c.name: cols[c.name] for c in TIMESERIES if c.name in cols}


#: Units of the time-series columns (Parquet field metadata), from :mod:`drillctl.schema`.
TIMESERIES_UNITS = {c.name: c.unit for c in TIMESERIES if c.name != "run_id"}
#: The time-series columns the kernels record (:attr:`drillctl.schema.Column.signal`).
_RECORDED = tuple(c for c in TIMESERIES if c.signal is not None)


def _recorded(col, values: np.ndarray) -> np.ndarray:
    """A recorded signal as its column stores it: converted from the unit recorded
    (:func:`drillctl.constants.factor`), an int8 column with -1 for a missing record."""
    if col.dtype == "int8":
        return np.nan_to_num(values, nan=-1.0).astype(np.int8)
    f = factor(col.signal[1], col.unit)
    return values if f == 1.0 else values * f


def _check_homogeneous(scenarios: Sequence[Scenario]) -> None:
    if not scenarios:
        raise SimulationError("empty batch")
    m, solver = scenarios[0].model, scenarios[0].solver
    for s in scenarios:
        if s.model != m or s.solver != solver:
            raise SimulationError("a batch must share model and solver settings")


def simulate_batch(scenarios: Sequence[Scenario]) -> BatchResult:
    """Simulate scenarios sharing model and solver with one kernel call.

    Parameters
    ----------
    scenarios : sequence of Scenario
        Same ``model`` ("lfm" or "hfm") and identical ``solver``.

    Returns
    -------
    BatchResult
    """
    _check_homogeneous(scenarios)
    s0 = scenarios[0]
    from .wellpath.positioning import Positioning

    return simulate_packed(s0.model, s0.solver, pack(scenarios), [s.plan for s in scenarios],
                           positioning=[Positioning.of(s) for s in scenarios])


def simulate_packed(model: str, solver, packed: Packed, plans: Sequence | None = None,
                    steps_min: np.ndarray | None = None,
                    positioning: Sequence | None = None) -> BatchResult:
    """Simulate a packed batch (one kernel call per step) and reduce it to metrics.

    Parameters
    ----------
    model : str
        A model of :data:`drillctl.kernels.registry.KERNELS`.
    solver : Solver
        The batch's solver settings.
    packed : Packed
        The runs; targets and initial attitudes are read from its params.
    plans : sequence of WellPlan or None [n], optional
        The plan each run follows (None: none), for the plan metrics; the plan tables in
        ``packed`` are what the kernel follows.
    steps_min : float64 ndarray [n], optional
        Each run's step [min] in place of ``solver.step_min`` (the automatic steps of a
        study's runs): one kernel call per distinct step, the records put back in run
        order.  The steps must give the runs the same record times.
    positioning : sequence of Positioning or None [n], optional
        Each run's survey, target zone and offset wells
        (:class:`drillctl.wellpath.positioning.Positioning`), for the position results
        (:func:`drillctl.wellpath.positioning.batch_positions`: surveyed path, survey
        errors, target zone, separation factor; NaN without).
    """
    try:
        k = kernel(model)
    except KeyError as exc:
        raise SimulationError(exc.args[0]) from None
    t0 = time.perf_counter()
    if steps_min is None:
        rec, status, sat_share, stations = k.run(packed.arrays, solver, packed.draws)
        t_min = k.record_times_min(solver)
    else:
        rec, status, sat_share, stations, t_min = _run_per_step(k, solver, packed, steps_min)
    kernel_s = time.perf_counter() - t0
    p = packed.params
    met = M.batch_metrics(t_min, rec, p[:, [L.R_INC, L.R_AZI]], p[:, [L.INC0, L.AZI0]])
    met["saturated_share"] = sat_share
    met["final_md_ft"] = final_md_ft(rec)
    met["max_duty"] = M.max_duty(rec, p[:, L.KDLS])
    plans = plans if plans is not None else [None] * len(packed)
    plan_dist = _wellpath_metrics(plans, rec, met)
    from .wellpath.positioning import batch_positions  # numpy, scipy only

    located = batch_positions(t_min, rec, packed,
                              positioning if positioning is not None else [None] * len(packed),
                              plans, measured=stations)
    met.update(located.columns)
    names = np.array([STATUS_NAMES[int(x)] for x in status], dtype=object)
    return BatchResult(t_min, rec, names, sat_share, met, kernel_s,
                       target_rad=_references(p, rec, plans), plan_distance_ft=plan_dist,
                       surveyed_ft=located.surveyed_ft,
                       separation_factor=located.separation_factor)


def _run_per_step(k, solver, packed: Packed, steps_min: np.ndarray):
    """The kernel on the runs of each distinct step, results in run order."""
    steps, call_of = np.unique(steps_min, return_inverse=True)
    if len(steps) == 1:
        sv = solver if steps[0] == solver.step_min else replace(solver, step_min=steps[0])
        return (*k.run(packed.arrays, sv, packed.draws), k.record_times_min(sv))
    t_min = None
    out = None
    for j, h in enumerate(steps.tolist()):
        rows = np.flatnonzero(call_of == j)
        sv = replace(solver, step_min=h)
        times = k.record_times_min(sv)
        if t_min is None:
            t_min = times
        elif not np.array_equal(times, t_min):
            raise SimulationError("the runs' steps give them different record times")
        sub = packed.take(rows)
        part = k.run(sub.arrays, sv, sub.draws)
        if out is None:
            n = len(packed)
            out = [None if a is None else np.empty((n, *a.shape[1:]), dtype=a.dtype)
                   for a in part]
        for full, a in zip(out, part, strict=True):
            if full is not None:
                full[rows] = a
    rec, status, sat_share, stations = out
    return rec, status, sat_share, stations, t_min


def _references(p: np.ndarray, rec: np.ndarray, plans: Sequence) -> np.ndarray:
    """The attitude reference of each run [rad]: its target, [n, 2]; with a plan, the plan's
    attitude at the bit's recorded depth plus the look-ahead at every record (azimuth on the
    run's branch, ``layout.PLAN_AZI_SHIFT``), [n, m, 2]."""
    target = p[:, [L.R_INC, L.R_AZI]]
    if all(pl is None for pl in plans):
        return target
    from .wellpath.plan import reference_attitude

    out = np.repeat(target[:, None, :], rec.shape[1], axis=1)
    for i, pl in enumerate(plans):
        if pl is None:
            continue
        md = rec[i, :, L.S_MD]
        ok = np.isfinite(md)
        inc, azi = reference_attitude(pl, md[ok])
        out[i, ok, 0] = inc
        out[i, ok, 1] = azi + p[i, L.PLAN_AZI_SHIFT]
    return out


def final_md_ft(rec: np.ndarray) -> np.ndarray:
    """The bit's measured depth at each run's last finite record [ft] (NaN: none), from
    records [n, m, layout.N_SIGNALS]: where a run with ``solver.until_md`` ended (its last
    record is on the end depth), or the depth it reached by its duration or divergence."""
    md = rec[:, :, L.S_MD]
    ok = np.isfinite(md)
    last = md.shape[1] - 1 - np.argmax(ok[:, ::-1], axis=1)
    return np.where(ok.any(axis=1), md[np.arange(md.shape[0]), last], np.nan)


def _wellpath_metrics(plans: Sequence, rec: np.ndarray, met: dict) -> np.ndarray:
    """Add the plan metrics (:data:`drillctl.wellpath.metrics.RUN_METRIC_UNITS`; NaN without
    a plan) to ``met``; returns the distance to the plan at every record [n, m]."""
    n, m = rec.shape[0], rec.shape[1]
    if all(p is None for p in plans):
        for k in M.PLAN_METRIC_UNITS:
            met[k] = np.full(n, np.nan)
        return np.full((n, m), np.nan)
    from .wellpath.metrics import run_metrics  # only with a plan (it reads units: pint)

    out, dist = run_metrics(rec[:, :, L.S_MD], rec[:, :, L.S_TVD:L.S_EAST + 1],
                            rec[:, :, L.S_INC], rec[:, :, L.S_AZI], plans)
    met.update(out)
    return dist


def simulate(scenario: Scenario) -> BatchResult:
    """Simulate one scenario (a batch of one)."""
    return simulate_batch([scenario])
