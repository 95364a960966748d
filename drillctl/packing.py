"""Scenarios -> the kernels' arrays: a batch packed into :mod:`drillctl.kernels.layout`.

:func:`pack` turns scenarios that share model and solver into a :class:`Packed` batch (one
``params`` row per run, the ROP and formation schedules, the plan tables, the survey
stations); :func:`stack` joins packed batches and :meth:`Packed.take` / :func:`slice_runs`
cut them.  The helpers the packing needs are public for the design layer
(:mod:`drillctl.study.columns` packs design columns straight to these arrays):
:func:`formation_of` (the formation schedule of a run, random draws by depth),
:func:`survey_stations`, and the depth/time conversions of a piecewise-constant ROP
(:func:`depth_at`, :func:`time_at_depth`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from operator import attrgetter

import numpy as np

from .gains import gain_scales
from .kernels import layout as L
from .parameters import PARAMS
from .scenario import Scenario

__all__ = ["SLOTTED", "Packed", "SurveyDraws", "delay0_min", "depth_at", "derive_slots",
           "draw_arrays", "formation_of", "formation_schedule", "pack", "schedule_time_at_depth",
           "slice_runs", "stack", "survey_draws", "survey_stations", "time_at_depth"]

#: The declarations that fill a kernel slot from the scenario (:mod:`drillctl.parameters`).
SLOTTED = tuple(p for p in PARAMS.values() if p.slot is not None)
_SLOT_INDEX = [p.slot for p in SLOTTED]
#: (the scenario's value, its codes) of each: a code, NaN for an absent value, a float.
_GETTERS = tuple((attrgetter(p.attr), p.codes) for p in SLOTTED)


def _slot_values(s: Scenario) -> list[float]:
    """A scenario's values of the declared slots (:data:`SLOTTED` order)."""
    out = []
    for get, codes in _GETTERS:
        v = get(s)
        out.append(codes[v] if codes is not None else math.nan if v is None else v)
    return out


def derive_slots(params: np.ndarray, rop0_ft_per_min: np.ndarray, kdls_scale: np.ndarray,
                 per_a: np.ndarray, depth: np.ndarray) -> None:
    """Fill the slots derived from others (:data:`drillctl.parameters.DERIVED_SLOTS`) in
    place, for rows ``params`` [n, N_PARAMS] whose direct slots are set: the predictor's
    model K_dls (the tool's times ``kdls_scale``) and the gain scale of ``per_a`` rows
    (:func:`drillctl.gains.gain_scales` of the ROP at t = 0, K_dls and the ``depth``
    domain)."""
    params[:, L.SMITH_KDLS] = params[:, L.KDLS] * kdls_scale
    params[:, L.GAIN_SCALE] = gain_scales(per_a, depth, rop0_ft_per_min, params[:, L.KDLS])


