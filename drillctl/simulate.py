"""Front door for a batch of scenarios: pack into arrays, run the kernel, reduce to metrics.

:func:`simulate_batch` takes scenarios that share model and solver settings (the study
runner groups them so), packs them into the arrays of :mod:`drillctl.kernels.layout`, calls
the model's compiled kernel once for the whole batch and returns a :class:`BatchResult`.
A run whose state goes non-finite or whose error exceeds ``solver.error_bound_rad`` is a
*diverged* result, not an exception.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from . import metrics as M
from .constants import RAD_PER_FT_TO_DEG_PER_100FT
from .errors import SimulationError
from .kernels import layout as L
from .kernels.registry import kernel
from .scenario import Scenario
from .schema import TIMESERIES

STATUS_NAMES = {L.STATUS_OK: "ok", L.STATUS_DIVERGED: "diverged"}
_COMP_CODE = {"none": L.COMP_NONE, "quasi-bilinear": L.COMP_QB, "exact": L.COMP_EXACT}


def gain_scale(scen: Scenario) -> float:
    """Factor on the controller outputs: 1, or for ``gain_basis = "per-a"`` 1/(a_ref * 1 min)
    (time domain) or 1/(K_dls * 1 ft) (depth domain)."""
    c = scen.controller
    return float(gain_scales(c.gain_basis == "per-a", c.domain == "depth",
                             scen.tool.rop_ft_per_min, scen.tool.kdls_rad_per_ft))


def gain_scales(per_a, depth, rop_ft_per_min, kdls_rad_per_ft):
    """:func:`gain_scale` over arrays: where ``per_a``, 1/(a_ref * 1 min) with the plant gain
    a_ref = V_rop(0) K_dls [rad/min] (eq 7), or 1/(K_dls * 1 ft) where ``depth``; else 1."""
    kdls = np.asarray(kdls_rad_per_ft, dtype=float)
    per_time = 1.0 / (np.multiply(rop_ft_per_min, kdls) * 1.0)
    return np.where(per_a, np.where(depth, 1.0 / (kdls * 1.0), per_time), 1.0)


def formation_schedule(scen: Scenario) -> list[tuple[float, float, float]]:
    """Piecewise-constant (t_min, alpha_rad_per_ft, vtr_rad_per_ft) of one run.

    Deterministic steps of ``disturbance.steps``; with ``disturbance.random`` a new normal
    draw (run seed) is added every ``interval_ft`` of drilled depth, converted to time through
    the ROP schedule.
    """
    return formation_of(scen.disturbance, scen.seed, scen.tool.rop_schedule,
                        scen.solver.duration_min)


def formation_of(d, seed: int, rop_schedule, duration_min: float
                 ) -> list[tuple[float, float, float]]:
    """:func:`formation_schedule` from its parts: the :class:`Disturbance`, the run seed, the
    ROP schedule ((t_min, ft/min) pairs) and the simulated time [min]."""
    sched = [(0.0, d.drop_rate_rad_per_ft, d.turn_rate_rad_per_ft)]
    for st in d.steps:
        if st.t_min == 0.0:
            sched[0] = (0.0, st.drop_rate_rad_per_ft, st.turn_rate_rad_per_ft)
        else:
            sched.append((st.t_min, st.drop_rate_rad_per_ft, st.turn_rate_rad_per_ft))
    if d.random is None:
        return sched
    rnd = d.random
    total_ft = _depth_at(rop_schedule, duration_min)
    n_draw = int(math.floor(total_ft / rnd.interval_ft)) + 1
    rng = np.random.default_rng(seed)
    drops = rng.normal(0.0, 1.0, n_draw) * rnd.drop_std_rad_per_ft
    turns = rng.normal(0.0, 1.0, n_draw) * rnd.turn_std_rad_per_ft
    draw_t = np.array([_time_at_depth(rop_schedule, k * rnd.interval_ft)
                       for k in range(n_draw)])
    base_t = np.array([x[0] for x in sched])
    out = []
    for t in sorted(set(draw_t.tolist()) | set(base_t.tolist())):
        j = int(np.searchsorted(base_t, t, side="right")) - 1  # deterministic value in force
        k = int(np.searchsorted(draw_t, t, side="right")) - 1  # draw in force
        out.append((t, sched[j][1] + drops[k], sched[j][2] + turns[k]))
    return out


def depth_at(scen: Scenario, t_min: float) -> float:
    """Drilled depth [ft] at time ``t_min`` from the piecewise-constant ROP schedule."""
    return _depth_at(scen.tool.rop_schedule, t_min)


def _depth_at(sched, t_min: float) -> float:
    depth = 0.0
    for k, (t0, v) in enumerate(sched):
        t1 = sched[k + 1][0] if k + 1 < len(sched) else math.inf
        if t_min <= t0:
            break
        depth += v * (min(t_min, t1) - t0)
    return depth


def time_at_depth(scen: Scenario, depth_ft: float) -> float:
    """Inverse of :func:`depth_at` [min]."""
    return _time_at_depth(scen.tool.rop_schedule, depth_ft)


def _time_at_depth(sched, depth_ft: float) -> float:
    depth = 0.0
    for k, (t0, v) in enumerate(sched):
        t1 = sched[k + 1][0] if k + 1 < len(sched) else math.inf
        seg = v * (t1 - t0)
        if depth + seg >= depth_ft:
            return t0 + (depth_ft - depth) / v
        depth += seg
    return math.inf


@dataclass(frozen=True)
class Packed:
    """A batch in kernel layout (see :mod:`drillctl.kernels.layout`)."""

    params: np.ndarray
    rop_t_min: np.ndarray
    rop_ft_per_min: np.ndarray
    rop_n: np.ndarray
    dist_t_min: np.ndarray
    dist_alpha_rad_per_ft: np.ndarray
    dist_vtr_rad_per_ft: np.ndarray
    dist_n: np.ndarray
    plan_md_ft: np.ndarray
    plan_inc_rad: np.ndarray
    plan_azi_rad: np.ndarray
    plan_n: np.ndarray
    survey: np.ndarray
    survey_n: np.ndarray

    def __len__(self) -> int:
        return self.params.shape[0]

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """The kernel's array arguments, in the order of the kernels' signatures."""
        return (self.params, self.rop_t_min, self.rop_ft_per_min, self.rop_n, self.dist_t_min,
                self.dist_alpha_rad_per_ft, self.dist_vtr_rad_per_ft, self.dist_n,
                self.plan_md_ft, self.plan_inc_rad, self.plan_azi_rad, self.plan_n,
                self.survey, self.survey_n)

    def take(self, rows) -> Packed:
        """The runs at ``rows`` (index array), as new arrays; the plan tables (shared by the
        batch, rows named by each run's params column PLAN) kept whole."""
        a = self.arrays
        return Packed(*(x[rows] for x in a[:8]), *(x.copy() for x in a[8:12]),
                      *(x[rows] for x in a[12:]))


def slice_runs(arrays: tuple[np.ndarray, ...], sl) -> tuple[np.ndarray, ...]:
    """:attr:`Packed.arrays` of the runs ``sl`` (a slice): the per-run arrays sliced, the
    plan tables (shared by the batch, rows named by params) whole."""
    return (*(x[sl] for x in arrays[:8]), *arrays[8:12], *(x[sl] for x in arrays[12:]))


def survey_stations(scen: Scenario) -> np.ndarray:
    """A run's survey stations in kernel layout [S, 4] (``layout.SV_*``).

    Stations every ``survey.interval_ft`` of hole from the start depth (the start included)
    that the sensor (``tool.sensor_offset_ft`` behind the bit) reaches within the run; each
    measures the attitude the bit had at the station's depth (with a fixed ``tool.delay``:
    that delay before it is taken) plus its errors, drawn from the run's own survey stream
    (:func:`drillctl.wellpath.survey.draw`).
    """
    from .wellpath import survey as sv  # numpy only

    s = scen.survey
    d_t = scen.tool.sensor_offset_ft
    total = depth_at(scen, scen.solver.duration_min)
    depths = sv.station_depths(0.0, total - d_t, s.interval_ft) if total >= d_t else []
    n = len(depths)
    out = np.empty((n, 4))
    if n == 0:
        return out
    d_inc, d_azi = sv.draw(s, scen.seed, n)
    for j, dep in enumerate(depths):
        take = time_at_depth(scen, dep + d_t)
        meas = take - scen.tool.delay_min if scen.tool.delay_min is not None else \
            time_at_depth(scen, dep)
        out[j] = (take, meas, d_inc[j], d_azi[j])
    return out


def _survey_arrays(scenarios: Sequence[Scenario]) -> tuple[np.ndarray, np.ndarray]:
    rows = [survey_stations(s) if s.survey is not None else np.empty((0, 4))
            for s in scenarios]
    k = max(1, max(r.shape[0] for r in rows))
    arr = np.full((len(rows), k, 4), np.inf)
    cnt = np.zeros(len(rows), dtype=np.int64)
    for i, r in enumerate(rows):
        arr[i, : r.shape[0]] = r
        cnt[i] = r.shape[0]
    return arr, cnt


def _plan_tables(scenarios: Sequence[Scenario], params: np.ndarray):
    """The distinct plans of a batch tabulated (layout ``plan_*``), each run's PLAN row,
    LOOK_AHEAD and PLAN_AZI_SHIFT set in ``params``; one dummy row without plans."""
    params[:, L.PLAN] = -1.0
    params[:, L.LOOK_AHEAD] = 0.0
    params[:, L.PLAN_AZI_SHIFT] = 0.0
    rows: dict = {}
    for s in scenarios:
        if s.plan is not None and s.plan not in rows:
            rows[s.plan] = len(rows)
    if not rows:
        return np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1, np.int64)
    from .wellpath.plan import table  # only with a plan (it reads units: pint)

    tabs = [table(p) for p in rows]
    q = max(t[0].size for t in tabs)
    md = np.full((len(tabs), q), np.inf)
    inc = np.zeros((len(tabs), q))
    azi = np.zeros((len(tabs), q))
    cnt = np.zeros(len(tabs), dtype=np.int64)
    for j, (m, i_, a) in enumerate(tabs):
        md[j, : m.size], inc[j, : m.size], azi[j, : m.size] = m, i_, a
        cnt[j] = m.size
    for i, s in enumerate(scenarios):
        if s.plan is None:
            continue
        j = rows[s.plan]
        look = s.plan.look_ahead_ft
        params[i, L.PLAN] = j
        params[i, L.LOOK_AHEAD] = look
        # the table's azimuth branch nearest the run's initial azimuth
        m, _, a = tabs[j]
        a_ref = np.interp(s.start.md_ft + look, m, a)
        params[i, L.PLAN_AZI_SHIFT] = 2.0 * math.pi * round((s.initial.azi_rad - a_ref)
                                                            / (2.0 * math.pi))
    return md, inc, azi, cnt


