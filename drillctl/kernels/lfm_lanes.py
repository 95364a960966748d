"""The LFM kernel's per-lane scalar bookkeeping: loading a chunk of runs into the lanes, the
piecewise-constant ROP and formation schedules, the measured depth, records and restarts.

These are the parts of :func:`.lfm.simulate_lfm_batch` that do not vectorise (per-lane
segment pointers, gathers, stores into the outputs); they run in small loops over the lanes
between the vector parts of :mod:`.lfm_simd`.  ``load_chunk`` and ``record_lanes`` are
inlined into the driver (they run once per chunk and once per record); the pieces of each
step are in :mod:`.lfm_steps`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import layout as L
from .lfm_history import (
    hermite_weights,
)
from .lfm_simd import (
    JIT,
    LANES,
    X_A_T,
    X_A_T1,
    X_A_TH,
    X_AW,
    X_AZI,
    X_B_T,
    X_B_T1,
    X_B_TH,
    X_BOUND,
    X_C,
    X_CA,
    X_CE,
    X_CQ,
    X_DEP,
    X_DUTY2,
    X_EA,
    X_EA0,
    X_FS,
    X_G,
    X_INC,
    X_ISIN0,
    X_ITF_T,
    X_ITF_T1,
    X_ITF_TH,
    X_K1WA,
    X_K1WI,
    X_KDLS,
    X_KH,
    X_KIA,
    X_KII,
    X_KPA,
    X_KPI,
    X_M0,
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
    X_NO0,
    X_OWA,
    X_OWI,
    X_PA,
    X_PDA_T,
    X_PDA_T1,
    X_PDA_TH,
    X_PDI_T,
    X_PDI_T1,
    X_PDI_TH,
    X_PI,
    X_RA_T,
    X_RA_T1,
    X_RA_TH,
    X_RI_T,
    X_RI_T1,
    X_RI_TH,
    X_S,
    X_SA,
    X_SAT,
    X_SATN,
    X_SIN0,
    X_TV,
    X_TV0,
    X_UA,
    X_UI,
    X_V_T,
    X_V_T1,
    X_V_TH,
    X_VB,
    X_WA,
    X_WI,
    X_ZA,
    X_ZI,
)


@njit(cache=True)
def advance(k, t, tarr, nseg):
    while k + 1 < nseg and tarr[k + 1] <= t:
        k += 1
    return k


@njit(**JIT)
def lane_arrays(kmax):
    """The per-lane bookkeeping arrays of a chunk (LANES rows each), zeroed (``kmax``: ROP
    segments per run).

    ``run`` (batch index), ``live`` (a real run, not diverged), ``mode`` (measurement: 0
    none, 1 constant delay >= h, 2 general, 3 survey stations), ``fixed`` (constant delay
    [min] or -1), ``inc0``, ``azi0``, segment pointers ``kr`` (ROP), ``kd`` (formation),
    ``nxt`` (time of the next schedule look-up), Hermite rows/weights of the constant delay
    at t, t+h/2, t+h (``cj``, ``cw``; ``pj``, ``pw`` for the Smith model), ``prow`` (plan
    row, -1: constant reference), ``kp`` (plan pointer), ``ks`` (next survey station),
    ``smith``, ``filtered``, ``dscale`` (the model's delay / the delay), ``depth`` (depth
    drilled at each ROP segment's start).  Passed to the inlined steps as separate arrays
    (a tuple of arrays would cost a reference count per access in the lane loops).
    """
    W = LANES
    return (np.zeros(W, dtype=np.int64), np.zeros(W, dtype=np.bool_),
                 np.zeros(W, dtype=np.int64), np.zeros(W), np.zeros(W), np.zeros(W),
                 np.zeros(W, dtype=np.int64), np.zeros(W, dtype=np.int64), np.zeros(W),
                 np.zeros((W, 3), dtype=np.int64), np.zeros((W, 3, 4)),
                 np.zeros((W, 3), dtype=np.int64), np.zeros((W, 3, 4)),
                 np.zeros(W, dtype=np.int64), np.zeros(W, dtype=np.int64),
                 np.zeros(W, dtype=np.int64), np.zeros(W, dtype=np.bool_),
                 np.zeros(W, dtype=np.bool_), np.ones(W), np.zeros((W, kmax)))


@njit(inline="always", **JIT)
def load_chunk(z, run, live, mode, fixed, inc0, azi0, kr, kd, nxt, cj, cw, pj, pw, prow, kp, ks,
                smith, filtered, dscale, depth, first, n, params, rop_t, rop_v, rop_n, survey_n,
                h):
    """Load the chunk of runs from ``first`` into the lanes (padding lanes repeat the
    chunk's first run); returns the number of live lanes."""
    W = LANES
    for o in range(W):
        r = first + o if first + o < n else first
        run[o] = r
        live[o] = first + o < n
        p = params[r]
        inc0[o] = p[L.INC0]
        azi0[o] = p[L.AZI0]
        z[X_BOUND * W + o] = p[L.ERR_BOUND]
        sin0 = math.sin(p[L.INC0])
        for x in (X_RI_T, X_RI_TH, X_RI_T1):
            z[x * W + o] = p[L.R_INC]
        for x in (X_RA_T, X_RA_TH, X_RA_T1):
            z[x * W + o] = p[L.R_AZI]
        z[X_G * W + o] = p[L.GAIN_SCALE]
        z[X_KPI * W + o] = p[L.KPI]
        z[X_KII * W + o] = p[L.KII]
        z[X_KPA * W + o] = p[L.KPA]
        z[X_KIA * W + o] = p[L.KIA]
        z[X_KDLS * W + o] = p[L.KDLS]
        comp = int(p[L.COMP])
        z[X_CQ * W + o] = 1.0 if comp == L.COMP_QB else 0.0
        z[X_CE * W + o] = 1.0 if comp == L.COMP_EXACT else 0.0
        z[X_SAT * W + o] = 1.0 if p[L.SAT] > 0.5 else 0.0
        z[X_AW * W + o] = 1.0 if p[L.AW] > 0.5 else 0.0
        z[X_SIN0 * W + o] = sin0
        z[X_ISIN0 * W + o] = 1.0 / sin0
        z[X_DEP * W + o] = 1.0 if p[L.DEPTH_DOMAIN] > 0.5 else 0.0
        for x, col in ((X_MD0, L.MD0), (X_TV0, L.TVD0), (X_NO0, L.NORTH0),
                       (X_EA0, L.EAST0)):
            z[x * W + o] = p[col] if math.isfinite(p[col]) else 0.0
        rt = rop_t[r]
        rv = rop_v[r]
        nr = rop_n[r]
        depth[o, 0] = 0.0
        for k in range(1, nr):
            depth[o, k] = depth[o, k - 1] + rv[k - 1] * (rt[k] - rt[k - 1])
        fx = p[L.DELAY]
        if not math.isfinite(fx):
            fx = -1.0
            if nr == 1 or (p[L.D_T] == 0.0 and p[L.EVENTS] > 0.5):
                # constant (eq 72); with exact events a zero offset is no delay whatever the
                # schedule (the general mode would extrapolate the history to the stage)
                fx = p[L.D_T] / rv[0]
        fixed[o] = fx
        # measurement mode: 0 none, 1 constant delay >= h, 2 general (and the Smith
        # predictor: its model is read at its own delayed time at every stage)
        md = 2
        sm_on = p[L.SMITH] > 0.5
        if fx == 0.0:
            md = 0
            sm_on = False  # no delay: x^(t) - x^(t - 0) = 0
        elif fx >= h and (not sm_on or fx * p[L.SMITH_DELAY_SCALE] >= h):
            md = 1
            for which in range(2 if sm_on else 1):
                m = fx / h if which == 0 else fx * p[L.SMITH_DELAY_SCALE] / h
                if abs(m - round(m)) < 1e-9:
                    m = round(m)
                jj = cj if which == 0 else pj
                ww = cw if which == 0 else pw
                for q in range(3):
                    sq = 0.5 * q - m  # the stage's offset (0, 1/2, 1 step) - the delay
                    fl = math.floor(sq)
                    jj[o, q] = int(fl)
                    w00, w10, w01, w11 = hermite_weights(sq - fl, h)
                    ww[o, q, 0] = w00
                    ww[o, q, 1] = w10
                    ww[o, q, 2] = w01
                    ww[o, q, 3] = w11
        if survey_n[r] > 0:
            md = 3  # survey stations, held (mode 3)
        mode[o] = md
        smith[o] = sm_on
        dscale[o] = p[L.SMITH_DELAY_SCALE] if sm_on else 1.0
        z[X_KH * W + o] = p[L.SMITH_KDLS] if sm_on else 0.0
        filt = sm_on and p[L.SMITH] > 1.5
        filtered[o] = filt
        z[X_FS * W + o] = 1.0 if filt else 0.0
        itf = 1.0 / (fx * p[L.SMITH_DELAY_SCALE]) if filt and fx > 0.0 else 0.0
        for x in (X_ITF_T, X_ITF_TH, X_ITF_T1):
            z[x * W + o] = itf
        z[X_M0 * W + o] = 1.0 if md == 0 else 0.0
        kr[o] = 0
        kd[o] = 0
        nxt[o] = -1.0  # force a segment look-up at the first step
        prow[o] = int(p[L.PLAN]) if p[L.PLAN] >= 0.0 else -1
        kp[o] = 0
        ks[o] = 0
        restart_lane(z, o, inc0[o], azi0[o])
        z[X_SATN * W + o] = 0.0
    n_live = 0
    for o in range(W):
        if live[o]:
            n_live += 1
    return n_live


@njit(inline="always", **JIT)
def record_lanes(rec, j, z, run, live, kr, depth, t, rop_t, rop_v):
    """Record j (time t) of every live lane (every ``rec_every`` steps)."""
    W = LANES
    for o in range(W):
        if live[o]:
            r = run[o]
            record_one(rec[r, j], z, o, t,
                    md_at(t, kr[o], z[X_MD0 * W + o], depth[o], rop_t[r],
                           rop_v[r]))


@njit(**JIT)
def restart_lane(z, o, inc0, azi0):
    """Put a lane at its initial state (t = 0, or a diverged lane kept finite)."""
    W = LANES
    z[X_INC * W + o] = inc0
    z[X_AZI * W + o] = azi0
    z[X_ZI * W + o] = 0.0
    z[X_ZA * W + o] = 0.0
    z[X_S * W + o] = math.sin(inc0)
    z[X_C * W + o] = math.cos(inc0)
    z[X_SA * W + o] = math.sin(azi0)
    z[X_CA * W + o] = math.cos(azi0)
    z[X_TV * W + o] = z[X_TV0 * W + o]
    z[X_NO * W + o] = z[X_NO0 * W + o]
    z[X_EA * W + o] = z[X_EA0 * W + o]
    for x in (X_MI_T, X_MI_TH, X_MI_T1):
        z[x * W + o] = inc0
    for x in (X_MA_T, X_MA_TH, X_MA_T1):
        z[x * W + o] = azi0
    for x in (X_MS_T, X_MS_TH, X_MS_T1):
        z[x * W + o] = z[X_SIN0 * W + o]
    for x in (X_PI, X_PA, X_PDI_T, X_PDA_T, X_PDI_TH, X_PDA_TH, X_PDI_T1, X_PDA_T1,
              X_WI, X_WA, X_OWI, X_OWA, X_K1WI, X_K1WA):
        z[x * W + o] = 0.0


@njit(**JIT)
def schedules(z, o, t, th, t1, kr, kd, rt, rv, nr, dt_, da, dv, nd):
    """Segment values of the ROP and formation at t, t+h/2, t+h of a lane.

    Advances the lane's segment pointers (at t) and returns the time from which the
    values must be looked up again (+inf if they stay constant for the rest of the run).
    """
    W = LANES
    k1 = advance(kr[o], t, rt, nr)
    k2 = advance(k1, th, rt, nr)
    k3 = advance(k2, t1, rt, nr)
    m1 = advance(kd[o], t, dt_, nd)
    m2 = advance(m1, th, dt_, nd)
    m3 = advance(m2, t1, dt_, nd)
    kr[o] = k1
    kd[o] = m1
    z[X_V_T * W + o] = rv[k1]
    z[X_A_T * W + o] = da[m1]
    z[X_B_T * W + o] = dv[m1]
    z[X_V_TH * W + o] = rv[k2]
    z[X_A_TH * W + o] = da[m2]
    z[X_B_TH * W + o] = dv[m2]
    z[X_V_T1 * W + o] = rv[k3]
    z[X_A_T1 * W + o] = da[m3]
    z[X_B_T1 * W + o] = dv[m3]
    vb = rv[k1]
    if k1 != k3:  # the mean ROP over [t, t1], segment by segment
        acc = 0.0
        for k in range(k1, k3 + 1):
            lo = max(t, rt[k])
            hi = t1 if k == k3 else min(t1, rt[k + 1])
            acc += rv[k] * (hi - lo)
        vb = acc / (t1 - t)
    z[X_VB * W + o] = vb
    if k1 != k3 or m1 != m3:
        return -1.0  # a segment change within the step: look up again next step
    nb = math.inf
    if k1 + 1 < nr:
        nb = rt[k1 + 1]
    if m1 + 1 < nd:
        nb = min(nb, dt_[m1 + 1])
    return nb


@njit(**JIT)
def record_one(o_rec, z, o, t, md):
    """Write a lane's record at time t (controls after saturation), measured depth md."""
    W = LANES
    duty2 = z[X_DUTY2 * W + o]
    u_i = z[X_UI * W + o]
    u_a = z[X_UA * W + o]
    duty = math.sqrt(duty2)
    if z[X_SAT * W + o] > 0.5 and duty > 1.0:
        u_i /= duty
        u_a /= duty
        duty = 1.0
    o_rec[L.S_T] = t
    o_rec[L.S_INC] = z[X_INC * W + o]
    o_rec[L.S_AZI] = z[X_AZI * W + o]
    o_rec[L.S_INC_M] = z[X_MI_T * W + o]
    o_rec[L.S_AZI_M] = z[X_MA_T * W + o]
    o_rec[L.S_U_INC] = u_i
    o_rec[L.S_U_AZI] = u_a
    o_rec[L.S_TF] = math.atan2(u_a, u_i)
    o_rec[L.S_DLS] = z[X_KDLS * W + o] * duty
    o_rec[L.S_PHASE] = 1.0
    o_rec[L.S_MD] = md
    o_rec[L.S_TVD] = z[X_TV * W + o]
    o_rec[L.S_NORTH] = z[X_NO * W + o]
    o_rec[L.S_EAST] = z[X_EA * W + o]


@njit(cache=True)
def time_at_drilled(d, rop_t, rop_v, rop_n, depth):
    """The time [min] at which the hole drilled since t = 0 reaches ``d`` [ft] (the inverse
    of :func:`md_at` less the start depth; ``depth[k]`` drilled at segment k's start)."""
    k = 0
    while k + 1 < rop_n and depth[k + 1] <= d:
        k += 1
    return rop_t[k] + (d - depth[k]) / rop_v[k]


@njit(inline="always", **JIT)
def md_at(t, k, md0, depth, rt, rv):
    """Measured depth [ft] at t in ROP segment k: dMD/dt = V integrated exactly (depth[k] is
    the depth drilled at the segment's start)."""
    return md0 + depth[k] + rv[k] * (t - rt[k])