def delay0_min(params: np.ndarray, rop0_ft_per_min: np.ndarray) -> np.ndarray:
    """The measurement delay at t = 0 [min] of packed runs: the fixed delay (``DELAY``), or
    where there is none (NaN) eq (72) ``d_t / V_rop`` at the ROP at t = 0
    (:attr:`drillctl.scenario.Tool.delay0_min` of each run)."""
    fixed = params[:, L.DELAY]
    return np.where(np.isnan(fixed), params[:, L.D_T] / rop0_ft_per_min, fixed)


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
    draw_t = np.array([schedule_time_at_depth(rop_schedule, k * rnd.interval_ft)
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
    return schedule_time_at_depth(scen.tool.rop_schedule, depth_ft)


def schedule_time_at_depth(sched, depth_ft: float) -> float:
    """:func:`time_at_depth` of a piecewise-constant ROP schedule ((t_min, ft/min) pairs)."""
    depth = 0.0
    for k, (t0, v) in enumerate(sched):
        t1 = sched[k + 1][0] if k + 1 < len(sched) else math.inf
        seg = v * (t1 - t0)
        if depth + seg >= depth_ft:
            return t0 + (depth_ft - depth) / v
        depth += seg
    return math.inf


@dataclass(frozen=True)
class SurveyDraws:
    """The drawn ISCWSA survey errors of a batch's runs (``[survey.error_model] draw =
    true``), as the compiled station takes them
    (:func:`drillctl.kernels.survey_errors.measured_station`,
    :func:`drillctl.wellpath.uncertainty.draws.station_values`).

    Attributes
    ----------
    weight_ids : int64 ndarray [n, W]
        Run i's weighting functions, its first ``n_weights[i]`` entries (padding -1).
    n_weights : int64 ndarray [n]
        0: the run draws no errors (its stations are measured as without the model).
    field : float64 ndarray [n, FIELD_SIZE]
        Gravity, total field, dip, declination, convergence of each run's header.
    values : float64 ndarray [n, S, W]
        The drawn values per station (row 0, the tie-in, unused; padding 0).
    """

    weight_ids: np.ndarray
    n_weights: np.ndarray
    field: np.ndarray
    values: np.ndarray

    def take(self, rows) -> SurveyDraws:
        return SurveyDraws(self.weight_ids[rows], self.n_weights[rows], self.field[rows],
                           self.values[rows])


def survey_draws(scen: Scenario, n_stations: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A run's drawn survey errors (weight ids [W], values [n_stations, W], field), from
    its own seed stream (:mod:`drillctl.wellpath.uncertainty.draws`); None when it draws
    none."""
    s = scen.survey
    if s is None or not s.draw_errors:
        return None
    from .wellpath.uncertainty import draws  # numpy and the compiled station only

    ids, values = draws.station_values(s.error_model, scen.seed, n_stations)
    return ids, values, draws.kernel_arrays(s.error_model)[1]


def draw_arrays(rows: Sequence[tuple | None], n_stations: int) -> SurveyDraws | None:
    """The :class:`SurveyDraws` of a batch from each run's :func:`survey_draws` (None: no
    run of the batch draws)."""
    if all(r is None for r in rows):
        return None
    from .kernels.survey_errors import FIELD_SIZE

    w = max(r[0].size for r in rows if r is not None)
    n = len(rows)
    ids = np.full((n, w), -1, dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    field = np.zeros((n, FIELD_SIZE))
    values = np.zeros((n, max(1, n_stations), w))
    for i, r in enumerate(rows):
        if r is None:
            continue
        k, s = r[0].size, r[1].shape[0]
        ids[i, :k], count[i], field[i] = r[0], k, r[2]
        values[i, :s, :k] = r[1]
    return SurveyDraws(ids, count, field, values)


def _stack_draws(packs: Sequence[Packed], survey_width: int) -> SurveyDraws | None:
    """The batches' draws one after the other, padded (None: none draws)."""
    if all(p.draws is None for p in packs):
        return None
    from .kernels.survey_errors import FIELD_SIZE

    w = max(p.draws.weight_ids.shape[1] for p in packs if p.draws is not None)
    parts = []
    for p in packs:
        n = len(p)
        d = p.draws or SurveyDraws(np.full((n, 0), -1, dtype=np.int64),
                                   np.zeros(n, dtype=np.int64), np.zeros((n, FIELD_SIZE)),
                                   np.zeros((n, 1, 0)))
        ids = np.full((n, w), -1, dtype=np.int64)
        ids[:, : d.weight_ids.shape[1]] = d.weight_ids
        values = np.zeros((n, survey_width, w))
        values[:, : d.values.shape[1], : d.values.shape[2]] = d.values
        parts.append(SurveyDraws(ids, d.n_weights, d.field, values))
    return SurveyDraws(*(np.concatenate([getattr(x, f) for x in parts])
                         for f in ("weight_ids", "n_weights", "field", "values")))


@dataclass(frozen=True)
class Packed:
    """A batch in kernel layout (see :mod:`drillctl.kernels.layout`); ``draws``: the drawn
    ISCWSA survey errors of its runs (None: no run draws them)."""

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
    plan_geom: np.ndarray
    plan_n: np.ndarray
    survey: np.ndarray
    survey_n: np.ndarray
    draws: SurveyDraws | None = None

    def __len__(self) -> int:
        return self.params.shape[0]

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """The kernel's array arguments, in the order of the kernels' signatures."""
        return (self.params, self.rop_t_min, self.rop_ft_per_min, self.rop_n, self.dist_t_min,
                self.dist_alpha_rad_per_ft, self.dist_vtr_rad_per_ft, self.dist_n,
                self.plan_md_ft, self.plan_inc_rad, self.plan_azi_rad, self.plan_geom,
                self.plan_n, self.survey, self.survey_n)

    def take(self, rows) -> Packed:
        """The runs at ``rows`` (index array), as new arrays; the plan tables (shared by the
        batch, rows named by each run's params column PLAN) kept whole."""
        a = self.arrays
        return Packed(*(x[rows] for x in a[:8]), *(x.copy() for x in a[8:13]),
                      *(x[rows] for x in a[13:]),
                      draws=None if self.draws is None else self.draws.take(rows))


def slice_runs(arrays: tuple[np.ndarray, ...], sl) -> tuple[np.ndarray, ...]:
    """:attr:`Packed.arrays` of the runs ``sl`` (a slice): the per-run arrays sliced, the
    plan tables (shared by the batch, rows named by params) whole."""
    return (*(x[sl] for x in arrays[:8]), *arrays[8:13], *(x[sl] for x in arrays[13:]))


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


def _survey_arrays(scenarios: Sequence[Scenario]
                   ) -> tuple[np.ndarray, np.ndarray, SurveyDraws | None]:
    rows = [survey_stations(s) if s.survey is not None else np.empty((0, 4))
            for s in scenarios]
    k = max(1, max(r.shape[0] for r in rows))
    arr = np.full((len(rows), k, 4), np.inf)
    cnt = np.zeros(len(rows), dtype=np.int64)
    for i, r in enumerate(rows):
        arr[i, : r.shape[0]] = r
        cnt[i] = r.shape[0]
    draws = draw_arrays([survey_draws(s, r.shape[0]) for s, r in zip(scenarios, rows,
                                                                     strict=True)], k)
    return arr, cnt, draws


def _plan_tables(scenarios: Sequence[Scenario], params: np.ndarray):
    """The distinct plans of a batch tabulated (layout ``plan_*``), each run's PLAN row,
    LOOK_AHEAD and PLAN_AZI_SHIFT set in ``params``; one dummy row without plans."""
    params[:, L.PLAN] = -1.0
    params[:, L.LOOK_AHEAD] = 0.0
    params[:, L.PLAN_AZI_SHIFT] = 0.0
    params[:, L.GUIDANCE] = L.GUIDE_ATTITUDE
    rows: dict = {}
    for s in scenarios:
        if s.plan is not None and s.plan not in rows:
            rows[s.plan] = len(rows)
    if not rows:
        return (np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)),
                np.zeros((1, 2, L.N_GEOM)), np.zeros(1, np.int64))
    from .wellpath.plan import table, table_geometry  # only with a plan (pint)

    tabs = [table(p) for p in rows]
    q = max(t[0].size for t in tabs)
    md = np.full((len(tabs), q), np.inf)
    inc = np.zeros((len(tabs), q))
    azi = np.zeros((len(tabs), q))
    geom = np.zeros((len(tabs), q, L.N_GEOM))
    cnt = np.zeros(len(tabs), dtype=np.int64)
    for j, ((m, i_, a), p) in enumerate(zip(tabs, rows, strict=True)):
        md[j, : m.size], inc[j, : m.size], azi[j, : m.size] = m, i_, a
        geom[j, : m.size] = table_geometry(p, m)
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
        if s.plan.guidance == "position":
            params[i, L.GUIDANCE] = L.GUIDE_POSITION
            params[i, L.CONV_LEN] = s.plan.convergence_length_ft
            params[i, L.MAX_INTERCEPT] = s.plan.max_intercept_rad
    return md, inc, azi, geom, cnt


