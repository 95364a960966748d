"""Low-fidelity model (LFM) batch kernel: eqs (2)-(3) under continuous PI/QBPI control.

One compiled function, :func:`simulate_lfm_batch`, integrates a batch of closed-loop runs
with the classical fixed-step RK4 scheme.  The controller is continuous-time, as in the
paper's Simulink model (Fig 11): the PI integrators are states, and the delayed measurement
theta(t - tau) is evaluated wherever RK4 evaluates the right-hand side, by cubic Hermite
interpolation of the stored trajectory (values and derivatives at every step).  The Hermite
interpolant is O(h^4) accurate, so the scheme keeps fourth order for constant delays.

The state of one run is (inc, azi, zi, za): attitude [rad] and the integrals of the measured
inclination/azimuth errors [rad min].  With measured angles inc_m, azi_m (docs/paper.md 3.4):

    e_inc = r_inc - inc_m,          e_azi = r_azi - azi_m
    U_inc = g (k_pi e_inc + k_ii zi),   U~_azi = g (k_pa e_azi + k_ia za)        eqs (56)-(57)
    U_azi = U~_azi | U~_azi / x3 | U~_azi sin(inc_m)                            eq (60)
    x3    = 1/sin(inc0) - (pi/2) (sin(inc_m) - sin(inc0))                        eq (61) as read
    duty  = sqrt(U_inc^2 + U_azi^2), clipped at 1 if saturating (direction kept)
    inc'  = V (K_dls U_inc - alpha sin(inc))                                     eq (2), (4)
    azi'  = V / sin(inc) (K_dls U_azi - V_tr)                                    eq (3), (5)
    zi'   = e_inc,  za' = e_azi   (frozen by conditional anti-windup when saturated and the
                                   error has the sign of the channel's control)

with the control transform U_dls = K_dls duty, U_tf = atan2(U_azi, U_inc), which turns
eqs (2)-(3) into (4)-(5) exactly when unsaturated.

Depth-domain controller (``DEPTH_DOMAIN``): zi' = V e_inc, za' = V e_azi (integrals over
drilled length, KII/KIA per ft), a per-lane select in the same right-hand side.

Smith predictor (``SMITH``; docs/depth-and-smith.md): model states x^ = (pi, pa) with
pi' = V K^ U_inc, pa' = V K^ U_azi / sin(inc0) (applied controls), their own history
(values and derivatives, read with the same Hermite interpolation at the model's delayed
time t - s_tau (t - t_m)), and the controller acting on inc_m + (pi - pi_d) + f (e_p - w)
(azimuth alike), e_p = inc_m - pi_d; f = 1 and the filter state w' = (e_p - w) / tau^ for
the filtered predictor, f = 0 for the plain one.  A lane without predictor has K^ = 0 and
f = 0: its model and filter states stay exactly 0 and the corrections add exactly 0, so its
arithmetic (and result) is that of the kernel without predictor.  Predictor lanes with a
constant delay use precomputed Hermite weights for the model too; otherwise the general
per-stage path.

Position along the hole is integrated with the attitude over the same RK4 stages:

    TVD' = V cos(inc),   N' = V sin(inc) cos(azi),   E' = V sin(inc) sin(azi)

(dTVD/dMD = cos inc, ...; from ``layout.TVD0, NORTH0, EAST0``), and the measured depth is the
exact integral of the piecewise-constant ROP from ``layout.MD0``.  The position does not feed
back into the attitude, whose signals are bit for bit what they are without it.  It has its
own vector loop (:func:`.lfm_simd.position_all`): the stage attitudes are rebuilt from the
step start, the stage rates and the carried sin/cos of inc and azi, by short Taylor series
(a lane whose stage increment exceeds ``lfm_simd.D_POS`` has its position redone with exact
sin/cos).

Survey mode (``survey_n > 0``): the controller sees MWD stations, not a continuous
measurement: each station's attitude (from the stored history at the time the bit was at
the station's depth) plus its errors, held from the step at which the sensor reaches it.
With drawn ISCWSA errors the station's true depth and attitude are first turned into the
measured ones (:func:`.survey_errors.measured_station`, as the HFM's stations).

With a well plan (``layout.PLAN`` >= 0) the targets r_inc, r_azi are the plan's attitude at
the bit's measured depth plus ``layout.LOOK_AHEAD``, read from the tabulated plan once per
step at the step's midpoint depth and held over the stages (:func:`.control.plan_reference`).

Implementation (SIMD over runs)
-------------------------------
The kernel integrates ``LANES`` runs side by side in one scratch array; the vector parts
(the right-hand side, the RK4 stages, the position) and that layout are in
:mod:`.lfm_simd`, the delayed measurement from the stored history in :mod:`.lfm_history`.
The driver here runs, at every step, the scalar loops over the lanes (schedules, the
measurements, survey stations, divergence) around the vector stages, and inlines the
call-free pieces of :mod:`.lfm_steps` (history writes, plan reference); the chunk loading
and records are in :mod:`.lfm_lanes`.  The split follows what numba's standard pipeline
compiles without reference counting in the step loop (see :mod:`.lfm_steps`).

Per-lane work that does not vectorise (segment pointers of the piecewise-constant ROP and
formation schedules, the delayed-measurement gathers from the stored history with per-lane
offsets, records every ``rec_every`` steps, the divergence check) runs in small scalar
loops over the lanes between the vector parts.  A run's result does not depend on which
runs share its chunk: lanes never exchange data, padding lanes (batch size not a multiple
of ``LANES``) are simulated but not written, and a diverged lane is restarted from its
initial state every step so that it stays finite without affecting its neighbours.

Measurement modes per run: no delay (the stage state is measured), a constant delay >= h
(fixed ``DELAY``, or eq (72) with a constant ROP: the Hermite weights are then the same at
every step and are computed once; the measurement for the step end is reused at the next
step start), and the general case (depth-based delay of a piecewise-constant ROP schedule,
or a constant delay shorter than the step), where the delayed time is found per stage.
"""