def stack(packs: Sequence[Packed]) -> Packed:
    """Batches one after the other, schedules padded to the widest (as :func:`pack` pads)."""
    def widen(a, k, fill):
        if a.shape[1] == k:
            return a
        out = np.full((a.shape[0], k), fill)
        out[:, : a.shape[1]] = a
        return out

    def widen3(a, k):
        if a.shape[1] == k:
            return a
        out = np.full((a.shape[0], k, a.shape[2]), np.inf)
        out[:, : a.shape[1]] = a
        return out

    rk = max(p.rop_t_min.shape[1] for p in packs)
    dk = max(p.dist_t_min.shape[1] for p in packs)
    qk = max(p.plan_md_ft.shape[1] for p in packs)
    sk = max(p.survey.shape[1] for p in packs)
    params = []
    row0 = 0
    for p in packs:  # each batch's plan rows renumbered after the plan rows before it
        q = p.params.copy()
        follows = q[:, L.PLAN] >= 0.0
        q[follows, L.PLAN] += row0
        params.append(q)
        row0 += p.plan_md_ft.shape[0]
    return Packed(
        np.concatenate(params),
        np.concatenate([widen(p.rop_t_min, rk, np.inf) for p in packs]),
        np.concatenate([widen(p.rop_ft_per_min, rk, 1.0) for p in packs]),
        np.concatenate([p.rop_n for p in packs]),
        np.concatenate([widen(p.dist_t_min, dk, np.inf) for p in packs]),
        np.concatenate([widen(p.dist_alpha_rad_per_ft, dk, 0.0) for p in packs]),
        np.concatenate([widen(p.dist_vtr_rad_per_ft, dk, 0.0) for p in packs]),
        np.concatenate([p.dist_n for p in packs]),
        np.concatenate([widen(p.plan_md_ft, qk, np.inf) for p in packs]),
        np.concatenate([widen(p.plan_inc_rad, qk, 0.0) for p in packs]),
        np.concatenate([widen(p.plan_azi_rad, qk, 0.0) for p in packs]),
        np.concatenate([p.plan_n for p in packs]),
        np.concatenate([widen3(p.survey, sk) for p in packs]),
        np.concatenate([p.survey_n for p in packs]),
    )


