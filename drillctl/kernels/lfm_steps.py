"""The LFM driver's per-step pieces: what :func:`.lfm.simulate_lfm_batch` does at each
RK4 step besides the vector stages, one inlined function per piece, in the driver's order:

1. :func:`keep_values` -- the history at t (values), the exact sin/cos re-synchronisation;
2. :func:`step_start` -- ROP and formation at t, t + h/2, t + h, the measurement at t;
3. :func:`plan_targets` -- the plan's reference for the step;
4. (vector) RK4 stage 1, then :func:`keep_rates` -- the history's derivatives at t;
5. a record (:func:`.lfm_lanes.record_lanes`) every ``rec_every`` steps;
6. :func:`measure_ahead` -- the delayed measurement at t + h/2 and t + h;
7. (vector) RK4 stages 2-4 (controller, saturation, plant), the position;
8. :func:`check_lanes` -- large increments redone exactly, divergence.

Each loops over the ``LANES`` lanes of the chunk; lanes never exchange data, so splitting
the step into these loops leaves every lane's arithmetic as it was (bit for bit).  They are
inlined into the driver by numba (``inline="always"``), whose copies of their array
arguments :mod:`.lfm_pipeline` removes (without it, the split costs 3x: see there).
"""

from __future__ import annotations

import math

from numba import njit

from . import layout as L
from .control import plan_reference, sensor_time_min
from .lfm_history import (
    H_AZI,
    H_DAZI,
    H_DINC,
    H_DPA,
    H_DPI,
    H_DSIN,
    H_INC,
    H_PA,
    H_PI,
    H_SIN,
    measure,
    measure_model,
    take_station,
    weighted,
    weighted_model,
)
from .lfm_lanes import advance, md_at, restart_lane, schedules
from .lfm_simd import (
    D_POS,
    D_SERIES,
    JIT,
    LANES,
    X_AZI,
    X_BIG,
    X_BIGA,
    X_C,
    X_CA,
    X_DSIN,
    X_EA,
    X_INC,
    X_ITF_T,
    X_ITF_T1,
    X_ITF_TH,
    X_K1A,
    X_K1I,
    X_K1PA,
    X_K1PI,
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
    X_PA,
    X_PDA_T,
    X_PDA_T1,
    X_PDA_TH,
    X_PDI_T,
    X_PDI_T1,
    X_PDI_TH,
    X_PI,
    X_RA,
    X_RI,
    X_S,
    X_SA,
    X_SATN,
    X_SIN0,
    X_TV,
    redo_exact,
    redo_position,
)


@njit(inline="always", **JIT)
def read_delayed(z, hist, hm, o, tq, tm, n_avail, h, inc0, azi0, sin0, smith, filtered, dscale,
                 x_mi, x_ma, x_ms, x_pdi, x_pda, x_itf):
    """Lane ``o``'s measurement for its stage at time ``tq``: the attitude at the sensor's
    time ``tm`` from the history (rows up to ``n_avail``) into the slots ``x_mi, x_ma,
    x_ms`` of that instant, and with a Smith predictor the model's states at its own delayed
    time into ``x_pdi, x_pda`` (and 1/T_f of the filtered predictor into ``x_itf``)."""
    W = LANES
    a, b, c = measure(tm, n_avail, h, hist, o, inc0, azi0, sin0)
    z[x_mi * W + o] = a
    z[x_ma * W + o] = b
    z[x_ms * W + o] = c
    if smith:
        a, b = measure_model(tq - dscale * (tq - tm), n_avail, h, hm, o)
        z[x_pdi * W + o] = a
        z[x_pda * W + o] = b
        if filtered:
            z[x_itf * W + o] = 1.0 / (dscale * (tq - tm))


@njit(inline="always", **JIT)
def keep_values(z, hist, hm, i, hm_i, resync):
    """The history at t (step i): inc, azi, sin(inc) and the Smith model's states (row
    ``hm_i`` of ``hm``); at a ``resync`` step the carried sin/cos of inc and azi exactly."""
    W = LANES
    for o in range(W):
        if resync:
            x = z[X_INC * W + o]
            z[X_S * W + o] = math.sin(x)
            z[X_C * W + o] = math.cos(x)
            x = z[X_AZI * W + o]
            z[X_SA * W + o] = math.sin(x)
            z[X_CA * W + o] = math.cos(x)
        hist[i, H_INC, o] = z[X_INC * W + o]
        hist[i, H_AZI, o] = z[X_AZI * W + o]
        hist[i, H_SIN, o] = z[X_S * W + o]
        hm[hm_i, H_PI, o] = z[X_PI * W + o]
        hm[hm_i, H_PA, o] = z[X_PA * W + o]


@njit(inline="always", **JIT)
def step_start(z, hist, hm, i, t, h, run, live, mode, fixed, inc0, azi0, kr, kd, nxt, ks,
               smith, filtered, dscale, depth, params, rop_t, rop_v, rop_n, dist_t, dist_a,
               dist_v, dist_n):
    """The step start of every lane: the ROP and formation at t, t + h/2, t + h (looked up
    again only when a segment may change, :func:`.lfm_lanes.schedules`), then the
    measurement at t by the lane's mode: none (the state), a constant delay (the previous
    step's t + h read), survey stations (held: :func:`survey_stations`, after this), or the
    general delayed read of the history (with the Smith model's delayed states)."""
    W = LANES
    th = t + 0.5 * h
    t1 = t + h
    for o in range(W):
        r = run[o]
        if t1 >= nxt[o]:
            nxt[o] = schedules(z, o, t, th, t1, kr, kd, rop_t[r], rop_v[r], rop_n[r],
                               dist_t[r], dist_a[r], dist_v[r], dist_n[r])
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
        elif md == 3:  # survey stations: survey_stations
            pass
        elif live[o]:
            tm = sensor_time_min(t, kr[o], fixed[o], params[r, L.D_T], rop_t[r], rop_v[r],
                                 depth[o])
            # the derivative at t_i is not known yet: intervals up to [i-2, i-1]
            read_delayed(z, hist, hm, o, t, tm, i - 1, h, inc0[o], azi0[o], z[X_SIN0 * W + o],
                         smith[o], filtered[o], dscale[o], X_MI_T, X_MA_T, X_MS_T, X_PDI_T,
                         X_PDA_T, X_ITF_T)