from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import layout as L
from .control import sensor_time_min
from .lfm_events import event_step, new_scratch, next_known_event
from .lfm_guide import guide_ahead, guide_init, guide_step_start, guide_take
from .lfm_history import (
    measure,
    measure_model,
    take_station,
    weighted,
    weighted_model,
)
from .lfm_lanes import (
    advance,
    lane_arrays,
    load_chunk,
    md_at,
    record_lanes,
    record_one,
    restart_lane,
    schedules,
    time_at_drilled,
)
from .lfm_simd import (
    D_POS,
    D_SERIES,
    JIT,
    LANES,
    N_X,
    RESYNC,
    X_AZI,
    X_BIG,
    X_BIGA,
    X_EA,
    X_EV,
    X_GNEXT,
    X_GUIDE,
    X_INC,
    X_ITF_T,
    X_ITF_T1,
    X_ITF_TH,
    X_MA_T,
    X_MA_T1,
    X_MA_TH,
    X_MD0,
    X_MI_T,
    X_MI_T1,
    X_MI_TH,
    X_MS_T,
    X_MS_T1,
    X_MS_TH,
    X_NO,
    X_OK,
    X_PDA_T,
    X_PDA_T1,
    X_PDA_TH,
    X_PDI_T,
    X_PDI_T1,
    X_PDI_TH,
    X_S,
    X_SATN,
    X_SIN0,
    X_TEND,
    X_TEV,
    X_TK1,
    X_TK2,
    X_TV,
    keep_step_start,
    position_all,
    redo_exact,
    redo_position,
    stage1,
    stage234_all,
    switched,
)
from .lfm_steps import (
    keep_position_rates,
    keep_positions,
    keep_rates,
    keep_values,
    plan_targets,
)
from .survey_errors import FIELD_SIZE

#: The position history's rows: at most HP_FT of hole apart [ft], every HP_MAX_EVERY steps
#: at most.
HP_FT = 0.5
HP_MAX_EVERY = 64