def pack(scenarios: Sequence[Scenario]) -> Packed:
    """Pack scenarios into kernel arrays (internal units)."""
    n = len(scenarios)
    params = np.full((n, L.N_PARAMS), np.nan)
    ropk = max(len(s.tool.rop_schedule) for s in scenarios)
    forms = [formation_schedule(s) for s in scenarios]
    distk = max(len(f) for f in forms)
    rop_t = np.full((n, ropk), np.inf)
    rop_v = np.ones((n, ropk))
    rop_n = np.zeros(n, dtype=np.int64)
    dist_t = np.full((n, distk), np.inf)
    dist_a = np.zeros((n, distk))
    dist_v = np.zeros((n, distk))
    dist_n = np.zeros(n, dtype=np.int64)
    for i, s in enumerate(scenarios):
        p = params[i]
        c, tool, sv = s.controller, s.tool, s.servo
        p[L.INC0], p[L.AZI0] = s.initial.inc_rad, s.initial.azi_rad
        p[L.R_INC], p[L.R_AZI] = s.target.inc_rad, s.target.azi_rad
        p[L.KDLS], p[L.D_T] = tool.kdls_rad_per_ft, tool.sensor_offset_ft
        p[L.DELAY] = np.nan if tool.delay_min is None else tool.delay_min
        p[L.KPI], p[L.KII], p[L.KPA], p[L.KIA] = c.kpi, c.kii_internal, c.kpa, c.kia_internal
        p[L.DEPTH_DOMAIN] = float(c.domain == "depth")
        p[L.SMITH] = {"none": 0.0, "smith": 1.0, "filtered-smith": 2.0}[c.predictor]
        p[L.SMITH_KDLS] = tool.kdls_rad_per_ft * c.predictor_kdls_scale
        p[L.SMITH_DELAY_SCALE] = c.predictor_delay_scale
        p[L.GAIN_SCALE] = gain_scale(s)
        p[L.COMP] = _COMP_CODE[c.compensator]
        p[L.SAT] = float(c.saturate)
        p[L.AW] = float(c.antiwindup == "conditional")
        p[L.ERR_BOUND] = s.solver.error_bound_rad
        p[L.TA_S], p[L.KP_S], p[L.KVP], p[L.KVI_S] = sv.ta_s, sv.kp_per_s, sv.kvp, sv.kvi_per_s
        p[L.CYCLE_S], p[L.NUTATE_S] = sv.cycle_s, sv.nutate_rate_rad_per_s
        p[L.U_INC_OL], p[L.U_AZI_OL] = s.openloop.u_inc, s.openloop.u_azi
        p[L.CYCLE_MODE] = L.CYCLE_DRIFT if sv.cycle_mode == "drift" else L.CYCLE_FIXED
        st = s.start
        p[L.MD0], p[L.TVD0], p[L.NORTH0], p[L.EAST0] = st.md_ft, st.tvd_ft, st.north_ft, st.east_ft
        k = len(tool.rop_schedule)
        rop_n[i] = k
        rop_t[i, :k] = [t for t, _ in tool.rop_schedule]
        rop_v[i, :k] = [v for _, v in tool.rop_schedule]
        f = forms[i]
        dist_n[i] = len(f)
        dist_t[i, : len(f)] = [x[0] for x in f]
        dist_a[i, : len(f)] = [x[1] for x in f]
        dist_v[i, : len(f)] = [x[2] for x in f]
    plans = _plan_tables(scenarios, params)
    return Packed(params, rop_t, rop_v, rop_n, dist_t, dist_a, dist_v, dist_n, *plans,
                  *_survey_arrays(scenarios))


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
        :func:`drillctl.metrics.batch_metrics` plus ``saturated_share``.
    kernel_s : float
        Wall time of the kernel call [s].
    target_rad : ndarray [n, 2] or [n, m, 2] or None
        Inclination and azimuth references [rad] (time-series columns ``*_target_rad`` and
        ``*_error_rad``): the targets, or for plan-following runs the plan's attitude at the
        bit's depth plus the look-ahead at every record.
    plan_distance_ft : ndarray [n, m] or None
        3-D distance from the bit to the plan at every record (NaN without a plan).
    """

    t_min: np.ndarray
    rec: np.ndarray
    status: np.ndarray
    saturated_share: np.ndarray
    metrics: dict
    kernel_s: float
    target_rad: np.ndarray | None = None
    plan_distance_ft: np.ndarray | None = None

    def __len__(self) -> int:
        return self.rec.shape[0]

    def metrics_frame(self) -> pd.DataFrame:
        """One row per run, one column per metric, plus status."""
        df = pd.DataFrame(self.metrics)
        df.insert(0, "status", self.status)
        return df

    def timeseries_frame(self, i: int) -> pd.DataFrame:
        """Time series of run ``i`` with the documented column names and units."""
        return self.timeseries_long([i]).drop(columns="run")

    def timeseries_long(self, runs) -> pd.DataFrame:
        """Time series of several runs in long format (column ``run``: index in the batch),
        rows after a divergence dropped; columns and units of :data:`TIMESERIES_UNITS`."""
        run, cols = self.timeseries_arrays(runs)
        return pd.DataFrame({"run": run, **cols})

    def timeseries_arrays(self, runs) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """As :meth:`timeseries_long`, as plain arrays: (run index per row, columns)."""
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
        cols = {
            "t_min": c[L.S_T],
            "inc_rad": c[L.S_INC],
            "azi_rad": c[L.S_AZI],
            "inc_meas_rad": c[L.S_INC_M],
            "azi_meas_rad": c[L.S_AZI_M],
            "u_inc": c[L.S_U_INC],
            "u_azi": c[L.S_U_AZI],
            "toolface_rad": c[L.S_TF],
            "dls_deg_per_100ft": c[L.S_DLS] * RAD_PER_FT_TO_DEG_PER_100FT,
            "phase": np.nan_to_num(c[L.S_PHASE], nan=-1.0).astype(np.int8),
            "md_ft": c[L.S_MD],
            "tvd_ft": c[L.S_TVD],
            "north_ft": c[L.S_NORTH],
            "east_ft": c[L.S_EAST],
        }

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
        d = self.plan_distance_ft
        if d is None:
            d = np.full(self.rec.shape[:2], np.nan)
        d = (d if every else d[idx]).reshape(-1)
        cols["plan_distance_ft"] = d[keep] if not keep.all() else d
        return run, cols


#: Units of the time-series columns (Parquet field metadata), from :mod:`drillctl.schema`.
TIMESERIES_UNITS = {c.name: c.unit for c in TIMESERIES if c.name != "run_id"}


def _check_homogeneous(scenarios: Sequence[Scenario]) -> None:
    if not scenarios:
        raise SimulationError("empty batch")
    m, solver = scenarios[0].model, scenarios[0].solver
    for s in scenarios:
        if s.model != m or s.solver != solver:
            raise SimulationError("a batch must share model and solver settings")


def record_times(scen: Scenario) -> np.ndarray:
    """Record times [min] of a scenario's time series."""
    return kernel(scen.model).record_times_min(scen.solver)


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
    return simulate_packed(s0.model, s0.solver, pack(scenarios), [s.plan for s in scenarios])