@njit(inline="always", **JIT)
def survey_stations(z, hist, i, t, h, run, mode, ks, inc0, azi0, depth, rop_t, rop_v, rop_n,
                    survey, survey_n, draw_ids, draw_n, draw_field, draw_values, stations):
    """The step start's measurement of the lanes in survey mode (after :func:`step_start`):
    the stations taken by t (:func:`.lfm_history.take_station`, with the run's drawn ISCWSA
    errors if any), the latest held."""
    W = LANES
    for o in range(W):
        if mode[o] == 3:
            r = run[o]
            if ks[o] < survey_n[r] and t >= survey[r, ks[o], 0]:
                ks[o] = take_station(z, o, i, h, hist, survey[r], survey_n[r], ks[o], t,
                                     inc0[o], azi0[o], z[X_MD0 * W + o], depth[o], rop_t[r],
                                     rop_v[r], rop_n[r], r, draw_ids, draw_n, draw_field,
                                     draw_values, stations)


@njit(inline="always", **JIT)
def plan_targets(z, th, run, kr, prow, kp, depth, params, rop_t, rop_v, rop_n, plan_md,
                 plan_inc, plan_azi, plan_n):
    """The references of the lanes that follow a plan: the plan's attitude at the bit's
    measured depth (+ look-ahead) at th = t + h/2, held over the step."""
    W = LANES
    for o in range(W):
        j = prow[o]
        if j >= 0:
            r = run[o]
            q = md_at(th, advance(kr[o], th, rop_t[r], rop_n[r]), z[X_MD0 * W + o], depth[o],
                      rop_t[r], rop_v[r]) + params[r, L.LOOK_AHEAD]
            k, ri, ra = plan_reference(q, kp[o], plan_md[j], plan_inc[j], plan_azi[j],
                                       plan_n[j])
            kp[o] = k
            z[X_RI * W + o] = ri
            z[X_RA * W + o] = ra + params[r, L.PLAN_AZI_SHIFT]


@njit(inline="always", **JIT)
def keep_rates(z, hist, hm, i, hm_i):
    """The history's derivatives at t (step i): the rates of RK4 stage 1."""
    W = LANES
    for o in range(W):
        hist[i, H_DINC, o] = z[X_K1I * W + o]
        hist[i, H_DAZI, o] = z[X_K1A * W + o]
        hist[i, H_DSIN, o] = z[X_DSIN * W + o]
        hm[hm_i, H_DPI, o] = z[X_K1PI * W + o]
        hm[hm_i, H_DPA, o] = z[X_K1PA * W + o]


@njit(inline="always", **JIT)
def measure_ahead(z, hist, hm, i, th, t1, h, run, live, mode, fixed, inc0, azi0, kr, cj, cw,
                  pj, pw, smith, filtered, dscale, depth, params, rop_t, rop_v, rop_n):
    """The measurements at th = t + h/2 and t1 = t + h: the precomputed Hermite weights of
    a constant delay, or the delayed time found per stage (general mode)."""
    W = LANES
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
            k2 = advance(kr[o], th, rop_t[r], rop_n[r])
            tm = sensor_time_min(th, k2, fixed[o], params[r, L.D_T], rop_t[r], rop_v[r],
                                 depth[o])
            read_delayed(z, hist, hm, o, th, tm, i, h, inc0[o], azi0[o], sin0, smith[o],
                         filtered[o], dscale[o], X_MI_TH, X_MA_TH, X_MS_TH, X_PDI_TH, X_PDA_TH,
                         X_ITF_TH)
            k3 = advance(k2, t1, rop_t[r], rop_n[r])
            tm = sensor_time_min(t1, k3, fixed[o], params[r, L.D_T], rop_t[r], rop_v[r],
                                 depth[o])
            read_delayed(z, hist, hm, o, t1, tm, i, h, inc0[o], azi0[o], sin0, smith[o],
                         filtered[o], dscale[o], X_MI_T1, X_MA_T1, X_MS_T1, X_PDI_T1, X_PDA_T1,
                         X_ITF_T1)


@njit(inline="always", **JIT)
def check_lanes(z, rec, status, sat_steps, i, t1, h, rec_every, n_rec, n_live, run, live, inc0,
                azi0, kr, depth, rop_t, rop_v, rop_n):
    """After the step: redo the lanes whose increments were too large for the series
    (exactly), retire the lanes that diverged (status, saturated steps, the last record) and
    restart them; returns the number of live lanes."""
    W = LANES
    for o in range(W):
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
            rec[r, j, L.S_MD] = md_at(t1, advance(kr[o], t1, rop_t[r], rop_n[r]),
                                      z[X_MD0 * W + o], depth[o], rop_t[r], rop_v[r])
            rec[r, j, L.S_TVD] = z[X_TV * W + o]
            rec[r, j, L.S_NORTH] = z[X_NO * W + o]
            rec[r, j, L.S_EAST] = z[X_EA * W + o]
        live[o] = False
        n_live -= 1
        restart_lane(z, o, inc0[o], azi0[o])
    return n_live