@njit(**JIT)
def simulate_lfm_batch(params, rop_t_min, rop_ft_per_min, rop_n, dist_t_min,
                       dist_alpha_rad_per_ft, dist_vtr_rad_per_ft, dist_n,
                       plan_md_ft, plan_inc_rad, plan_azi_rad, plan_geom, plan_n, survey,
                       survey_n, step_min, n_steps, rec_every, draw_ids=None, draw_n=None,
                       draw_field=None, draw_values=None, stations=None):
    """Integrate a batch of closed-loop LFM runs (RK4, continuous controller, delay).

    Parameters
    ----------
    params : float64 [n, layout.N_PARAMS]
    rop_t_min, rop_ft_per_min : float64 [n, K]; rop_n : int64 [n]
        Piecewise-constant ROP schedule per run.
    dist_t_min, dist_alpha_rad_per_ft, dist_vtr_rad_per_ft : float64 [n, M]; dist_n : int64 [n]
        Piecewise-constant formation (alpha of V_dr = alpha sin inc, and V_tr).
    plan_md_ft, plan_inc_rad, plan_azi_rad : float64 [P, Q]; plan_geom : float64
    [P, Q, layout.N_GEOM]; plan_n : int64 [P]
        Tabulated well plans (row ``params[i, PLAN]``, -1: none) and their geometry: the
        reference of a run with a plan is the table at the bit's depth + LOOK_AHEAD at each
        step's midpoint, held over the step (the midpoint rule: second order in h), or
        with ``EVENTS`` at each stage's depth.
    survey : float64 [n, S, 4]; survey_n : int64 [n]
        Survey stations of each run (layout: t_take, t_meas, inc error, azi error); a run
        with ``survey_n > 0`` measures only at stations: from the first step starting at or
        after t_take, the controller holds the attitude the bit had at t_meas plus the
        errors, until the next station (before the first: the initial attitude).
    step_min : float
        RK4 step h [min].
    n_steps : int
        Number of steps (duration = n_steps h).
    rec_every : int
        Record every this many steps (t = 0 included).
    draw_ids : int64 [n, W]; draw_n : int64 [n]; draw_field : float64 [n, FIELD_SIZE];
    draw_values : float64 [n, S, W], optional
        The drawn ISCWSA survey errors (:class:`drillctl.packing.SurveyDraws`: weighting
        functions, their count, the header's field, the values per station); each station
        of a run with ``draw_n > 0`` is the compiled station of the true one
        (:func:`.lfm_history.take_station`) before its additive errors.  None: none.
    stations : float64 [n, S, 3], optional
        Filled with each run's stations as taken (measured MD [ft], inclination, azimuth
        [rad]; rows not taken untouched).

    Returns
    -------
    rec : float64 [n, n_steps // rec_every + 1, layout.N_SIGNALS]
        NaN after divergence; a run that ends at its end depth (``UNTIL_MD``) has its last
        record at the end time, in the row after its last record on the grid, and NaN
        after it.
    status : int64 [n]
    sat_steps : int64 [n]
        Steps at whose start the demand duty exceeded 1 (saturated, or would have been).

    Notes
    -----
    Runs are integrated ``LANES`` at a time (see the module docstring); the result of a run
    does not depend on the other runs of the batch.
    """
    W = LANES
    n = params.shape[0]
    h = step_min
    n_rec = n_steps // rec_every + 1
    rec = np.full((n, n_rec, L.N_SIGNALS), np.nan)
    status = np.zeros(n, dtype=np.int64)
    sat_steps = np.zeros(n, dtype=np.int64)
    if n == 0:
        return rec, status, sat_steps
    if draw_n is None:  # no drawn errors (a compile-time branch: the argument's type)
        d_ids = np.zeros((n, 1), np.int64)
        d_n = np.zeros(n, np.int64)
        d_field = np.zeros((n, FIELD_SIZE))
        d_values = np.zeros((n, 1, 1))
    else:
        d_ids, d_n, d_field, d_values = draw_ids, draw_n, draw_field, draw_values
    if stations is None:
        taken = np.empty((n, max(1, survey.shape[1]), 3))
    else:
        taken = stations
    hist = np.zeros((n_steps + 2, 6, W))
    hm_on = 0  # 1: some run of the batch has the Smith predictor (its model history is kept)
    for r in range(n):
        if params[r, L.SMITH] > 0.5:
            hm_on = 1
    hm = np.zeros(((n_steps + 2) * hm_on + 1 - hm_on, 4, W))
    # the position history (position guidance from the continuous measurement), a row every
    # hp_every steps: cubic Hermite of a path whose curvature is at most a few deg/100 ft
    # over HP_FT of hole errs by ~kappa^3 HP_FT^4 / 384, far below 1e-9 ft; every step
    # where the event path reads it (exact events, an end depth)
    hp_on = 0
    hp_every = HP_MAX_EVERY
    for r in range(n):
        if params[r, L.GUIDANCE] == L.GUIDE_POSITION and survey_n[r] == 0:
            hp_on = 1
            v_max = 0.0
            for k in range(rop_n[r]):
                v_max = max(v_max, rop_ft_per_min[r, k])
            tau = params[r, L.DELAY] if math.isfinite(params[r, L.DELAY]) else (
                params[r, L.D_T] / v_max)
            # a row at most HP_FT of hole apart and half the delay (no read past the newest)
            hp_every = min(hp_every, max(1, int(min(HP_FT / (v_max * h), 0.5 * tau / h))))
            if params[r, L.EVENTS] > 0.5 or math.isfinite(params[r, L.UNTIL_MD]):
                hp_every = 1
    hp = np.zeros(((n_steps // hp_every + 2) * hp_on + 1 - hp_on, 6, W))
    z = np.zeros(N_X * W)
    (run, live, mode, fixed, inc0, azi0, kr, kd, nxt, cj, cw, pj, pw, prow, kp, ks, smith,
     filtered, dscale, depth) = lane_arrays(rop_t_min.shape[1])
    scratch, ev_out = new_scratch()
    for first in range(0, n, W):
        n_live = load_chunk(z, run, live, mode, fixed, inc0, azi0, kr, kd, nxt, cj, cw, pj, pw,
                             prow, kp, ks, smith, filtered, dscale, depth, first, n, params,
                             rop_t_min, rop_ft_per_min, rop_n, survey_n, h)
        # what the chunk's lanes need beyond the vector step: the guidance law, event steps
        # (exact events, an end depth)
        guided = False
        events = False
        for o in range(W):  # the end time, guidance, the first known event of each lane
            r = run[o]
            if params[r, L.EVENTS] > 0.5 or math.isfinite(params[r, L.UNTIL_MD]):
                events = True
            z[X_EV * W + o] = 1.0 if params[r, L.EVENTS] > 0.5 else 0.0
            z[X_GUIDE * W + o] = 0.0
            if prow[o] >= 0 and params[r, L.GUIDANCE] == L.GUIDE_POSITION:
                guided = True
                guide_init(z, o, params[r], z[X_MD0 * W + o], inc0[o], azi0[o],
                           rop_ft_per_min[r, 0], h)
            z[X_TEND * W + o] = math.inf
            if math.isfinite(params[r, L.UNTIL_MD]):
                z[X_TEND * W + o] = time_at_drilled(params[r, L.UNTIL_MD] - z[X_MD0 * W + o],
                                                    rop_t_min[r], rop_ft_per_min[r],
                                                    rop_n[r], depth[o])
            tk = -1.0  # the delay's first kink: the sensor leaves the history before t = 0
            if mode[o] == 1 or mode[o] == 2:
                tk = fixed[o] if fixed[o] >= 0.0 else time_at_drilled(
                    params[r, L.D_T], rop_t_min[r], rop_ft_per_min[r], rop_n[r], depth[o])
            z[X_TK1 * W + o] = tk
            z[X_TK2 * W + o] = tk * dscale[o] if smith[o] else -1.0
            jp = max(prow[o], 0)
            z[X_TEV * W + o] = next_known_event(
                z, o, 0.0, z[X_MD0 * W + o], mode[o], rop_t_min[r], rop_n[r], depth[o],
                rop_ft_per_min[r],
                dist_t_min[r], dist_n[r], survey[r], survey_n[r], ks[o], prow[o],
                params[r, L.LOOK_AHEAD], plan_md_ft[jp], plan_geom[jp], plan_n[jp])
        # ---- time steps ----------------------------------------------------------------
        for i in range(n_steps + 1):
            t = i * h
            th = t + 0.5 * h
            t1 = t + h
            keep_values(z, hist, hm, i, i * hm_on, i % RESYNC == 0)
            if hp_on and i % hp_every == 0:
                keep_positions(z, hp, i // hp_every)
            # scalar part A: schedules, measurement at the step start
            for o in range(W):
                r = run[o]
                if t1 >= nxt[o]:
                    nxt[o] = schedules(z, o, t, th, t1, kr, kd, rop_t_min[r],
                                        rop_ft_per_min[r], rop_n[r], dist_t_min[r],
                                        dist_alpha_rad_per_ft[r], dist_vtr_rad_per_ft[r],
                                        dist_n[r])
                md = mode[o]
                if md == 0:
                    z[X_MI_T * W + o] = z[X_INC * W + o]
                    z[X_MA_T * W + o] = z[X_AZI * W + o]
                    z[X_MS_T * W + o] = z[X_S * W + o]
                elif md == 1:  # the step end's measurement of the previous step
                    z[X_MI_T * W + o] = z[X_MI_T1 * W + o]
                    z[X_MA_T * W + o] = z[X_MA_T1 * W + o]
                    z[X_MS_T * W + o] = z[X_MS_T1 * W + o]
                    z[X_PDI_T * W + o] = z[X_PDI_T1 * W + o]
                    z[X_PDA_T * W + o] = z[X_PDA_T1 * W + o]
                elif md == 3:
                    if ks[o] < survey_n[r] and t >= survey[r, ks[o], 0]:
                        # the derivative at t_i is not known yet: intervals up to [i-2, i-1]
                        ks[o] = take_station(z, o, i - 1, h, hist, survey[r], survey_n[r], ks[o],
                                              t, inc0[o], azi0[o], t, z[X_MD0 * W + o],
                                              depth[o], rop_t_min[r], rop_ft_per_min[r],
                                              rop_n[r], r, d_ids, d_n, d_field, d_values,
                                              taken)
                        if z[X_GUIDE * W + o] > 0.5:
                            guide_take(z, o, survey[r, ks[o] - 1, L.SV_MEAS], kr[o],
                                       z[X_MD0 * W + o], depth[o], rop_t_min[r],
                                       rop_ft_per_min[r], h)
                elif live[o]:
                    tm = sensor_time_min(t, kr[o], fixed[o], params[r, L.D_T], rop_t_min[r],
                                       rop_ft_per_min[r], depth[o])
                    # the derivative at t_i is not known yet: intervals up to [i-2, i-1]
                    a, b, c = measure(tm, i - 1, h, hist, o, inc0[o], azi0[o],
                                       z[X_SIN0 * W + o])
                    z[X_MI_T * W + o] = a
                    z[X_MA_T * W + o] = b
                    z[X_MS_T * W + o] = c
                    if smith[o]:
                        a, b = measure_model(t - dscale[o] * (t - tm), i - 1, h, hm, o)
                        z[X_PDI_T * W + o] = a
                        z[X_PDA_T * W + o] = b
                        if filtered[o]:
                            z[X_ITF_T * W + o] = 1.0 / (dscale[o] * (t - tm))
            for o in range(W if guided else 0):  # position guidance: the law when due
                if z[X_GUIDE * W + o] > 0.5 and live[o] and (
                        z[X_EV * W + o] > 0.5 or t >= z[X_GNEXT * W + o]):
                    r = run[o]
                    j = prow[o]
                    guide_step_start(z, o, i, t, h, hp, hp_every, mode[o], fixed[o],
                                     params[r, L.D_T], kr[o], rop_t_min[r],
                                     rop_ft_per_min[r], rop_n[r], depth[o], plan_md_ft[j],
                                     plan_inc_rad[j], plan_azi_rad[j], plan_geom[j],
                                     plan_n[j], inc0[o], azi0[o])
            plan_targets(z, t, h, run, kr, prow, kp, depth, params, rop_t_min, rop_ft_per_min,
                         rop_n, plan_md_ft, plan_inc_rad, plan_azi_rad, plan_n)
            # vector part 1
            stage1(z, h)
            # scalar part B: history derivatives, records, measurements at t+h/2, t+h
            keep_rates(z, hist, hm, i, i * hm_on)
            if hp_on and i % hp_every == 0:
                keep_position_rates(z, hp, i // hp_every)
            if i % rec_every == 0:
                record_lanes(rec, i // rec_every, z, run, live, kr, depth, t, rop_t_min,
                              rop_ft_per_min)
            if i == n_steps:
                break
            for o in range(W):
                md = mode[o]
                if md == 1:
                    if i + cj[o, 1] >= 0:
                        a, b, c = weighted(hist, i + cj[o, 1], cw[o, 1], o)
                        z[X_MI_TH * W + o] = a
                        z[X_MA_TH * W + o] = b
                        z[X_MS_TH * W + o] = c
                    if i + cj[o, 2] >= 0:
                        a, b, c = weighted(hist, i + cj[o, 2], cw[o, 2], o)
                        z[X_MI_T1 * W + o] = a
                        z[X_MA_T1 * W + o] = b
                        z[X_MS_T1 * W + o] = c
                    if smith[o]:
                        if i + pj[o, 1] >= 0:
                            a, b = weighted_model(hm, i + pj[o, 1], pw[o, 1], o)
                            z[X_PDI_TH * W + o] = a
                            z[X_PDA_TH * W + o] = b
                        if i + pj[o, 2] >= 0:
                            a, b = weighted_model(hm, i + pj[o, 2], pw[o, 2], o)
                            z[X_PDI_T1 * W + o] = a
                            z[X_PDA_T1 * W + o] = b
                elif md == 2 and live[o]:
                    r = run[o]
                    sin0 = z[X_SIN0 * W + o]
                    k = kr[o]
                    for q in range(2):  # the delayed time found at t + h/2, then at t + h
                        tq = th if q == 0 else t1
                        x_mi = X_MI_TH if q == 0 else X_MI_T1
                        x_ma = X_MA_TH if q == 0 else X_MA_T1
                        x_ms = X_MS_TH if q == 0 else X_MS_T1
                        k = advance(k, tq, rop_t_min[r], rop_n[r])
                        tm = sensor_time_min(tq, k, fixed[o], params[r, L.D_T], rop_t_min[r],
                                             rop_ft_per_min[r], depth[o])
                        a, b, c = measure(tm, i, h, hist, o, inc0[o], azi0[o], sin0)
                        z[x_mi * W + o] = a
                        z[x_ma * W + o] = b
                        z[x_ms * W + o] = c
                        if smith[o]:
                            a, b = measure_model(tq - dscale[o] * (tq - tm), i, h, hm, o)
                            z[(X_PDI_TH if q == 0 else X_PDI_T1) * W + o] = a
                            z[(X_PDA_TH if q == 0 else X_PDA_T1) * W + o] = b
                            if filtered[o]:
                                z[(X_ITF_TH if q == 0 else X_ITF_T1) * W + o] = 1.0 / (
                                    dscale[o] * (tq - tm))
            for o in range(W if guided else 0):  # guidance, exact events: t + h/2, t + h
                if z[X_GUIDE * W + o] * z[X_EV * W + o] > 0.5 and live[o]:
                    r = run[o]
                    j = prow[o]
                    guide_ahead(z, o, i, th, t1, h, hp, hp_every, mode[o], fixed[o],
                                params[r, L.D_T], kr[o], rop_t_min[r], rop_ft_per_min[r],
                                rop_n[r], depth[o],
                                plan_md_ft[j], plan_inc_rad[j], plan_azi_rad[j],
                                plan_geom[j], plan_n[j], inc0[o], azi0[o])
            # vector part 2
            keep_step_start(z)
            stage234_all(z, h)
            position_all(z, h)

            # scalar part C: exact events, large increments, divergence
            for o in range(W):
                if events and live[o] and (z[X_TEV * W + o] <= t1 or (
                        z[X_EV * W + o] > 0.5 and switched(z, o))):
                    r = run[o]
                    jp = max(prow[o], 0)
                    ended = event_step(
                        z, o, i, t, h, hist, hm, hp, mode[o], fixed[o], dscale[o], smith[o],
                        filtered[o], inc0[o], azi0[o], params[r], rop_t_min[r],
                        rop_ft_per_min[r], rop_n[r], depth[o], dist_t_min[r],
                        dist_alpha_rad_per_ft[r], dist_vtr_rad_per_ft[r], dist_n[r], prow[o],
                        kp, ks, plan_md_ft[jp], plan_inc_rad[jp], plan_azi_rad[jp],
                        plan_geom[jp], plan_n[jp], survey[r], survey_n[r], scratch, ev_out, r,
                        d_ids, d_n, d_field, d_values, taken)
                    if ended and z[X_OK * W + o] > 0.5:  # the end depth: the last record
                        t_end = z[X_TEND * W + o]
                        j = i // rec_every + 1
                        if j < n_rec:
                            record_one(rec[r, j], z, o, t_end,
                                             md_at(t_end, advance(kr[o], t_end, rop_t_min[r],
                                                                  rop_n[r]),
                                                   z[X_MD0 * W + o], depth[o], rop_t_min[r],
                                                   rop_ft_per_min[r]))
                        sat_steps[r] = int(z[X_SATN * W + o])
                        live[o] = False
                        n_live -= 1
                        restart_lane(z, o, inc0[o], azi0[o])
                        continue
                ok = z[X_OK * W + o] > 0.5 and z[X_BIG * W + o] <= D_SERIES
                if ok and z[X_BIGA * W + o] <= D_POS:
                    continue
                if not live[o]:
                    if not ok:
                        restart_lane(z, o, inc0[o], azi0[o])
                    continue
                if ok:  # only an azimuth increment too large for the series: the position
                    redo_position(z, o, h)
                    continue
                if z[X_BIG * W + o] > D_SERIES:
                    redo_exact(z, o, h)
                    if z[X_OK * W + o] > 0.5:
                        continue
                r = run[o]
                status[r] = L.STATUS_DIVERGED
                sat_steps[r] = int(z[X_SATN * W + o])
                j = (i + 1) // rec_every
                if (i + 1) % rec_every == 0 and j < n_rec:
                    rec[r, j, L.S_T] = t1
                    rec[r, j, L.S_INC] = z[X_INC * W + o]
                    rec[r, j, L.S_AZI] = z[X_AZI * W + o]
                    rec[r, j, L.S_MD] = md_at(t1, advance(kr[o], t1, rop_t_min[r], rop_n[r]),
                                               z[X_MD0 * W + o], depth[o], rop_t_min[r],
                                               rop_ft_per_min[r])
                    rec[r, j, L.S_TVD] = z[X_TV * W + o]
                    rec[r, j, L.S_NORTH] = z[X_NO * W + o]
                    rec[r, j, L.S_EAST] = z[X_EA * W + o]
                live[o] = False
                n_live -= 1
                restart_lane(z, o, inc0[o], azi0[o])
            if n_live == 0:
                break
        for o in range(W):
            if live[o]:
                sat_steps[run[o]] = int(z[X_SATN * W + o])
    return rec, status, sat_steps