def simulate_packed(model: str, solver, packed: Packed, plans: Sequence | None = None,
                    steps_min: np.ndarray | None = None) -> BatchResult:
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
    """
    try:
        k = kernel(model)
    except KeyError as exc:
        raise SimulationError(exc.args[0]) from None
    t0 = time.perf_counter()
    if steps_min is None:
        rec, status, sat_share = k.run(packed.arrays, solver)
        t_min = k.record_times_min(solver)
    else:
        rec, status, sat_share, t_min = _run_per_step(k, solver, packed, steps_min)
    kernel_s = time.perf_counter() - t0
    p = packed.params
    met = M.batch_metrics(t_min, rec, p[:, [L.R_INC, L.R_AZI]], p[:, [L.INC0, L.AZI0]])
    met["saturated_share"] = sat_share
    plans = plans if plans is not None else [None] * len(packed)
    plan_dist = _wellpath_metrics(plans, rec, met)
    names = np.array([STATUS_NAMES[int(x)] for x in status], dtype=object)
    return BatchResult(t_min, rec, names, sat_share, met, kernel_s,
                       target_rad=_references(p, rec, plans), plan_distance_ft=plan_dist)


def _run_per_step(k, solver, packed: Packed, steps_min: np.ndarray):
    """The kernel on the runs of each distinct step, results in run order."""
    steps, call_of = np.unique(steps_min, return_inverse=True)
    if len(steps) == 1:
        sv = solver if steps[0] == solver.step_min else replace(solver, step_min=steps[0])
        return (*k.run(packed.arrays, sv), k.record_times_min(sv))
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
        part = k.run(packed.take(rows).arrays, sv)
        if out is None:
            n = len(packed)
            out = [np.empty((n, *a.shape[1:]), dtype=a.dtype) for a in part]
        for full, a in zip(out, part, strict=True):
            full[rows] = a
    rec, status, sat_share = out
    return rec, status, sat_share, t_min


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