def stack(packs: Sequence[Packed]) -> Packed:
    """Batches one after the other, schedules padded to the widest (as :func:`pack` pads)."""
    def widen(a, k, fill):
        if a.shape[1] == k:
            return a
        out = np.full((a.shape[0], k), fill)
        out[:, : a.shape[1]] = a
        return out

    def widen3(a, k, fill=np.inf):
        if a.shape[1] == k:
            return a
        out = np.full((a.shape[0], k, a.shape[2]), fill)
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
        np.concatenate([widen3(p.plan_geom, qk, 0.0) for p in packs]),
        np.concatenate([p.plan_n for p in packs]),
        np.concatenate([widen3(p.survey, sk) for p in packs]),
        np.concatenate([p.survey_n for p in packs]),
        _stack_draws(packs, sk),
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
    params[:, _SLOT_INDEX] = [_slot_values(s) for s in scenarios]
    for i, s in enumerate(scenarios):
        tool = s.tool
        params[i, L.EVENTS] = 0.0 if s.solver.tolerance_rad is None else 1.0
        k = len(tool.rop_schedule)
        rop_n[i] = k
        rop_t[i, :k] = [t for t, _ in tool.rop_schedule]
        rop_v[i, :k] = [v for _, v in tool.rop_schedule]
        f = forms[i]
        dist_n[i] = len(f)
        dist_t[i, : len(f)] = [x[0] for x in f]
        dist_a[i, : len(f)] = [x[1] for x in f]
        dist_v[i, : len(f)] = [x[2] for x in f]
    ctl = [s.controller for s in scenarios]
    derive_slots(params, rop_v[:, 0], np.array([c.predictor_kdls_scale for c in ctl]),
                 np.array([c.gain_basis == "per-a" for c in ctl]),
                 np.array([c.domain == "depth" for c in ctl]))
    plans = _plan_tables(scenarios, params)
    return Packed(params, rop_t, rop_v, rop_n, dist_t, dist_a, dist_v, dist_n, *plans,
                  *_survey_arrays(scenarios))
